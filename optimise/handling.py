"""Handling setting of the 4S4: accumulator 1 volume and damper 1 that minimise body roll in a double lane change.

Valve 3 closed, bypass valves closed (`hpsjax.design.handling_study`): the roll-plane half car in the prescribed
ISO 3888-1 lane change, or (`--vehicle full`) the full vehicle (`hpsjax.defender_110`, the same strut at all four
corners) driven through the ISO 3888-1 cone course by the preview driver, with the cone constraint. Gradient
optimisation (optax L-BFGS) checked against a brute-force grid over the same box (`hpsjax.design.run_study`).

The full-stroke constraint holds at the heaviest load as well as at the nominal one: the gross vehicle mass's share
(the top of the Monte Carlo's load distribution, `LoadDistribution().gross` per corner): `GROSS_AXLE_MASS` on the
roll plane, `GROSS_BODY_MASS` on the full vehicle.

    python optimise/handling.py [--quick] [--vehicle roll-plane|full] [--json OUT] [--plot DIR]
"""

from __future__ import annotations

from pathlib import Path

import _common
import numpy as np

from hpsjax import defender_110, design, plot
from hpsjax.full_vehicle import CORNERS

VEHICLES = ("roll-plane", "full")
#: the roll plane's gross axle load: twice the corner share at the gross vehicle mass (`LoadDistribution().gross`)
GROSS_AXLE_MASS = 2 * design.LoadDistribution().gross  # kg
#: the full vehicle's gross sprung mass: four corners at the gross corner share
GROSS_BODY_MASS = 4 * design.LoadDistribution().gross  # kg

#: (dt s, L-BFGS steps, grid points per variable, designs per vmapped call, run-out after the course s) per
#: vehicle, quick and full: the full vehicle's quick run fits in 6 minutes on 2 cores (docs/guide/design.md)
SETTINGS = {
    ("roll-plane", True): dict(dt=2e-3, steps=15, grid=15, batch=64),
    ("roll-plane", False): dict(dt=1e-3, steps=40, grid=25, batch=64),
    ("full", True): dict(dt=2e-3, steps=20, grid=4, batch=16, run_out=0.5),
    ("full", False): dict(dt=1e-3, steps=25, grid=9, batch=27, run_out=2.0),
}


def full_vehicle():
    """The full vehicle and strut of the design: `hpsjax.defender_110()` (600 kg per corner at the nominal load,
    the quarter car's and the roll plane's corner) with ride-height levelling (the 4S4 vehicle is levelled)."""
    vehicle, strut = defender_110()
    return vehicle, strut.replace(levelling=True)


def study(quick: bool, vehicle: str = "roll-plane"):
    """The handling study of a vehicle ("roll-plane" or "full") at the quick or full settings."""
    s = SETTINGS[vehicle, quick]
    if vehicle == "full":
        v, strut = full_vehicle()
        constraints = design.Constraints(full_stroke_sprung_mass=GROSS_BODY_MASS)
        hs = design.handling_study(vehicle=v, strut=strut, dt=s["dt"], run_out=s["run_out"], constraints=constraints)
    else:
        constraints = design.Constraints(full_stroke_sprung_mass=GROSS_AXLE_MASS)
        hs = design.handling_study(dt=s["dt"], constraints=constraints)
    return hs.replace(batch=s["batch"])


def section(study, summary: dict, result) -> dict:
    """The JSON section of one study: the run summary, its static state at the top level, the strut table."""
    out = {**summary, **summary["static_state"], "strut": design.strut_table(result.strut)}
    # which strut the static state is of (the one with the highest full-stroke pressure)
    out["static_state_strut"] = _wheel_name(study, summary["static_state"]["strut"])
    return out


def _wheel_name(study, index: int) -> str:
    names = {1: ("quarter car",), 2: ("left", "right"), 4: CORNERS}[study.vehicle.n_struts]
    return names[index]


def time_history(study, designs: dict, output: str, index: int):
    """Time histories of one output for several designs (full simulations of the study's run)."""
    out = {
        label: np.asarray(study.simulate(d, outputs=(output,)).history[output])[index] for label, d in designs.items()
    }
    return np.arange(study.excitation.n_steps) * study.dt, out


def run(quick: bool, plot_dir: str | None = None, vehicle: str = "roll-plane", prefix: str = "", hs=None) -> dict:
    """The handling optimisation and grid of `study(quick, vehicle)` (or of `hs`: a study built by the caller, whose
    compiled functions the caller reuses), as the JSON section; figures into `plot_dir`."""
    hs = hs or study(quick, vehicle)
    s = SETTINGS[vehicle, quick]
    summary, result = design.run_study(hs, steps=s["steps"], grid=s["grid"])
    summary = section(hs, summary, result)
    summary.update(
        vehicle=vehicle,
        settings={k: v for k, v in s.items()},
        accumulator_1_volume_m3=result.design["accumulator_1_volume"],
        damper_1_coefficient_N_s_per_m=result.design["damper_1_coefficient"],
        peak_roll_angle_rad=result.aux["metrics"]["peak_roll_angle"],
    )
    if vehicle == "full":
        m = result.aux["metrics"]
        summary.update(
            cone_strikes=int(m["cone_strikes"]),
            max_path_deviation_m=m["max_path_deviation"],
            max_lane_violation_m=m["max_lane_violation"],
            rms_roll_on_course_rad=m["rms_roll_on_course"],
            peak_lateral_acceleration_m_per_s2=m["peak_lateral_acceleration"],
            start_cone_strikes=int(hs.evaluate_one(summary["start_design"])[1]["metrics"]["cone_strikes"]),
        )
    if plot_dir:
        d = Path(plot_dir)
        title = "Handling: RMS roll angle" + (" on the course (full vehicle, driven)" if vehicle == "full" else "")
        plot.landscape(summary, title, d / f"{prefix}handling_landscape.png")
        t, roll = time_history(
            hs,
            {"start (box centre)": summary["start_design"], "gradient optimum": result.design},
            "body_position",
            1,
        )
        plot.time_histories(
            t,
            {k: np.degrees(v) for k, v in roll.items()},
            "roll angle [deg]",
            "Double lane change: roll angle" + (" (full vehicle, driven)" if vehicle == "full" else ""),
            d / f"{prefix}handling_roll.png",
        )
        summary["figures"] = [str(d / f"{prefix}handling_landscape.png"), str(d / f"{prefix}handling_roll.png")]
    return summary


def report(summary: dict, name: str) -> str:
    rows = [
        ("gradient (L-BFGS)", f"{summary['objective']:.6g}", summary["simulations"]["gradient"]),
        (
            f"grid {summary['grid']['points']} points",
            f"{summary['grid']['best_objective']:.6g}",
            summary["simulations"]["grid"],
        ),
    ]
    text = f"{name}: {summary['objective_name']} [{summary['metric_unit']}]\n"
    text += _common.table(rows, ("method", "objective", "simulations"))
    return text + "".join(f"\nwarning: {w}" for w in summary["warnings"])


def main() -> None:
    p = _common.parser(__doc__.splitlines()[0])
    p.add_argument("--vehicle", choices=VEHICLES, default="roll-plane", help="vehicle model (default roll-plane)")
    args = p.parse_args()
    _common.check_outputs(args)
    summary = run(args.quick, args.plot, args.vehicle)
    print(report(summary, "handling"))
    print(
        f"accumulator 1 volume {summary['accumulator_1_volume_m3'] * 1e3:.4g} L, damper 1 "
        f"{summary['damper_1_coefficient_N_s_per_m']:.0f} N s/m, "
        f"peak roll {np.degrees(summary['peak_roll_angle_rad']):.2f} deg, full-stroke pressure "
        f"{summary['full_stroke_pressure_Pa'] / 1e6:.1f} MPa"
    )
    if args.json:
        _common.write_json(args.json, summary)


if __name__ == "__main__":
    raise SystemExit(_common.main_guard(main))
