"""The classical fourth-order Runge-Kutta step, the one integrator of the package (simulator, gas spring, benchmark).

    k1 = f(y, u(t)),  k2 = f(y + dt/2 k1, u(t + dt/2)),  k3 = f(y + dt/2 k2, u(t + dt/2)),
    k4 = f(y + dt k3, u(t + dt)),
    y(t + dt) = y + dt (k1 + 2 k2 + 2 k3 + k4)/6

(Kutta 1901; Hairer, Norsett & Wanner, *Solving Ordinary Differential Equations I*, 2nd ed., 1993, Table II.1.1).
The inputs u are sampled at the step's start, middle and end (the half-step grid t_k = k dt/2 of
`hpsjax.road.sample_road`). The state is any pytree (a tuple of per-load scalars in the simulator's scan); the
stage sums are written leaf by leaf, so XLA sees the same element-wise arithmetic as hand-written stage sums.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import jax
import numpy as np

from hpsjax._checks import check_range


def axpy(a, x, y):
    """y + a x, leaf by leaf (pytrees of equal structure)."""
    return jax.tree_util.tree_map(lambda xi, yi: yi + a * xi, x, y)


def _checked_rate(name: str, k: Any, y: Any) -> Any:
    """`k` (a stage's dy/dt), or `ValueError` unless it is a pytree of the state's structure with every leaf of its
    leaf's shape: a rate of another shape would broadcast the state to a new shape, silently (structure and shapes
    are known when traced, so this runs inside `jit` too)."""
    y_tree, k_tree = jax.tree_util.tree_structure(y), jax.tree_util.tree_structure(k)
    if k_tree != y_tree:
        raise ValueError(f"rk4_step: the rate {name} has the structure {k_tree}: expected the state's {y_tree}")
    for y_leaf, k_leaf in zip(jax.tree_util.tree_leaves(y), jax.tree_util.tree_leaves(k), strict=True):
        if np.shape(k_leaf) != np.shape(y_leaf):
            raise ValueError(
                f"rk4_step: the rate {name} has a leaf of shape {np.shape(k_leaf)}: expected the state's "
                f"{np.shape(y_leaf)}"
            )
    return k


def rk4_step(rate: Callable[[Any, Any], Any], y: Any, dt, start: Any, middle: Any, end: Any, k1: Any = None):
    """One RK4 step of dy/dt = rate(y, inputs) from y over dt; returns y(t + dt).

    Args:
        rate: (state, inputs) -> dy/dt (a pytree of the state's structure).
        y: the state at t.
        dt: the step, s.
        start: the inputs at t (passed to `rate` as given).
        middle: the inputs at t + dt/2.
        end: the inputs at t + dt.
        k1: rate(y, start) when the caller has it already (the simulator computes it with its outputs).
    """
    if not callable(rate):
        raise TypeError(f"rate = {rate!r} is not callable: expected a function (state, inputs) -> dy/dt")
    check_range("dt", dt, "s", shape=())  # finite (when concrete)
    k1 = _checked_rate("k1", rate(y, start) if k1 is None else k1, y)
    k2 = _checked_rate("k2", rate(axpy(0.5 * dt, k1, y), middle), y)
    k3 = _checked_rate("k3", rate(axpy(0.5 * dt, k2, y), middle), y)
    k4 = _checked_rate("k4", rate(axpy(dt, k3, y), end), y)
    return jax.tree_util.tree_map(lambda yi, a, b, c, d: yi + dt * ((a + 2 * b + 2 * c + d) / 6), y, k1, k2, k3, k4)


__all__ = ["axpy", "rk4_step"]
