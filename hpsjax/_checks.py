"""Validation of user-facing inputs, raised before any tracing or compilation.

Every public entry point that takes physical quantities calls these helpers on *concrete* values. Inside
`jax.jit` the arguments are tracers whose values are unknown; the helpers then do nothing, and the physics
functions themselves stay NaN-free only on their documented domain (see docs/guide/errors-and-limits.md).
"""

from __future__ import annotations

from typing import Any

import jax
import numpy as np


def is_concrete(value: Any) -> bool:
    """True when `value` holds no JAX tracer, so it can be inspected in Python."""
    leaves = jax.tree_util.tree_leaves(value)
    return not any(isinstance(leaf, jax.core.Tracer) for leaf in leaves)


def _describe(value: np.ndarray) -> str:
    flat = value.ravel()
    if flat.size == 1:
        return repr(float(flat[0]))
    return f"array of shape {value.shape} (offending entry {float(flat[0])!r})"


def check_range(
    name: str,
    value: Any,
    unit: str,
    *,
    lower: float | None = None,
    upper: float | None = None,
    lower_inclusive: bool = False,
    upper_inclusive: bool = True,
) -> None:
    """Raise `ValueError` unless every entry of `value` is finite and inside the interval.

    The message names the parameter, the offending value, its unit and the allowed range, e.g.
    ``temperature = -3.0 K is outside the allowed range (0, inf) K``.
    """
    if not is_concrete(value):
        return
    array = np.asarray(value, dtype=float)
    bad = ~np.isfinite(array)
    if lower is not None:
        bad |= (array < lower) if lower_inclusive else (array <= lower)
    if upper is not None:
        bad |= (array > upper) if upper_inclusive else (array >= upper)
    if np.any(bad):
        lo = "-inf" if lower is None else f"{lower:g}"
        hi = "inf" if upper is None else f"{upper:g}"
        left = "[" if (lower is not None and lower_inclusive) else "("
        right = "]" if (upper is not None and upper_inclusive) else ")"
        offending = array[bad] if array.ndim else array
        raise ValueError(
            f"{name} = {_describe(np.asarray(offending))} {unit} is outside the allowed range "
            f"{left}{lo}, {hi}{right} {unit}"
        )


def check_positive(name: str, value: Any, unit: str) -> None:
    """Raise `ValueError` unless every entry of `value` is finite and strictly positive."""
    check_range(name, value, unit, lower=0.0)


def check_choice(name: str, value: str, choices: tuple[str, ...]) -> None:
    """Raise `ValueError` unless `value` is one of `choices`."""
    if value not in choices:
        raise ValueError(f"{name} = {value!r} is not one of {', '.join(map(repr, choices))}")


def check_unit_interval(name: str, value: Any) -> None:
    """Raise `ValueError` unless every entry of `value` lies in [0, 1] (valve openings)."""
    check_range(name, value, "(fraction open)", lower=0.0, upper=1.0, lower_inclusive=True)


def check_window(window: Any, dt: Any, n_samples: int) -> None:
    """Raise `ValueError` unless `window` = (start, end), s, is two finite times with 0 <= start < end that hold at
    least one of the samples t = 0, dt, ..., (n_samples - 1) dt (a window beyond the run would average nothing)."""
    if not is_concrete((window, dt)):
        return
    try:
        start, end = (float(x) for x in window)
    except (TypeError, ValueError):
        raise ValueError(f"window = {window!r} must be two times (start, end) in s") from None
    t = np.arange(n_samples) * float(dt)
    if not (np.isfinite(start) and np.isfinite(end) and 0.0 <= start < end and np.any((t >= start) & (t <= end))):
        raise ValueError(
            f"window = ({start!r}, {end!r}) s is outside the allowed range: 0 <= start < end, holding at least one "
            f"sample of the run's [0, {t[-1]:g}] s (dt = {float(dt):g} s)"
        )


__all__ = ["check_choice", "check_positive", "check_range", "check_unit_interval", "check_window", "is_concrete"]
