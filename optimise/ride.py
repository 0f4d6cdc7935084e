"""Ride setting of the 4S4: accumulator 2 volume and damper 2 that minimise Wk-weighted vertical acceleration.

Valve 3 open, bypass valve 1 open and bypass valve 2 closed (`RIDE_BYPASS_VALVES`), on the Belgian-paving proxy:
the quarter car, or (`--vehicle full`) the full vehicle on two correlated wheel tracks with the rear wheels a
wheelbase behind, with accumulator 1 and damper 1 from the handling result (`--handling JSON`, default: run the
handling optimisation first).

Why bypass valve 2 is closed: open, the 3 kN s/m bypass valve in parallel with damper 2 leaves the strut's damping
between 634 and 1274 N s/m over the whole damper-2 range (1-15 kN s/m), so the ride optimum could not choose it
(the masking warning said so); closed, damper 2 alone sets the damping of accumulator 2's branch, which is what the
ride design is to choose (the 4S4's low-damping ride characteristic). Bypass valve 1 stays open, so that the
handling value of damper 1 does not stiffen the ride. The box: damper 2 0.3-15 kN s/m (the lower part is cut off
by the travel and tyre-contact constraints), accumulator 2 0.1-2 L, whose upper bound is a package limit
(`ACCUMULATOR_2_PACKAGE`): the ride objective falls monotonically with the gas volume.

    python optimise/ride.py [--quick] [--vehicle roll-plane|full] [--json OUT] [--plot DIR] [--handling JSON]
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import _common
import handling

from hpsjax import design, plot

#: the ride setting's bypass valve openings (bypass 1 open, bypass 2 closed: damper 2 sets branch 2's damping)
RIDE_BYPASS_VALVES = (1.0, 0.0)
#: the largest accumulator 2 that fits beside a strut, m^3: an assumption (a 2 L gas volume needs a sphere of about
#: 160 mm inside diameter; no published 4S4 value)
ACCUMULATOR_2_PACKAGE = 2.0e-3  # m^3
#: (dt s, run length s, L-BFGS steps, grid points per variable, designs per vmapped call) per vehicle and quickness
SETTINGS = {
    ("roll-plane", True): dict(dt=1e-3, duration=6.0, steps=15, grid=15, batch=64),
    ("roll-plane", False): dict(dt=1e-3, duration=10.0, steps=40, grid=25, batch=64),
    ("full", True): dict(dt=2e-3, duration=3.0, steps=8, grid=4, batch=16),
    ("full", False): dict(dt=1e-3, duration=8.0, steps=25, grid=9, batch=27),
}


def variables():
    """Accumulator 2 (0.1 L to the package limit) and damper 2 (0.3-15 kN s/m), log-scaled."""
    volume, damper = design.ride_variables(volume=(0.1e-3, ACCUMULATOR_2_PACKAGE), damping=(300.0, 15000.0))
    reason = (
        f"the upper bound {ACCUMULATOR_2_PACKAGE * 1e3:g} L is the package limit of accumulator 2 (an assumption: "
        f"a sphere of about 160 mm inside diameter beside each strut); the ride objective keeps falling with the "
        f"gas volume, so the ride design takes the largest accumulator that fits"
    )
    return (dataclasses.replace(volume, reason=reason), damper)


def study(quick: bool, handling_design: dict, vehicle: str = "roll-plane"):
    """The ride study of a vehicle ("roll-plane": the quarter car; "full") at the quick or full settings."""
    s = SETTINGS[vehicle, quick]
    common = dict(dt=s["dt"], duration=s["duration"], variables=variables(), bypass_valves_open=RIDE_BYPASS_VALVES)
    if vehicle == "full":
        v, strut = handling.full_vehicle()
        rs = design.ride_study(handling_design, vehicle=v, strut=strut, **common)
    else:
        rs = design.ride_study(handling_design, **common)
    return rs.replace(batch=s["batch"])


def run(
    quick: bool,
    handling_design: dict,
    plot_dir: str | None = None,
    vehicle: str = "roll-plane",
    prefix: str = "",
    rs=None,
) -> dict:
    """The ride optimisation and grid of `study(quick, handling_design, vehicle)` (or of `rs`, built by the
    caller), as the JSON section; figures into `plot_dir`."""
    rs = rs or study(quick, handling_design, vehicle)
    s = SETTINGS[vehicle, quick]
    summary, result = design.run_study(rs, steps=s["steps"], grid=s["grid"])
    summary = handling.section(rs, summary, result)
    v1 = handling_design["accumulator_1_volume"]
    summary.update(
        vehicle=vehicle,
        settings={k: v for k, v in s.items()},
        bypass_valves_open=list(RIDE_BYPASS_VALVES),
        accumulator_2_volume_m3=result.design["accumulator_2_volume"],
        total_volume_m3=v1 + result.design["accumulator_2_volume"],
        damper_2_coefficient_N_s_per_m=result.design["damper_2_coefficient"],
        handling_design=handling_design,
    )
    if plot_dir:
        d = Path(plot_dir)
        where = " (full vehicle, four wheel paths)" if vehicle == "full" else ""
        plot.landscape(summary, "Ride: Wk-weighted RMS acceleration" + where, d / f"{prefix}ride_landscape.png")
        t, acc = handling.time_history(
            rs,
            {"start (box centre)": summary["start_design"], "gradient optimum": result.design},
            "body_acceleration",
            0,
        )
        plot.time_histories(
            t,
            acc,
            "body acceleration [m/s^2]",
            "Belgian paving proxy: sprung-mass acceleration" + where,
            d / f"{prefix}ride_acceleration.png",
        )
        summary["figures"] = [str(d / f"{prefix}ride_landscape.png"), str(d / f"{prefix}ride_acceleration.png")]
    return summary


def read_handling(path: str) -> dict:
    """The handling design of an `optimise/handling.py --json` file; `ScriptError` (one line) if it is not one."""
    try:
        h = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as error:
        raise _common.ScriptError(f"--handling {path}: cannot be read as JSON ({error})") from None
    keys = ("accumulator_1_volume_m3", "damper_1_coefficient_N_s_per_m")
    values = h.get(keys[0]) if isinstance(h, dict) else None, h.get(keys[1]) if isinstance(h, dict) else None
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0 for v in values):
        raise _common.ScriptError(
            f"--handling {path}: expected the JSON of optimise/handling.py --json, with {keys[0]} (m^3) and "
            f"{keys[1]} (N s/m), numbers > 0"
        )
    return {"accumulator_1_volume": float(values[0]), "damper_1_coefficient": float(values[1])}


def main() -> None:
    p = _common.parser(__doc__.splitlines()[0])
    p.add_argument("--handling", metavar="JSON", help="handling result (optimise/handling.py --json)")
    p.add_argument("--vehicle", choices=handling.VEHICLES, default="roll-plane", help="vehicle model")
    args = p.parse_args()
    _common.check_outputs(args, {"--handling file": args.handling})
    handling_design = read_handling(args.handling) if args.handling else None
    if handling_design is None:
        h = handling.run(args.quick, vehicle=args.vehicle)
        handling_design = {
            "accumulator_1_volume": h["accumulator_1_volume_m3"],
            "damper_1_coefficient": h["damper_1_coefficient_N_s_per_m"],
        }
    summary = run(args.quick, handling_design, args.plot, args.vehicle)
    print(handling.report(summary, "ride"))
    print(
        f"accumulator 2 volume {summary['accumulator_2_volume_m3'] * 1e3:.4g} L (total "
        f"{summary['total_volume_m3'] * 1e3:.4g} L), damper 2 {summary['damper_2_coefficient_N_s_per_m']:.0f} N s/m"
    )
    if args.json:
        _common.write_json(args.json, summary)


if __name__ == "__main__":
    raise SystemExit(_common.main_guard(main))
