"""The 4S4 design optima found with each gas model, each evaluated with the reference model (the truth).

For each gas model (`hpsjax.gas.GAS_MODELS`), the two 4S4 studies of `hpsjax.design` are optimised with that
model in the strut (the default strut: 32 mm bore, 7.4 MPa static, inside the 6-10 MPa range of Els 1993):

1. handling (`hpsjax.design.handling_study`): accumulator 1 volume and damper 1, RMS roll angle in the ISO 3888-1
   double lane change at 45 km/h on the roll-plane half car;
2. ride (`hpsjax.design.ride_study`): accumulator 2 volume and damper 2, Wk-weighted RMS vertical acceleration of
   the quarter car on the Belgian-paving proxy at 15 km/h. Every model's ride study starts from the SAME handling
   design, the `reference-ee` handling optimum, so that the ride optima differ by the ride modelling only.

Each optimum is then evaluated with `reference-ee` (the reference nitrogen equation of Span et al. 2000 with the
energy equation: the in-simulation truth, `experiments/gas_models.py`): what the design chosen with a cheaper
model really gives. Reported per model and study: the optimum volume and damper coefficient, their relative
difference from the `reference-ee` optimum, the model's own objective there, the true (reference-ee) objective
and the true objective loss (true objective / reference-ee optimum's objective - 1, percent).

L-BFGS (optax, `hpsjax.design.optimise`) from the centre of each study's box. Full settings: dt 1 ms, ride run
10 s, 25 iterations. --quick: handling dt 2 ms, ride dt 2 ms and a 4 s run, 8 iterations (the stability checks of
`Study` accept these steps for the default strut).

Usage: python experiments/gas_models_design.py [--json OUT] [--plot DIR] [--quick] [--models M1,M2,...]
    [--steps N]
"""

from __future__ import annotations

import sys
import time

import _common
import jax
import numpy as np

from hpsjax import design
from hpsjax.gas import GAS_MODELS

REFERENCE = "reference-ee"
#: the default set: the five models of the paper and the reference with the energy equation
DEFAULT_MODELS = ("reference-ee", "bwr-ee", "bwr", "ideal-ee", "ideal-adiabatic", "ideal-isothermal")
FULL = {"handling_dt": 1e-3, "ride_dt": 1e-3, "ride_duration": 10.0, "steps": 25}
QUICK = {"handling_dt": 2e-3, "ride_dt": 2e-3, "ride_duration": 4.0, "steps": 8}
VOLUME = {"handling": "accumulator_1_volume", "ride": "accumulator_2_volume"}
DAMPER = {"handling": "damper_1_coefficient", "ride": "damper_2_coefficient"}


def studies(settings: dict, handling_design: dict | None = None):
    """The study builders, gas model -> Study, of both steps at the given settings."""
    return {
        "handling": lambda gas: design.handling_study(dt=settings["handling_dt"], gas=gas),
        "ride": lambda gas: design.ride_study(
            handling_design, dt=settings["ride_dt"], duration=settings["ride_duration"], gas=gas
        ),
    }


def true_objective(study, point: dict) -> tuple[float, float, bool, dict]:
    """(penalised objective, metric, feasible, constraint results) of `point` in `study` (one simulation)."""
    value, aux = jax.jit(study.evaluate)(point)
    limits = {
        k: jax.tree_util.tree_map(lambda x: np.asarray(x).tolist(), aux[k])
        for k in ("peak_gas_pressure", "max_compression", "max_extension", "min_tyre_force", "constraint_values")
        if k in aux
    }
    return float(value), float(aux["metric"]), bool(aux["feasible"]), limits


def optimise_step(step: str, build, models, steps: int, progress) -> dict:
    """Optimise `step` with each model and evaluate each optimum with the reference; per-model rows."""
    truth = build(REFERENCE)
    rows = {}
    for gas in models:
        t0 = time.perf_counter()
        study = truth if gas == REFERENCE else build(gas)
        result = design.optimise(study, steps=steps, warn=False)
        value, metric, feasible, limits = true_objective(truth, result.design)
        rows[gas] = {
            "design": result.design,
            "objective_own_model": result.objective,
            "metric_own_model": float(result.aux["metric"]),
            "objective_true": value,
            "metric_true": metric,
            "feasible_true": feasible,
            "limits_true": limits,
            "iterations": len(result.history) - 1,
            "evaluations": result.evaluations,
            "wall_time_s": time.perf_counter() - t0,
        }
        progress(f"{step} {gas}: {result.design}  J_own {result.objective:.5g}  J_true {value:.5g}")
    return differences(step, rows)


def differences(step: str, rows: dict) -> dict:
    """Adds to each row its optimum's relative differences from the reference's (volume, damper) and its true
    objective loss, in percent: value / value of the reference-ee optimum - 1."""
    best = rows[REFERENCE]
    for row in rows.values():
        row["volume_difference_pct"] = (row["design"][VOLUME[step]] / best["design"][VOLUME[step]] - 1) * 100
        row["damper_difference_pct"] = (row["design"][DAMPER[step]] / best["design"][DAMPER[step]] - 1) * 100
        row["true_objective_loss_pct"] = (row["objective_true"] / best["objective_true"] - 1) * 100
    return rows


def table_markdown(step: str, rows: dict, metric_unit: str) -> str:
    lines = [
        f"| model | {VOLUME[step]} (L) | diff. | {DAMPER[step]} (N s/m) | diff. | objective, own model "
        f"({metric_unit}) | objective, reference-ee ({metric_unit}) | feasible (reference-ee) | "
        "true loss (penalised J) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for gas, r in rows.items():
        lines.append(
            f"| `{gas}` | {r['design'][VOLUME[step]] * 1e3:.4f} | {r['volume_difference_pct']:+.1f}% | "
            f"{r['design'][DAMPER[step]]:.0f} | {r['damper_difference_pct']:+.1f}% | "
            f"{r['metric_own_model']:.5g} | {r['metric_true']:.5g} | "
            f"{'yes' if r['feasible_true'] else 'no'} | "
            f"{r['true_objective_loss_pct']:+.2f}% |"
        )
    return "\n".join(lines)


def main(argv=None) -> int:
    p = _common.parser(__doc__.splitlines()[0])
    p.add_argument(
        "--models",
        type=lambda text: [m.strip() for m in text.split(",") if m.strip()],
        default=None,
        help=f"comma-separated gas models (default {','.join(DEFAULT_MODELS)}; {REFERENCE} is always run)",
    )
    p.add_argument("--steps", type=int, default=None, help="L-BFGS iterations per optimisation")
    args = p.parse_args(argv)
    _common.check_outputs(args)
    if args.models is not None and not args.models:
        raise _common.ExperimentError(f"--models: expected comma-separated gas models of {', '.join(GAS_MODELS)}")
    models = list(DEFAULT_MODELS if args.models is None else args.models)
    for gas in models:
        if gas not in GAS_MODELS:
            raise _common.ExperimentError(f"--models: {gas!r} is not one of {', '.join(GAS_MODELS)}")
    models = [REFERENCE] + [m for m in models if m != REFERENCE]
    settings = dict(QUICK if args.quick else FULL)
    if args.steps is not None:
        if args.steps < 1:
            raise _common.ExperimentError(f"--steps = {args.steps} is outside the allowed range [1, inf)")
        settings["steps"] = args.steps
    t0 = time.perf_counter()
    handling = optimise_step("handling", studies(settings)["handling"], models, settings["steps"], print)
    reference_handling = handling[REFERENCE]["design"]
    ride = optimise_step("ride", studies(settings, reference_handling)["ride"], models, settings["steps"], print)
    data = {
        "settings": settings,
        "reference": REFERENCE,
        "models": models,
        "objectives": {"handling": "rms_roll_angle (rad)", "ride": "wk_rms_sprung_acceleration (m/s^2)"},
        "ride_handling_design": reference_handling,
        "handling": handling,
        "ride": ride,
        "wall_time_s": time.perf_counter() - t0,
    }
    print("\nhandling (RMS roll angle, rad)\n" + table_markdown("handling", handling, "rad"))
    print("\nride (Wk RMS acceleration, m/s^2)\n" + table_markdown("ride", ride, "m/s^2"))
    _common.write_json(args.json, data)
    if args.plot:
        _plot(args.plot, data)
    return 0


def _plot(directory, data):
    fig, axes = _common.figure(ncols=2, width=5.0, height=3.4)
    for ax, step in zip(axes, ("handling", "ride")):
        rows = data[step]
        names = list(rows)
        ax.bar(range(len(names)), [rows[m]["true_objective_loss_pct"] for m in names], color="tab:blue")
        ax.set_xticks(range(len(names)), names, rotation=45, ha="right", fontsize=7)
        ax.set_ylabel("true objective loss (%)")
        ax.set_title(f"{step}: optimum of each model, evaluated with {REFERENCE}", fontsize=8)
    _common.save_figure(fig, directory, "gas_models_design")


if __name__ == "__main__":
    sys.exit(_common.run(main))
