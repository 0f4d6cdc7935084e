"""Design variables: float fields of the strut or the vehicle named by a path, with bounds and a scaling.

A path starts at `strut` or `vehicle` and follows attribute names and integer indices, e.g.
`strut.accumulator_volumes[0]`, `strut.damper_coefficients[1]`, `strut.piston_area`, `strut.gas.thermal_time_constant`,
`vehicle.tyre_stiffness`. Where a vehicle model carries one strut per axle as a tuple, the axle is an index:
`strut[1].damper_coefficients[0]` (rear axle). Writing a value into a path returns a new frozen pytree (the
parameters are immutable), differentiably: a design variable is a traced scalar written with `.at[i].set`.

Bounds are enforced by reparametrisation with u unconstrained: x = lo (hi/lo)^sigmoid(u) on a log scale (volumes,
damping coefficients and stiffnesses act multiplicatively), x = lo + (hi - lo) sigmoid(u) on a linear scale.
"""

from __future__ import annotations

import dataclasses
import math
import re

import jax
import jax.numpy as jnp
import numpy as np

from hpsjax._checks import check_choice

SCALES = ("log", "linear")
ROOTS = ("strut", "vehicle")
_SEGMENT = re.compile(r"\.?([A-Za-z_][A-Za-z0-9_]*)|\[(\d+)\]")


def parse_path(path: str) -> tuple[str | int, ...]:
    """`"strut.accumulator_volumes[0]"` -> `("strut", "accumulator_volumes", 0)`; raises `ValueError` if malformed."""
    segments, position = [], 0
    for match in _SEGMENT.finditer(path):
        if match.start() != position or (position == 0 and path.startswith(".")):
            break
        segments.append(match.group(1) if match.group(1) is not None else int(match.group(2)))
        position = match.end()
    if position != len(path) or not segments or segments[0] not in ROOTS:
        raise ValueError(
            f"design variable path {path!r} is not of the form 'strut.field', 'strut.field[i]' or "
            f"'vehicle.field' (roots: {', '.join(ROOTS)})"
        )
    return tuple(segments)


def _static_fields(obj) -> set[str]:
    return {f.name for f in dataclasses.fields(obj) if f.metadata.get("static")}


def get_path(root, segments):
    """The value at `segments` (without the root name) inside `root`."""
    value = root
    for segment in segments:
        if isinstance(segment, int):
            value = (
                value[segment]
                if isinstance(value, (tuple, list)) and _is_tree(value[0])
                else jnp.asarray(value, dtype=float)[segment]
            )
        else:
            value = getattr(value, segment)
    return value


def _is_tree(value) -> bool:
    return dataclasses.is_dataclass(value)


def set_path(root, segments, value):
    """A copy of `root` with `value` written at `segments` (frozen dataclasses replaced, arrays updated)."""
    if not segments:
        return value
    head, rest = segments[0], segments[1:]
    if isinstance(head, int):
        if isinstance(root, (tuple, list)) and _is_tree(root[0]):
            items = list(root)
            items[head] = set_path(items[head], rest, value)
            return type(root)(items)
        array = jnp.asarray(root, dtype=float)
        return array.at[head].set(set_path(array[head], rest, value))
    return dataclasses.replace(root, **{head: set_path(getattr(root, head), rest, value)})


def assign(vehicle, strut, values: dict):
    """(vehicle, strut) with each value of `values` (a dict path -> value) written at its path."""
    parts = {"strut": strut, "vehicle": vehicle}
    for path, value in values.items():
        root, *rest = parse_path(path)
        parts[root] = set_path(parts[root], tuple(rest), value)
    return parts["vehicle"], parts["strut"]


def check_path(path: str, strut, vehicle) -> None:
    """Raise `ValueError` unless `path` names a float (differentiable) field of `strut` or `vehicle`."""
    segments = parse_path(path)
    obj = {"strut": strut, "vehicle": vehicle}[segments[0]]
    for i, segment in enumerate(segments[1:]):
        where = ".".join(str(s) for s in segments[: i + 1])
        if isinstance(segment, int):
            size = len(obj) if isinstance(obj, (tuple, list)) else int(np.size(obj))
            if not 0 <= segment < size or np.ndim(obj) == 0 and not isinstance(obj, (tuple, list)):
                raise ValueError(f"design variable {path!r}: index [{segment}] is outside {where} (length {size})")
        elif not _is_tree(obj) or segment not in {f.name for f in dataclasses.fields(obj)}:
            fields = sorted(f.name for f in dataclasses.fields(obj)) if _is_tree(obj) else []
            raise ValueError(
                f"design variable {path!r}: {where} has no field {segment!r}"
                + (f" (fields: {', '.join(fields)})" if fields else "")
            )
        elif segment in _static_fields(obj):
            raise ValueError(f"design variable {path!r}: {segment!r} is a static choice, not a float field")
        obj = get_path(obj, (segment,))
    if _is_tree(obj) or obj is None or isinstance(obj, (str, bool)):
        raise ValueError(f"design variable {path!r} does not name a float field (it holds {obj!r})")
    if np.size(obj) != 1:
        raise ValueError(f"design variable {path!r} holds {np.size(obj)} values: add an index, e.g. {path}[0]")


#: fields whose physical range ends at a value a design variable's bound may equal: field name -> (lower limit,
#: what it is, upper limit, what it is) (a `None` limit: no such end). A bound there is not a search range to widen.
PHYSICAL_LIMITS = {
    "valve3_open": (0.0, "valve 3 fully closed", 1.0, "valve 3 fully open"),
    "bypass_valves_open": (0.0, "the bypass valve fully closed", 1.0, "the bypass valve fully open"),
    "tyre_damping": (0.0, "no tyre damping", None, None),
}


def physical_limit(variable: Variable, side: str) -> str | None:
    """Where a variable's `side` ("lower" or "upper") bound equals the physical limit of its field
    (`PHYSICAL_LIMITS`, e.g. 1 = fully open for a valve opening): a phrase saying so; otherwise `None`."""
    check_choice("side", side, ("lower", "upper"))
    field = next((s for s in reversed(variable.segments) if isinstance(s, str)), None)
    if field not in PHYSICAL_LIMITS:
        return None
    low, low_what, high, high_what = PHYSICAL_LIMITS[field]
    limit, what = (low, low_what) if side == "lower" else (high, high_what)
    bound = variable.lower if side == "lower" else variable.upper
    if limit is None or bound != limit:
        return None
    return f"{bound:g} is the physical limit of {field} ({what})"


@dataclasses.dataclass(frozen=True)
class Variable:
    """One design variable.

    Attributes:
        path: where it lives, e.g. `"strut.accumulator_volumes[0]"` or `"vehicle.tyre_stiffness"` (see module doc).
        lower, upper: bounds, SI units of the field (lower > 0 on a log scale).
        scale: "log" (default) or "linear".
        name: key of the variable in designs and results; default the path.
        reason: why the bounds lie where they do, when one is a physical limit rather than a search range (e.g.
            "the upper bound is the package space: ..."); quoted by the warning of an optimum at a bound.
    """

    path: str
    lower: float
    upper: float
    scale: str = "log"
    name: str | None = None
    reason: str | None = None

    def __post_init__(self):
        parse_path(self.path)
        check_choice("scale", self.scale, SCALES)
        for bound in ("lower", "upper"):
            value = getattr(self, bound)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
                raise TypeError(f"{bound} bound of {self.key} = {value!r} is not a number: expected a finite number")
            if not math.isfinite(value):
                raise ValueError(f"{bound} bound of {self.key} = {value!r} must be a finite number")
        if self.scale == "log" and not self.lower > 0:
            raise ValueError(
                f"lower bound of {self.key} = {self.lower} is outside the allowed range (0, inf) "
                f"for a log-scaled variable (use scale='linear')"
            )
        if not self.upper > self.lower:
            raise ValueError(f"upper bound of {self.key} = {self.upper} must exceed the lower bound {self.lower}")

    @property
    def key(self) -> str:
        return self.path if self.name is None else self.name

    @property
    def segments(self) -> tuple:
        return parse_path(self.path)

    def to_value(self, u):
        """Bounded value from the unconstrained coordinate u."""
        s = jax.nn.sigmoid(u)
        if self.scale == "log":
            return self.lower * (self.upper / self.lower) ** s
        return self.lower + (self.upper - self.lower) * s

    def fraction(self, x):
        """Position of x in the box on the variable's scale, 0 at the lower and 1 at the upper bound."""
        if self.scale == "log":
            return jnp.log(x / self.lower) / math.log(self.upper / self.lower)
        return (x - self.lower) / (self.upper - self.lower)

    def to_unconstrained(self, x):
        r = jnp.clip(self.fraction(jnp.asarray(x, dtype=float)), 1e-6, 1 - 1e-6)
        return jnp.log(r) - jnp.log1p(-r)

    def axis(self, n: int) -> np.ndarray:
        """n grid values over the box on the variable's scale."""
        if self.scale == "log":
            return np.geomspace(self.lower, self.upper, n)
        return np.linspace(self.lower, self.upper, n)

    def centre(self) -> float:
        """The middle of the box on the variable's scale (the default start)."""
        return float(self.to_value(0.0))


@dataclasses.dataclass(frozen=True)
class Box:
    """The box of a study's variables: maps designs (dicts name -> SI value) to unconstrained coordinates.

    `Box(lower={...}, upper={...})` builds log-scaled variables by name only (no path; for objectives that are
    plain functions of the design); `Box.of(variables)` is the box of a study.
    """

    lower: dict
    upper: dict
    scale: dict | None = None

    def __post_init__(self):
        for name in self.lower:
            if name not in self.upper:
                raise ValueError(f"design variable {name!r} has a lower bound but no upper bound")
            Variable(
                path="strut." + "x",
                lower=self.lower[name],
                upper=self.upper[name],
                scale=(self.scale or {}).get(name, "log"),
                name=name,
            )

    @classmethod
    def of(cls, variables) -> Box:
        return cls(
            lower={v.key: v.lower for v in variables},
            upper={v.key: v.upper for v in variables},
            scale={v.key: v.scale for v in variables},
        )

    def variable(self, name: str) -> Variable:
        return Variable(
            path="strut.x",
            lower=self.lower[name],
            upper=self.upper[name],
            scale=(self.scale or {}).get(name, "log"),
            name=name,
        )

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.lower)

    def to_design(self, u: dict) -> dict:
        return {k: self.variable(k).to_value(u[k]) for k in self.names}

    def to_unconstrained(self, x: dict) -> dict:
        return {k: self.variable(k).to_unconstrained(x[k]) for k in self.names}

    def centre(self) -> dict:
        return {k: self.variable(k).centre() for k in self.names}

    def axes(self, n: int) -> dict:
        return {k: self.variable(k).axis(n) for k in self.names}

    def grid(self, n: int) -> dict:
        """An n x n (x ...) grid over the box, flattened: each value has shape (n^d,)."""
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 2:
            raise ValueError(f"n = {n!r} grid points per variable is outside the allowed range: an integer >= 2")
        mesh = np.meshgrid(*self.axes(n).values(), indexing="ij")
        return {k: jnp.asarray(m.ravel()) for k, m in zip(self.names, mesh)}


__all__ = [
    "PHYSICAL_LIMITS",
    "SCALES",
    "Box",
    "Variable",
    "assign",
    "check_path",
    "get_path",
    "parse_path",
    "physical_limit",
    "set_path",
]
