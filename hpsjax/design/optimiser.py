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
from hpsjax.design.study import Study, constraint_warnings

#: an optimisation stopped by its step limit is "still making progress" (and warned about) when its last step
#: changed J by more than this (relative), or by more than the `tolerance` if that is larger: 0.01 %, far below the
#: 1 % within which `run_study` compares the optimum with the grid, so that a run creeping towards a bound (the
#: box's sigmoid gains ever less per step) is not reported, while one still descending is
PROGRESS_TOLERANCE = 1e-4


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
        warnings: sentences with numbers about what the user must know: an optimiser stopped at its step limit
            before converging (`step_limit_warning`), each hard constraint violated at the optimum
            (`hpsjax.design.study.constraint_warnings`), and, with `optimise(..., warn=True)`,
            `hpsjax.design.diagnostics.design_warnings`.
        study: the study.
        converged: whether the relative change of J in the last iteration was at most the tolerance (see
            `optimise`): False when the step limit stopped the optimisation first and its last step still changed J
            by more than that (a warning says so where the change also exceeds `PROGRESS_TOLERANCE`).
    """

    design: dict
    objective: float
    aux: dict
    history: list
    evaluations: int
    gradient: str = "forward"
    warnings: list = dataclasses.field(default_factory=list)
    study: Study | None = None
    converged: bool = True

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
        tolerance: stop when the relative change of J in one iteration, |J_k - J_(k+1)|/|J_(k+1)|, is at most
            this. Where the step limit stops the optimisation first, the same test on its last step (from the
            last iterate's J to the J of the final design) decides whether it converged all the same
            (`OptimisationResult.converged`); where that change also exceeds `PROGRESS_TOLERANCE` (0.01 %), the
            optimiser was still making progress and a warning gives the last change and the step count (run
            more steps). The relative change of J (the stopping test itself, recorded per iteration in `history`)
            rather than the norm of the gradient in the state of optax's L-BFGS: it needs no scale, while the
            gradient, in the box coordinates, has the units of J and depends on the box.
        objective: replaces `study.objective` (a function design -> scalar), e.g. a robust load objective
            (`hpsjax.design.robust_objective`).
        progress: True draws a progress bar on stderr (compilation, then one step per iteration); a function is
            called with (iteration, value) after each iteration.
        warn: also collect the warnings of `hpsjax.design.diagnostics.design_warnings` at the optimum (one more
            simulation); those of a step limit reached before convergence and of violated constraints are
            always collected (they cost nothing).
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
    history, evaluations, previous, converged = [], 0, None, False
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
                converged = True
                break
            previous = value
    finally:
        if bar is not None:
            bar.__exit__(None, None, None)
    design = {k: float(v) for k, v in box.to_design(u).items()}
    # at the step limit: converged all the same when its last step changed the optimised objective by no more than
    # the tolerance (its value at the final design is the line search's, in the solver's state)
    before_last, last = history[-1]["objective"], float(optax.tree_utils.tree_get(state, "value"))
    last_change = abs(before_last - last) / abs(last) if last != 0 else abs(before_last - last)
    progressing = not converged and not last_change <= max(tolerance, PROGRESS_TOLERANCE)  # NaN: progressing
    converged = converged or bool(last_change <= tolerance)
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
        converged=converged,
    )
    if not_finite(np.array([final]), jax.tree_util.tree_map(lambda x: np.asarray(x)[None], aux))[0]:
        result.warnings.append(
            f"the run of the optimum diverged or is not finite (J = {final:.6g}, or one of its metrics or constraint "
            f"values is NaN or infinite): its J and metrics mean nothing; rerun with a smaller dt (now "
            f"{study.dt:g} s) or narrow the box"
        )
    if progressing:
        result.warnings.append(step_limit_warning(before_last, last, steps, tolerance))
    result.warnings += constraint_warnings(study, aux)
    if warn:
        from hpsjax.design.diagnostics import design_warnings

        result.warnings += design_warnings(study, design, aux)
    return result


def step_limit_warning(before: float, after: float, steps: int, tolerance: float) -> str:
    """The warning of an optimisation that stopped at its step limit while still making progress: its last step
    changed the objective from `before` to `after`, by more than `tolerance` and `PROGRESS_TOLERANCE` (relative)."""
    change = f"{100 * (after / before - 1):+.3g} %" if before != 0 else f"{after - before:+.3g}"
    threshold = 100 * max(tolerance, PROGRESS_TOLERANCE)
    return (
        f"the optimiser stopped at its step limit (steps = {steps}) before converging: its last step changed the "
        f"objective J from {before:.6g} to {after:.6g} ({change}, more than {threshold:.3g} %: it was still making "
        f"progress; the tolerance is {tolerance:g}), so the optimum may not be reached yet: run more steps "
        f"(steps > {steps})"
    )


def grid_search(study: Study, n: int = 15, *, chunk: int | None = None, progress: bool = False) -> dict:
    """Brute-force check: the penalised objective on an n x n (x ...) grid over the box (each variable on its
    scale), vmapped in calls of `chunk` designs (default `study.batch`: `Study.evaluate_batch`, the compiled
    function that the load sweeps share).

    A diverged point (`not_finite`: J, its metrics or its constraint values NaN or infinite) ranks last, its value
    is written as null (`None`), and `warnings` holds a sentence with their number and designs; `diverged` counts
    them. Where every point diverged, `best_objective` and `best_design` are `None`."""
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
    values = np.asarray(values, dtype=float)
    diverged = not_finite(values, aux)
    ranked = np.where(diverged, np.inf, values)
    best = int(np.argmin(ranked))
    found = not diverged[best]
    out = {
        "points": int(total),
        "shape": shape,
        "axes": {k: v.tolist() for k, v in study.box.axes(n).items()},
        # a diverged point is written as null, so that the JSON stays standard
        "values": np.where(diverged, None, values).reshape(shape).tolist(),
        "feasible": feasible.reshape(shape).tolist(),
        "diverged": int(diverged.sum()),
        # every point diverged: no best point (null)
        "best_objective": float(values[best]) if found else None,
        "best_design": {k: float(v[best]) for k, v in points.items()} if found else None,
        "warnings": [],
    }
    if diverged.any():
        out["warnings"].append(_divergence_warning(study, points, diverged))
    return out


def not_finite(objective, aux: dict) -> np.ndarray:
    """Which of n evaluated designs diverged: J (shape (n,)) or any float of their `Study.evaluate` results `aux`
    (leading axis n: the metric and every summary metric, the constraint values, the hard limits' values, the
    contact statistics) is NaN or infinite, or J overflowed to the largest float. A diverged run can give a finite,
    even small, J (a strut thrown far past its rebound stop compresses nothing), so J alone does not tell."""
    values = np.asarray(objective, dtype=float)
    n = values.shape[0]
    bad = ~np.isfinite(values) | (np.abs(values) >= np.finfo(float).max)
    for leaf in jax.tree_util.tree_leaves(aux):
        leaf = np.asarray(leaf)
        if leaf.dtype.kind == "f":
            bad |= ~np.isfinite(leaf.reshape(n, -1)).all(axis=1)
    return bad


def _divergence_warning(study: Study, points: dict, diverged: np.ndarray, shown: int = 8) -> str:
    """The warning "k of n grid points diverged or are not finite", with the designs there (the first `shown`)."""
    where = np.flatnonzero(diverged)
    names = list(points)
    if len(names) == 1:
        (name,) = names
        designs = f"{name} = " + ", ".join(f"{float(points[name][i]):.4g}" for i in where[:shown])
    else:
        designs = "; ".join(
            "(" + ", ".join(f"{k} = {float(points[k][i]):.4g}" for k in names) + ")" for i in where[:shown]
        )
    more = f" and {where.size - shown} more" if where.size > shown else ""
    return (
        f"{where.size} of {diverged.size} grid points diverged or are not finite (J, a metric or a constraint value "
        f"NaN or infinite; written as null and ranked last): at {designs}{more}; their simulations failed (an "
        f"unstable time step, or a state outside the models' range): rerun with a smaller dt (now {study.dt:g} s) "
        "or narrow the box"
    )


def run_study(
    study: Study, *, steps: int = 40, grid: int | None = 25, start: dict | None = None, progress: bool = True
) -> tuple[dict, OptimisationResult]:
    """Optimise a study, cross-check it on a grid and summarise both as a JSON-ready dict.

    Returns (summary, result). The summary holds the optimum (`design`, `objective`, `metric`, `feasible`,
    `constraints` with each hard limit's value and limit, `converged`: `OptimisationResult.converged`), its static
    state (`static_state`, `Study.static_state`), the `warnings` (the result's, and the grid's diverged points),
    the start, the grid (`grid`: `grid_search`, or `None` when `grid` is None), the simulation counts, the history
    and the wall time.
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
                "hard_constraints",
            )
        },
        "metrics": result.aux["metrics"],
        "static_state": study.static_state(result.design),
        "warnings": result.warnings,
        "converged": result.converged,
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
        keys = ("points", "best_objective", "best_design", "axes", "values", "feasible", "diverged")
        summary["grid"] = {k: g[k] for k in keys}
        simulations["grid"] = g["points"]
        result.warnings += g["warnings"]
        summary["gradient_no_worse_than_grid_within_1pct"] = bool(
            g["best_objective"] is None or result.objective <= 1.01 * g["best_objective"]
        )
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
    "PROGRESS_TOLERANCE",
    "differentiable",
    "forward_mode_gradient",
    "grid_search",
    "not_finite",
    "optimise",
    "run_study",
    "step_limit_warning",
    "value_and_grad",
]
