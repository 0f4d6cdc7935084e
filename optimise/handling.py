"""Handling setting of the 4S4: accumulator 1 volume and damper 1 that minimise body roll in a double lane change.

Valve 3 closed, bypass valves closed, roll-plane half car (hpsjax.design.handling_study). Gradient optimisation
(optax L-BFGS) checked against a brute-force grid over the same box.

    python optimise/handling.py [--quick] [--json OUT] [--plot DIR]
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import _common
import numpy as np

from hpsjax import design
from hpsjax._progress import Progress
from hpsjax.simulate import simulate


def _summarise(study, result, grid, start, t0) -> dict:
    return {
        "objective": result.objective,
        "objective_name": study.metric,
        "metric": result.aux["metric"],
        "feasible": bool(result.aux["feasible"]),
        "constraints": {k: v for k, v in result.aux.items() if k not in ("metric", "feasible")},
        "start_design": start,
        "start_objective": result.history[0]["objective"],
        "grid": {k: grid[k] for k in ("points", "best_objective", "best_design", "axes", "values", "feasible")},
        "simulations": {"gradient": result.evaluations, "grid": grid["points"],
                        "note": "gradient: value-and-gradient evaluations (forward mode, one simulation with its "
                                "tangents each); grid: forward simulations"},
        "gradient_no_worse_than_grid_within_1pct": bool(result.objective <= 1.01 * grid["best_objective"]),
        "history": result.history,
        "wall_time_s": time.perf_counter() - t0,
    }


def optimise_study(study, label: str, quick: bool) -> dict:
    t0 = time.perf_counter()
    box = study.box
    start = {k: float(np.sqrt(box.lower[k] * box.upper[k])) for k in box.names}
    steps = 15 if quick else 40
    with Progress(steps, label) as bar:
        result = design.optimise(study, start, steps=steps,
                                 progress=lambda i, v: bar.update(note=f"J = {v:.6g}"))
    grid = design.grid_search(study, 15 if quick else 25)
    return _summarise(study, result, grid, start, t0), result


def time_history(study, designs: dict, output: str, index: int):
    """Time histories of one output for several designs (full simulations of the study's run)."""
    out = {}
    for label, d in designs.items():
        traj = simulate(study.vehicle, study.apply(d), study.excitation, study.dt, outputs=(output,))
        out[label] = np.asarray(traj.history[output])[index]
    t = np.arange(study.excitation.n_steps) * study.dt
    return t, out


def run(quick: bool, plot_dir: str | None = None) -> dict:
    study = design.handling_study(dt=2e-3 if quick else 1e-3)
    summary, result = optimise_study(study, "handling", quick)
    summary.update(accumulator_1_volume_m3=result.design["accumulator_1_volume"],
                   damper_1_coefficient_N_s_per_m=result.design["damper_1_coefficient"],
                   peak_roll_angle_rad=result.aux["peak_roll_angle"])
    if plot_dir:
        from _figures import landscape, time_histories

        d = Path(plot_dir)
        summary["figures"] = [landscape(summary, "Handling: RMS roll angle", d / "handling_landscape.png")]
        t, roll = time_history(study, {"start (box centre)": summary["start_design"],
                                       "gradient optimum": result.design}, "body_position", 1)
        summary["figures"].append(time_histories(t, {k: np.degrees(v) for k, v in roll.items()},
                                                 "roll angle [deg]", "Double lane change: roll angle",
                                                 d / "handling_roll.png"))
    return summary


def report(summary: dict, name: str) -> str:
    rows = [("gradient (L-BFGS)", f"{summary['objective']:.6g}", summary["simulations"]["gradient"]),
            (f"grid {summary['grid']['points']} points", f"{summary['grid']['best_objective']:.6g}",
             summary["simulations"]["grid"])]
    return f"{name}: {summary['objective_name']}\n" + _common.table(rows, ("method", "objective", "simulations"))


def main() -> None:
    args = _common.parser(__doc__.splitlines()[0]).parse_args()
    summary = run(args.quick, args.plot)
    print(report(summary, "handling"))
    print(f"accumulator 1 volume {summary['accumulator_1_volume_m3'] * 1e3:.4g} L, damper 1 "
          f"{summary['damper_1_coefficient_N_s_per_m']:.0f} N s/m, "
          f"peak roll {np.degrees(summary['peak_roll_angle_rad']):.2f} deg")
    if args.json:
        _common.write_json(args.json, summary)


if __name__ == "__main__":
    raise SystemExit(_common.main_guard(main))
