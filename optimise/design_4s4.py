"""The 4S4 design study: handling, then ride, then the Monte Carlo over vehicle loads.

1. handling: accumulator 1 volume and damper 1 (valve 3 and bypass valves closed), RMS roll angle in an ISO 3888-1
   double lane change: on the roll-plane half car (the lane change's lateral acceleration prescribed), or with
   `--vehicle full` on the full vehicle (`hpsjax.defender_110`, the same strut at all four corners) driven through
   the cone course by the preview driver (RMS roll on the course; no cone may be struck);
2. ride: accumulator 2 volume and damper 2 with the handling result fixed (valve 3 open, bypass valve 1 open,
   bypass valve 2 closed: `ride.RIDE_BYPASS_VALVES`), Wk-weighted RMS vertical acceleration on the Belgian-paving
   proxy: of the quarter car, or of the full vehicle's CG over four wheel paths (rear wheels delayed);
3. Monte Carlo: both objectives over sampled loads (empty to gross vehicle mass) at the optimum designs, of
   levelled struts (the ride height restored by oil, the gas charge fixed at the nominal load), robust
   statistics and their gradients; optionally (--robust) re-optimise the ride design for the p95 over loads.

    python optimise/design_4s4.py [--quick] [--vehicle roll-plane|full] [--json OUT] [--plot DIR] [--loads N]
        [--robust]
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import _common
import handling
import numpy as np
import ride

from hpsjax import design, plot
from hpsjax._progress import Progress


#: the full vehicle's sprung mass from empty to gross: four times the corner share of `LoadDistribution()` (the
#: quarter car's); the payload is taken at the sprung CG (an assumption: the axle shares and inertias stay those of
#: the preset)
FULL_VEHICLE_LOADS = design.LoadDistribution(empty=4 * 500.0, gross=4 * 760.0)


def montecarlo(
    hs, rs, h: dict, r: dict, n_loads: int, quick: bool, robust: bool, plot_dir: str | None, vehicle: str, prefix=""
) -> dict:
    """Both optima over sampled loads, with the studies `hs`, `rs` of the optimisation (their compiled batch
    evaluation is reused)."""
    full = vehicle == "full"
    dist = FULL_VEHICLE_LOADS if full else design.LoadDistribution()
    masses = dist.sample(n_loads, seed=2026)
    hd = {
        "accumulator_1_volume": h["accumulator_1_volume_m3"],
        "damper_1_coefficient": h["damper_1_coefficient_N_s_per_m"],
    }
    rd = {
        "accumulator_2_volume": r["accumulator_2_volume_m3"],
        "damper_2_coefficient": r["damper_2_coefficient_N_s_per_m"],
    }
    # the roll-plane model carries one axle: twice the corner's share of the sprung mass; the full vehicle all
    handling_masses = masses if full else 2 * masses
    # the gradient of the p95 over loads costs a compilation of its own: left out of the full vehicle's quick run
    gradient_loads = 0 if full and quick else min(n_loads, 64)
    with Progress(3 + (gradient_loads > 0) + robust, "loads") as bar:  # each step compiles, then sweeps
        ride_sweep = design.load_sweep(rs, rd, masses)
        bar.update(note="ride")
        handling_sweep = design.load_sweep(hs, hd, handling_masses)
        bar.update(note="handling")
        gradient = None
        if gradient_loads:
            p95, p95_grad = design.robust_gradient(rs, rd, masses[:gradient_loads], "p95")
            gradient = {"value": p95, "gradient": p95_grad, "loads_used": int(gradient_loads)}
            bar.update(note="gradient of p95")
        shift = design.optimum_versus_load(
            rs,
            rd,
            "damper_2_coefficient",
            np.linspace(dist.empty, dist.gross, 3 if full and quick else 6 if quick else 12),
            n=5 if full and quick else 9 if quick else 15,
        )
        bar.update(note="optimum vs load")
        robust_result = None
        if robust:
            f = design.robust_objective(rs, masses[: min(n_loads, 32)], "p95")
            res = design.optimise(rs, rd, steps=8 if quick else 25, objective=f)
            robust_result = {
                "design": res.design,
                "p95_objective": res.objective,
                "warnings": res.warnings,
                "simulations_per_evaluation": int(min(n_loads, 32)),
            }
            bar.update(note="robust optimum")
    metric = ride_sweep["metric"]
    warnings = design.load_warnings(rs, rd, masses) + design.load_warnings(hs, hd, handling_masses)
    out = {
        "loads": int(n_loads),
        "load_distribution": {
            "empty_sprung_mass_kg": dist.empty,
            "gross_sprung_mass_kg": dist.gross,
            "payload_fraction": f"Beta({dist.a}, {dist.b})",
            "per": "whole sprung body (payload at the sprung CG)" if full else "quarter-car corner",
            "struts": "levelled (oil restores the ride height; gas charge fixed at the nominal load)",
        },
        "objective_name": rs.metric_name,
        "warnings": warnings,
        "mean": float(np.mean(metric)),
        "p95": float(np.quantile(metric, 0.95)),
        "feasible_fraction": float(np.mean(ride_sweep["feasible"])),
        "gradient_of_p95_penalised_objective": gradient,
        "handling": {
            "objective_name": hs.metric_name,
            "mean": float(np.mean(handling_sweep["metric"])),
            "p95": float(np.quantile(handling_sweep["metric"], 0.95)),
            "feasible_fraction": float(np.mean(handling_sweep["feasible"])),
            "sprung_mass_kg": handling_masses.tolist(),
            "per_load_objective": handling_sweep["metric"].tolist(),
        },
        "optimum_versus_load": shift,
        "robust_ride_design": robust_result,
        "sprung_mass_kg": masses.tolist(),
        "per_load_objective": metric.tolist(),
    }
    if plot_dir:
        d = Path(plot_dir)
        plot.load_distributions(
            {
                "Wk RMS acceleration (ride)": (metric, "m/s^2"),
                "RMS roll angle (handling)": (np.degrees(handling_sweep["metric"]), "deg"),
            },
            "Distribution over sampled vehicle loads at the optimum designs",
            d / f"{prefix}montecarlo_distributions.png",
        )
        plot.optimum_versus_load(shift, d / f"{prefix}optimum_versus_load.png")
        out["figures"] = [str(d / f"{prefix}montecarlo_distributions.png"), str(d / f"{prefix}optimum_versus_load.png")]
    return out


MAX_LOADS = 100_000  # sampled loads of --loads (as the configurations' [design] loads)


def main() -> None:
    p = _common.parser(__doc__.splitlines()[0])
    p.add_argument("--loads", type=int, help="number of sampled loads (default 64 quick, 1024 full)")
    p.add_argument("--robust", action="store_true", help="also optimise the ride design for the p95 over loads")
    p.add_argument(
        "--vehicle",
        choices=handling.VEHICLES,
        default="roll-plane",
        help="roll-plane (default; quarter car for ride) or full",
    )
    args = p.parse_args()
    full = args.vehicle == "full"
    n_loads = ((16 if full else 64) if args.quick else (128 if full else 1024)) if args.loads is None else args.loads
    if not 2 <= n_loads <= MAX_LOADS:
        raise ValueError(f"--loads = {n_loads} is outside the allowed range [2, {MAX_LOADS}]")
    _common.check_outputs(args)
    t0, cpu0, load0 = time.perf_counter(), time.process_time(), os.getloadavg()[0]
    prefix = "full_vehicle_" if full else ""
    hs = handling.study(args.quick, args.vehicle)
    h = handling.run(args.quick, args.plot, args.vehicle, prefix, hs=hs)
    hd = {
        "accumulator_1_volume": h["accumulator_1_volume_m3"],
        "damper_1_coefficient": h["damper_1_coefficient_N_s_per_m"],
    }
    rs = ride.study(args.quick, hd, args.vehicle)
    r = ride.run(args.quick, hd, args.plot, args.vehicle, prefix, rs=rs)
    mc = montecarlo(hs, rs, h, r, n_loads, args.quick, args.robust, args.plot, args.vehicle, prefix)
    wall, cpu = time.perf_counter() - t0, time.process_time() - cpu0
    rows = [
        (
            "handling",
            "accumulator 1 volume",
            f"{h['accumulator_1_volume_m3'] * 1e3:.4g} L",
            "damper 1",
            f"{h['damper_1_coefficient_N_s_per_m']:.0f} N s/m",
            f"{h['start_objective']:.5g}",
            f"{h['objective']:.5g} rad",
            f"{h['grid']['best_objective']:.5g} rad",
        ),
        (
            "ride",
            "accumulator 2 volume",
            f"{r['accumulator_2_volume_m3'] * 1e3:.4g} L",
            "damper 2",
            f"{r['damper_2_coefficient_N_s_per_m']:.0f} N s/m",
            f"{r['start_objective']:.5g}",
            f"{r['objective']:.5g} m/s^2",
            f"{r['grid']['best_objective']:.5g} m/s^2",
        ),
    ]
    print(_common.table(rows, ("setting", "volume", "value", "damper", "value", "start J", "gradient J", "grid J")))
    print(
        f"Monte Carlo over {mc['loads']} loads: ride Wk RMS mean {mc['mean']:.4g}, p95 {mc['p95']:.4g} m/s^2; "
        f"handling RMS roll mean {mc['handling']['mean']:.4g}, p95 {mc['handling']['p95']:.4g} rad"
    )
    for name, section in (("handling", h), ("ride", r)):
        print(
            f"{name}: static pressure {section['static_pressure_Pa'] / 1e6:.2f} MPa, connected gas volume "
            f"{section['connected_gas_volume_m3'] * 1e3:.3g} L, stroke to bump "
            f"{section['stroke_to_bump_m'] * 1e3:.0f} mm, full-stroke pressure "
            f"{section['full_stroke_pressure_Pa'] / 1e6:.1f} MPa"
        )
        for w in section["warnings"]:
            print(f"warning ({name}): {w}")
    for w in mc["warnings"]:
        print(f"warning (Monte Carlo): {w}")
    if full:
        print(f"handling: {h['cone_strikes']} cone(s) struck at the optimum ({h['start_cone_strikes']} at the start)")
    print(f"wall time {wall:.1f} s, process CPU time {cpu:.1f} s")
    if args.json:
        _common.write_json(
            args.json,
            {
                "vehicle": args.vehicle,
                "handling": h,
                "ride": r,
                "montecarlo": mc,
                "wall_time_s": wall,
                "process_cpu_time_s": cpu,
                "load_average_1min_start": load0,
                "load_average_1min_end": os.getloadavg()[0],
                "quick": bool(args.quick),
            },
        )


if __name__ == "__main__":
    raise SystemExit(_common.main_guard(main))
