"""Optimisation of a study (optax L-BFGS in the box's unconstrained coordinates) and the grid cross-check.

Derivatives of the simulation come in either mode (`Study.gradient`): forward mode (one JVP per design variable,
vmapped; no stored trajectory, so memory is that of one simulation) or reverse mode through the checkpointed scan
(`simulate(..., checkpoint=True)`: one stored state per step; its cost does not grow with the number of
variables). Both give the same derivatives to rounding (tests/test_design.py).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable

import jax
import jax.flatten_util
import jax.numpy as jnp
import numpy as np
import optax

from hpsjax._checks import check_range
from hpsjax._progress import Progress
from hpsjax.design.study import Study


def forward_mode_gradient(f: Callable) -> Callable:
    """`f` with its reverse-mode derivative computed by forward mode (one JVP per input dimension, vmapped).

    With a few design variables and a 10^4-step scan, forward mode costs a few simulations and needs no stored
    trajectory, while plain reverse mode would keep every step's residuals. Wrapping it as a `custom_vjp` lets
    optax's L-BFGS and zoom line search call `jax.value_and_grad` as usual.
    """

    @jax.custom_vjp
    def wrapped(u):
        return f(u)

    def fwd(u):
        flat, unravel = jax.flatten_util.ravel_pytree(u)

        def directional(t):
            return jax.jvp(lambda x: f(unravel(x)), (flat,), (t,))

        values, derivatives = jax.vmap(directional)(jnp.eye(flat.size, dtype=flat.dtype))
        return values[0], (derivatives, u)

    def bwd(residual, cotangent):
        derivatives, u = residual
        _, unravel = jax.flatten_util.ravel_pytree(u)
        return (unravel(cotangent * derivatives),)

    wrapped.defvjp(fwd, bwd)
    return wrapped


def differentiable(f: Callable, mode: str) -> Callable:
    """`f` prepared for `jax.grad` in the given mode: "forward" (`forward_mode_gradient`) or "reverse" (as is)."""
    if mode == "forward":
        return forward_mode_gradient(f)
    if mode == "reverse":
        return f
    raise ValueError(f"gradient mode = {mode!r} is not one of 'forward', 'reverse'")


def value_and_grad(study: Study, objective: Callable | None = None, sprung_mass=None) -> Callable:
    """design -> (J, dJ/d design) of the study's penalised objective (or `objective`), in the study's gradient
    mode (`Study.gradient_mode`); jitted."""
    f = objective or (lambda d: study.objective(d, sprung_mass))
    return jax.jit(jax.value_and_grad(differentiable(f, study.gradient_mode)))


@dataclasses.dataclass
class OptimisationResult:
    """The result of `optimise`.

    Attributes:
        design: the optimum, variable name -> SI value.
        objective: the penalised objective J there.
        aux: `Study.evaluate`'s auxiliary results there (plain floats).
        history: one entry per iteration: iteration, objective and the design at which it was evaluated.
        evaluations: value-and-gradient evaluations (iterations plus line-search steps, plus the final one).
        gradient: the gradient mode used ("forward" or "reverse").
        warnings: sentences with numbers about what the user must know (`hpsjax.design.diagnostics`).
        study: the study.
    """

    design: dict
    objective: float
    aux: dict
    history: list
    evaluations: int
    gradient: str = "forward"
    warnings: list = dataclasses.field(default_factory=list)
    study: Study | None = None

    @property
    def strut(self):
        """The optimised strut."""
        return self.study.apply(self.design)

    @property
    def vehicle(self):
        """The vehicle with the optimised vehicle variables (if any)."""
        return self.study.configure(self.design)[0]


def _check_start(box, start: dict) -> None:
    """A start in the box (a bound itself is allowed: the box coordinates are clipped just inside), by the
    study's names."""
    unknown = sorted(set(start) - set(box.lower))
    if unknown:
        raise ValueError(f"start: {unknown} are not variables of the study; its variables: {sorted(box.lower)}")
    for key, value in start.items():
        check_range(
            f"start[{key!r}]",
            value,
            "(SI units of the field)",
            lower=float(box.lower[key]),
            upper=float(box.upper[key]),
            lower_inclusive=True,
        )


def optimise(
    study: Study,
    start: dict | None = None,
    *,
    steps: int = 25,
    tolerance: float = 1e-6,
    objective: Callable | None = None,
    progress: bool | Callable = False,
    warn: bool = True,
) -> OptimisationResult:
    """Minimise the study's penalised objective with optax L-BFGS (zoom line search) in the box coordinates.

    Args:
        study: the design study.
        start: initial design (SI); default the centre of the box.
        steps: maximum L-BFGS iterations.
        tolerance: stop when the relative decrease of J in one iteration is below this.
        objective: replaces `study.objective` (a function design -> scalar), e.g. a robust load objective
            (`hpsjax.design.robust_objective`).
        progress: True draws a progress bar on stderr (compilation, then one step per iteration); a function is
            called with (iteration, value) after each iteration.
        warn: collect the warnings of `hpsjax.design.diagnostics.design_warnings` at the optimum (one more
            simulation).
    """
    if isinstance(steps, (bool, np.bool_)) or not isinstance(steps, (int, np.integer)):
        raise TypeError(f"steps = {steps!r} is not an integer: expected an integer >= 1 (L-BFGS iterations)")
    if steps < 1:
        raise ValueError(f"steps = {steps} is outside the allowed range [1, inf)")
    box = study.box
    _check_start(box, start or {})
    start = {**box.centre(), **(start or {})}
    objective = objective or study.objective
    f = differentiable(lambda u: objective(box.to_design(u)), study.gradient_mode)
    solver = optax.lbfgs()
    vg = optax.value_and_grad_from_state(f)

    @jax.jit
    def step(u, state):
        value, grad = vg(u, state=state)
        updates, state = solver.update(grad, state, u, value=value, grad=grad, value_fn=f)
        return optax.apply_updates(u, updates), state, value

    u = box.to_unconstrained({k: jnp.asarray(v, dtype=float) for k, v in start.items()})
    # strong dtypes, so that the state after the first update has the same types and `step` compiles once
    state = jax.tree_util.tree_map(lambda x: jnp.asarray(x, dtype=jnp.result_type(x)), solver.init(u))
    history, evaluations, previous = [], 0, None
    bar = Progress(steps, study.name) if progress is True else None
    report = bar.update if bar is not None else None
    try:
        if bar is not None:
            bar.__enter__()
        for i in range(steps):
            before = {k: float(v) for k, v in box.to_design(u).items()}
            u, state, value = step(u, state)  # `value` is J at `before`
            info = optax.tree_utils.tree_get(state, "info")
            evaluations += 1 + int(info.num_linesearch_steps)
            value = float(value)
            history.append({"iteration": i, "objective": value, "design": before})
            if report is not None:
                report(note=f"J = {value:.6g}")
            elif callable(progress):
                progress(i, value)
            if previous is not None and abs(previous - value) <= tolerance * abs(value):
                break
            previous = value
    finally:
        if bar is not None:
            bar.__exit__(None, None, None)
    design = {k: float(v) for k, v in box.to_design(u).items()}
    # the study's own J at the nominal load, through the compiled function of the grid and the load sweeps
    final, aux = study.evaluate_one(design)
    history.append({"iteration": len(history), "objective": float(final), "design": design})
    result = OptimisationResult(
        design=design,
        objective=float(final),
        aux=aux,
        history=history,
        evaluations=evaluations + 1,
        gradient=study.gradient_mode,
        study=study,
    )
    if warn:
        from hpsjax.design.diagnostics import design_warnings

        result.warnings = design_warnings(study, design, aux)
    return result


def grid_search(study: Study, n: int = 15, *, chunk: int | None = None, progress: bool = False) -> dict:
    """Brute-force check: the penalised objective on an n x n (x ...) grid over the box (each variable on its
    scale), vmapped in calls of `chunk` designs (default `study.batch`: `Study.evaluate_batch`, the compiled
    function that the load sweeps share). A diverged run (NaN) ranks last."""
    if n < 2:
        raise ValueError(f"grid size n = {n} must be at least 2")
    if chunk is not None and chunk != study.batch:
        study = study.replace(batch=chunk)
    points = study.box.grid(n)
    total = next(iter(points.values())).shape[0]
    shape = [n] * len(study.box.names)
    bar = Progress(total, f"{study.name} grid") if progress else None
    masses = np.full(total, study.nominal_sprung_mass)
    if bar is not None:
        with bar:
            values, aux = study.evaluate_batch(points, masses, progress=lambda k: bar.update(k))
    else:
        values, aux = study.evaluate_batch(points, masses)
    feasible = aux["feasible"]
    values = np.nan_to_num(values, nan=np.inf)
    best = int(np.argmin(values))
    return {
        "points": int(total),
        "shape": shape,
        "axes": {k: v.tolist() for k, v in study.box.axes(n).items()},
        # a diverged point (inf) is written as null, so that the JSON stays standard
        "values": np.where(np.isfinite(values), values, None).reshape(shape).tolist(),
        "feasible": feasible.reshape(shape).tolist(),
        "best_objective": float(values[best]),
        "best_design": {k: float(v[best]) for k, v in points.items()},
    }


def run_study(
    study: Study, *, steps: int = 40, grid: int | None = 25, start: dict | None = None, progress: bool = True
) -> tuple[dict, OptimisationResult]:
    """Optimise a study, cross-check it on a grid and summarise both as a JSON-ready dict.

    Returns (summary, result). The summary holds the optimum (`design`, `objective`, `metric`, `feasible`,
    `constraints`), its static state (`static_state`, `Study.static_state`), the `warnings`, the start, the grid
    (`grid`: `grid_search`, or `None` when `grid` is None), the simulation counts, the history and the wall time.
    """
    t0 = time.perf_counter()
    start = {**study.box.centre(), **(start or {})}
    result = optimise(study, start, steps=steps, progress=progress)
    summary = {
        "design": result.design,
        "objective": result.objective,
        "objective_name": study.metric_name,
        "metric": result.aux["metric"],
        "metric_unit": study.metric_unit,
        "feasible": bool(result.aux["feasible"]),
        "constraints": {
            k: v
            for k, v in result.aux.items()
            if k
            in (
                "peak_gas_pressure",
                "max_compression",
                "max_extension",
                "min_tyre_force",
                "full_stroke_pressure",
                "constraint_values",
            )
        },
        "metrics": result.aux["metrics"],
        "static_state": study.static_state(result.design),
        "warnings": result.warnings,
        "gradient_mode": result.gradient,
        "start_design": start,
        "start_objective": result.history[0]["objective"],
        "history": result.history,
    }
    simulations = {
        "gradient": result.evaluations,
        "note": "gradient: value-and-gradient evaluations (one simulation with its derivatives each)",
    }
    if grid is not None:
        g = grid_search(study, grid, progress=progress)
        summary["grid"] = {k: g[k] for k in ("points", "best_objective", "best_design", "axes", "values", "feasible")}
        simulations["grid"] = g["points"]
        summary["gradient_no_worse_than_grid_within_1pct"] = bool(result.objective <= 1.01 * g["best_objective"])
        if not summary["gradient_no_worse_than_grid_within_1pct"]:
            # the list `summary["warnings"]` is `result.warnings`: the result's users (the JSON, the command line)
            # see it too
            best = ", ".join(f"{k} = {float(v):.4g}" for k, v in g["best_design"].items())
            result.warnings.append(
                f"the optimiser's objective {result.objective:.6g} is "
                f"{100 * (result.objective / g['best_objective'] - 1):.1f} % above the best grid point's "
                f"{g['best_objective']:.6g} (at {best}): it stopped early or in a local minimum; run more steps, or "
                "start from the grid's best point (run_study(..., start=...))"
            )
    else:
        summary["grid"] = None
    summary["simulations"] = simulations
    summary["wall_time_s"] = time.perf_counter() - t0
    return summary, result


__all__ = [
    "OptimisationResult",
    "differentiable",
    "forward_mode_gradient",
    "grid_search",
    "optimise",
    "run_study",
    "value_and_grad",
]
