"""Validation of user-facing inputs, raised before any tracing or compilation.

Every public entry point that takes physical quantities calls these helpers on *concrete* values. Inside
`jax.jit` the arguments are tracers whose values are unknown; the helpers then do nothing, and the physics
functions themselves stay NaN-free only on their documented domain (see docs/guide/errors-and-limits.md).
"""

from __future__ import annotations

import os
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


def _range_text(lower, upper, lower_inclusive: bool, upper_inclusive: bool) -> str:
    lo = "-inf" if lower is None else f"{lower:g}"
    hi = "inf" if upper is None else f"{upper:g}"
    left = "[" if (lower is not None and lower_inclusive) else "("
    right = "]" if (upper is not None and upper_inclusive) else ")"
    return f"{left}{lo}, {hi}{right}"


def short_repr(value: Any) -> str:
    """`repr(value)`, cut to 60 characters for a one-line message."""
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _numbers(name: str, value: Any, unit: str, allowed: str) -> np.ndarray:
    """`value` as a float array, or `TypeError` naming the parameter: text, `None`, booleans (True is not 1 m^2)
    and anything else that is not a real number or an array of them."""
    refused = TypeError(f"{name} = {short_repr(value)} is not a number: expected a value in {allowed} {unit}")
    if value is None or isinstance(value, (str, bytes, bool, np.bool_)):
        raise refused
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError):  # ragged nesting
        raise refused from None
    if raw.dtype.kind == "O":  # huge Python integers, or mixed objects
        try:
            raw = np.asarray(value, dtype=float)
        except OverflowError:
            outside = f"{name} = {short_repr(value)} {unit} is outside the allowed range {allowed} {unit}"
            raise ValueError(outside) from None
        except (TypeError, ValueError):
            raise refused from None
    if raw.dtype.kind not in "iuf":
        raise refused
    return raw.astype(float)


def as_numbers(name: str, value: Any, unit: str, *, allowed: str = "(-inf, inf)") -> np.ndarray:
    """`value` as a float NumPy array, or `TypeError` naming the parameter for text, `None`, booleans, ragged
    nesting and anything else that is not a real number or an array of them (the type test of `check_range`,
    without its range; `allowed` is the range quoted in the message). For concrete values only."""
    return _numbers(name, value, unit, allowed)


def check_real(name: str, value: Any, unit: str) -> None:
    """Raise `TypeError` naming the parameter unless `value` is a real number or an array of them (text, `None`,
    booleans, complex numbers, dicts are refused); an array's dtype is read without copying it to the host, so a
    large signal on an accelerator costs nothing. Nothing for tracers (their dtype is checked by JAX)."""
    if not is_concrete(value):
        return
    dtype = getattr(value, "dtype", None)
    if isinstance(value, (jax.Array, np.ndarray)) and dtype is not None:
        if not (jax.numpy.issubdtype(dtype, jax.numpy.floating) or jax.numpy.issubdtype(dtype, jax.numpy.integer)):
            raise TypeError(
                f"{name} = {short_repr(value)} is not a number: expected real values (dtype {dtype} given) {unit}"
            )
        return
    _numbers(name, value, unit, "(-inf, inf)")


def check_flag(name: str, value: Any) -> None:
    """Raise `TypeError` unless `value` is a boolean (a static switch: "no" or 0 would be read as a truth value)."""
    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{name} = {short_repr(value)} is not a boolean: expected True or False")


def check_range(
    name: str,
    value: Any,
    unit: str,
    *,
    lower: float | None = None,
    upper: float | None = None,
    lower_inclusive: bool = False,
    upper_inclusive: bool = True,
    shape: tuple[int, ...] | None = None,
) -> None:
    """Raise `ValueError` unless every entry of `value` is finite and inside the interval (and, given `shape`,
    `value` broadcasts to that shape); `TypeError` unless it is a real number or an array of them.

    The message names the parameter, the offending value, its unit and the allowed range, e.g.
    ``temperature = -3.0 K is outside the allowed range (0, inf) K``.
    """
    if not is_concrete(value):
        return
    allowed = _range_text(lower, upper, lower_inclusive, upper_inclusive)
    array = _numbers(name, value, unit, allowed)
    if shape is not None:
        try:
            fits = np.broadcast_shapes(array.shape, shape) == tuple(shape)
        except ValueError:
            fits = False
        if not fits:
            expected = "a single number" if shape == () else f"a number or {shape[0]} numbers"
            raise ValueError(f"{name} = {short_repr(value)} {unit} has shape {array.shape}: expected {expected}")
    bad = ~np.isfinite(array)
    if lower is not None:
        bad |= (array < lower) if lower_inclusive else (array <= lower)
    if upper is not None:
        bad |= (array > upper) if upper_inclusive else (array >= upper)
    if np.any(bad):
        offending = array[bad] if array.ndim else array
        raise ValueError(
            f"{name} = {_describe(np.asarray(offending))} {unit} is outside the allowed range {allowed} {unit}"
        )


def check_positive(name: str, value: Any, unit: str, *, shape: tuple[int, ...] | None = None) -> None:
    """Raise `ValueError` unless every entry of `value` is finite and strictly positive (see `check_range`)."""
    check_range(name, value, unit, lower=0.0, shape=shape)


def check_broadcast(**arrays: Any) -> None:
    """Raise `ValueError` naming the parameters and their shapes unless the (concrete) arrays broadcast together,
    e.g. ``mass of shape (2,) and volume of shape (3,) do not broadcast``; nothing for tracers."""
    if not is_concrete(tuple(arrays.values())):
        return
    shapes = {name: np.shape(value) for name, value in arrays.items()}
    try:
        np.broadcast_shapes(*shapes.values())
    except ValueError:
        described = [f"{name} of shape {shape}" for name, shape in shapes.items()]
        raise ValueError(f"{', '.join(described[:-1])} and {described[-1]} do not broadcast") from None


def check_choice(name: str, value: str, choices: tuple[str, ...]) -> None:
    """Raise `ValueError` unless `value` is one of `choices`."""
    if value not in choices:
        raise ValueError(f"{name} = {value!r} is not one of {', '.join(map(repr, choices))}")


def check_unit_interval(name: str, value: Any, *, shape: tuple[int, ...] | None = None) -> None:
    """Raise `ValueError` unless every entry of `value` lies in [0, 1] (valve openings)."""
    check_range(name, value, "(fraction open)", lower=0.0, upper=1.0, lower_inclusive=True, shape=shape)


def machine_memory() -> float | None:
    """This machine's physical memory, bytes (None where the system does not say)."""
    try:
        return float(os.sysconf("SC_PAGE_SIZE")) * float(os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, OSError, ValueError):
        return None


def check_allocation(what: str, n_bytes: float, advice: str) -> None:
    """Raise `ValueError` before allocating arrays of `n_bytes` that exceed this machine's physical memory: a run
    that cannot fit is refused with its size, instead of failing in the allocator."""
    total = machine_memory()
    if total is not None and not n_bytes <= total:
        raise ValueError(
            f"{what} needs {n_bytes / 2**30:.3g} GiB, more than this machine's {total / 2**30:.3g} GiB of memory: "
            f"{advice}"
        )


def check_seed(name: str, seed: Any) -> None:
    """Raise unless `seed` is an integer >= 0 (`numpy.random.default_rng`'s seed): the same seed gives the same
    random input, so `None` (fresh entropy) and booleans are refused."""
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)):
        raise TypeError(f"{name} = {short_repr(seed)} is not an integer: expected an integer >= 0")
    if seed < 0:
        raise ValueError(f"{name} = {seed} is outside the allowed range [0, inf)")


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


__all__ = [
    "as_numbers",
    "check_allocation",
    "check_broadcast",
    "check_choice",
    "check_flag",
    "check_positive",
    "check_range",
    "check_real",
    "check_seed",
    "check_unit_interval",
    "check_window",
    "is_concrete",
    "machine_memory",
    "short_repr",
]
