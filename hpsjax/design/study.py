"""A design study: a vehicle, a strut, an excitation, design variables, an objective metric and constraints.

The penalised objective of a design x (Els 2006 and van der Westhuizen & Els 2015 minimise a metric subject to
stroke, pressure and tyre-contact limits; here the limits enter an exterior quadratic penalty on normalised,
smoothed constraint functions g_i <= 0):

    J(x) = f(x) + f_scale * mu * sum_i max(0, g_i(x) + margin)^2,

    g_pressure = smoothmax(p_gas)/p_limit - 1                          (peak gas pressure, default 40 MPa)
    g_bump     = smoothmax(x + x_0)/(bump_travel - margin) - 1        (no end-stop contact beyond the margin)
    g_rebound  = smoothmax(-(x + x_0))/(rebound_travel - margin) - 1
    g_liftoff  = 1 - smoothmin(F_tyre)/(liftoff_margin * F_static)   (no tyre lift-off)
    g_stroke   = p_full_stroke/p_limit - 1                              (the whole bump stroke from rest)
    g_cones    = lane_violation/lane_violation_scale                     (cone courses: no cone struck)
    g_bound    = metric/upper - 1 or 1 - metric/lower                  (user bounds on any summary metric)

with smoothmax(y) = logsumexp(beta y)/beta over time (beta = 400, within 0.5 % of the maximum). Why a penalty and
not an augmented Lagrangian: the studies have a few design variables and one or two active constraints; a stiff
quadratic penalty (mu = 1e3) keeps the L-BFGS iterations smooth and needs no outer loop, and every reported design
is checked against the hard (non-smoothed) limits (`feasible`).

The full-stroke pressure p_full_stroke is the gas pressure after a compression through the whole stroke left to
the bump stop from the static state, fast enough to be adiabatic, in the strut's own gas model
(`hpsjax.gas.isentrope`: the real-gas isentrope for `bwr-ee`), at the study's load and, where
`Constraints.full_stroke_sprung_mass` is given, also at that (heaviest) load: a levelled strut's gas shrinks as the
load grows, so a design whose full stroke just meets the limit at the nominal load exceeds it when laden.

On a cone course (`Study.course`, the full vehicle driven through ISO 3888-1) the lane violation is the largest
distance by which a corner of the body's footprint goes past a lane's cone line (`hpsjax.manoeuvre.course_result`,
0 for a clean run); its penalty is max(0, g_cones)^2 without the inner margin (g_cones >= 0), and a design is
feasible only with no cone struck.

The study calls the simulator only through its public API (`hpsjax.simulation.simulate`, `summary_metrics`,
`make_setup`); the metric names are those of `summary_metrics` (units in `hpsjax.simulation.METRIC_UNITS`).
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np

from hpsjax import full_vehicle
from hpsjax._checks import check_choice, check_positive
from hpsjax.design.variables import Box, Variable, assign, check_path
from hpsjax.full_vehicle import FullExcitation, FullVehicle, course_metrics
from hpsjax.gas import _isentrope
from hpsjax.simulation import METRIC_UNITS, Excitation, make_setup, simulate, summary_metrics
from hpsjax.strut import Strut

GRADIENT_MODES = ("auto", "forward", "reverse")
#: below this many design variables "auto" takes forward mode (one tangent per variable, no stored trajectory);
#: above it reverse mode through the checkpointed scan (cost independent of the number of variables)
FORWARD_MODE_MAX_VARIABLES = 4
_OUTPUTS = (
    "body_acceleration",
    "body_position",
    "compression",
    "end_stop_force",
    "gas_pressure",
    "gas_temperature",
    "gas_volume",
    "tyre_force",
)
#: what the full vehicle's metrics (`hpsjax.full_vehicle.summary_metrics`, `course_metrics`) read besides
_FULL_OUTPUTS = _OUTPUTS + (
    "body_velocity",
    "lateral_acceleration",
    "lateral_tyre_force",
    "planar_position",
    "yaw_rate",
)
_BETA = 400.0


@dataclasses.dataclass(frozen=True)
class Bound:
    """A bound on one of `summary_metrics`' metrics (e.g. `Bound("peak_roll_angle", upper=0.1)`), SI units."""

    metric: str
    upper: float | None = None
    lower: float | None = None

    def __post_init__(self):
        check_choice("metric", self.metric, tuple(METRIC_UNITS))
        if self.upper is None and self.lower is None:
            raise ValueError(f"bound on {self.metric}: give upper, lower or both")
        for side in ("upper", "lower"):
            value = getattr(self, side)
            if value is not None:
                check_positive(f"{side} bound on {self.metric}", value, METRIC_UNITS[self.metric], shape=())
        if self.upper is not None and self.lower is not None and not float(self.lower) < float(self.upper):
            unit = METRIC_UNITS[self.metric]
            raise ValueError(
                f"bound on {self.metric}: lower = {self.lower!r} {unit} is not below upper = {self.upper!r} {unit} "
                "(no design could satisfy both)"
            )


@dataclasses.dataclass(frozen=True)
class Constraints:
    """Inequality constraints of a design study (a limit of `None` switches that constraint off).

    Attributes:
        peak_gas_pressure: limit on the gas pressure during the run and after a full bump stroke, Pa (Els 1993
            worked up to 40 MPa).
        travel_margin: clearance kept from each end stop, m.
        liftoff_margin: smallest tyre force allowed, as a fraction of the static tyre force.
        full_stroke: also limit the gas pressure after a full bump stroke from rest (`full_stroke_pressure`).
        full_stroke_sprung_mass: a sprung mass (kg, as the study's vehicle counts it: per corner, per axle or the
            whole body) at which the full-stroke pressure is limited too, besides the study's load: the heaviest
            load the design must carry (e.g. the gross vehicle mass's share); `None`: only the study's load.
        cone_strikes: on a cone course (`Study.course`), penalise the lane violation and call a design feasible
            only with no cone struck.
        lane_violation_scale: the lane violation that counts as g_cones = 1, m.
        bounds: bounds on summary metrics (`Bound`).
        penalty: weight mu of the quadratic penalty.
        inner_margin: the penalty acts on g_i + inner_margin, so that its optimum (which an exterior penalty
            leaves slightly outside the constraint) is feasible for the hard constraint.
    """

    peak_gas_pressure: float | None = 40e6  # Pa
    travel_margin: float | None = 0.005  # m
    liftoff_margin: float | None = 0.05  # (fraction of static tyre force)
    full_stroke: bool = True
    full_stroke_sprung_mass: float | None = None  # kg
    cone_strikes: bool = True
    lane_violation_scale: float = 0.05  # m
    bounds: tuple[Bound, ...] = ()
    penalty: float = 1e3
    inner_margin: float = 2e-3

    def __post_init__(self):
        if self.peak_gas_pressure is not None:
            check_positive("peak_gas_pressure", self.peak_gas_pressure, "Pa")
        if self.travel_margin is not None:
            check_positive("travel_margin", self.travel_margin, "m")
        if self.liftoff_margin is not None:
            check_positive("liftoff_margin", self.liftoff_margin, "(fraction of static tyre force)")
        if self.full_stroke_sprung_mass is not None:
            check_positive("full_stroke_sprung_mass", self.full_stroke_sprung_mass, "kg")
        check_positive("lane_violation_scale", self.lane_violation_scale, "m")
        check_positive("penalty", self.penalty, "(dimensionless)")


def _validate(vehicle, strut) -> None:
    """`validate()` of a strut and a vehicle (the full vehicle's checks its tyre and rear strut too)."""
    strut.validate()
    check = getattr(vehicle, "validate", None)
    if check is not None:
        check()


def _smooth_max(x):
    return jax.nn.logsumexp(_BETA * jnp.ravel(x)) / _BETA


def connected_gas_volume(strut: Strut, static_volumes):
    """Static gas volume on the cylinder: accumulator 1, plus accumulator 2 as far as valve 3 is open, m^3."""
    open3 = 0.0 if strut.single_accumulator else strut.valve3_open
    return static_volumes[..., 0] + open3 * static_volumes[..., 1]


def full_stroke_pressure(strut: Strut, charge):
    """Gas pressure after a fast compression through the whole bump stroke from the static state, Pa.

    The connected static gas volume V (`connected_gas_volume`) shrinks by A s, with s the travel left to the bump
    stop; the end state follows the strut's gas model from the static state (P_s, T_a) by `hpsjax.gas.isentrope`
    (the real-gas isentrope for `bwr-ee`; P_s (V/(V - A s))^n only for `ideal-adiabatic`). Beyond A s/V = 0.95,
    where the gas would be all but used up, it continues linearly in A s/V, so that a penalty on it stays finite
    and differentiable.

    Args:
        strut: the strut.
        charge: its `hpsjax.strut.Charge` (one strut: the static state at the load of interest).
    """
    volume = connected_gas_volume(strut, charge.static_volumes)
    # a static position at or beyond the bump stop leaves no stroke (a load warning reports it)
    travel = jnp.maximum(strut.bump_travel - charge.static_offset, 0.0)
    used = strut.piston_area * travel / volume
    used_safe = jnp.minimum(used, 0.95)
    # unchecked: near a used-up charge the end state may leave the gas model's range (a strong compression of the
    # real gases beyond 2000 K); the value is then a penalty, and the load warnings say that the gas is used up
    pressure, _ = _isentrope(
        strut.gas, charge.static_pressure, strut.gas.ambient_temperature, 1.0 / (1.0 - used_safe), check_end=False
    )
    return pressure + charge.static_pressure * 1e3 * jnp.maximum(used - 0.95, 0.0)


def strut_states(vehicle, strut: Strut):
    """(struts, charge) of every wheel of a vehicle at its load: the strut and its `Charge`, leaves with a leading
    axis of `vehicle.n_struts` (the full vehicle's per-axle struts; the one strut of the other models repeated)."""
    setup = make_setup(vehicle, strut)
    struts = getattr(setup, "corner_strut", None)
    if struts is None:
        n = vehicle.n_struts
        struts = jax.tree_util.tree_map(
            lambda x: jnp.broadcast_to(jnp.asarray(x, dtype=float), (n, *jnp.shape(x))), strut
        )
    return struts, setup.charge


def contact_statistics(history: dict, dt: float) -> dict:
    """Tyre lift-off and end-stop contact of a run, per wheel and strut, from its `tyre_force` and `end_stop_force`
    histories (time last): the time off the ground or on each stop (s), the number of lift-offs, the minimum tyre
    force and the peak stop forces (N). The numbers of `hpsjax.design.run_warnings`' sentences.

    Each group of statistics where its outputs are in `history` (cheap reductions, traceable); with more of the
    history, more:
    - `cylinder_pressure` (W, N): the oil's cavitation, which the model does not represent: per strut the time with a
      negative absolute cylinder pressure (`cavitation_time`, s), how often (`cavitation_episodes`), the minimum
      pressure (`min_cylinder_pressure`, Pa) and when (`min_cylinder_pressure_time`, s), and with `strut_force`
      the strut force then (`strut_force_at_min_cylinder_pressure`, N);
    - `gas_pressure`, `gas_temperature` (W, 2, N): per strut the lowest and highest over both accumulators
      (`min_gas_pressure_per_strut`, `peak_gas_pressure_per_strut` (Pa), `min_gas_temperature_per_strut`,
      `peak_gas_temperature_per_strut` (K)), against the gas models' validated envelope;
    - `body_position` (B, N) with B > 1: `peak_body_angle`, the peak |roll| (and |pitch| on the full vehicle) over
      the whole run (rad), against the small-angle kinematics.
    """
    out = {}
    if "tyre_force" in history:
        tyre = history["tyre_force"]
        lifted = tyre <= 0.0
        out["liftoff_time"] = dt * jnp.sum(lifted, axis=-1)
        out["liftoff_episodes"] = jnp.sum(lifted[..., 1:] & ~lifted[..., :-1], axis=-1) + lifted[..., 0]
        out["min_tyre_force_per_wheel"] = jnp.min(tyre, axis=-1)
    if "end_stop_force" in history:
        stop = history["end_stop_force"]
        out["bump_stop_time"] = dt * jnp.sum(stop > 0.0, axis=-1)
        out["rebound_stop_time"] = dt * jnp.sum(stop < 0.0, axis=-1)
        out["peak_bump_stop_force"] = jnp.max(jnp.maximum(stop, 0.0), axis=-1)
        out["peak_rebound_stop_force"] = jnp.max(jnp.maximum(-stop, 0.0), axis=-1)
    if "cylinder_pressure" in history:
        pc = history["cylinder_pressure"]
        cavitating = pc < 0.0
        lowest = jnp.argmin(pc, axis=-1)
        out["cavitation_time"] = dt * jnp.sum(cavitating, axis=-1)
        out["cavitation_episodes"] = jnp.sum(cavitating[..., 1:] & ~cavitating[..., :-1], axis=-1) + cavitating[..., 0]
        out["min_cylinder_pressure"] = jnp.min(pc, axis=-1)
        out["min_cylinder_pressure_time"] = dt * lowest
        if "strut_force" in history:
            force = jnp.take_along_axis(history["strut_force"], lowest[..., None], axis=-1)[..., 0]
            out["strut_force_at_min_cylinder_pressure"] = force
    for name, unit in (("gas_pressure", "pressure"), ("gas_temperature", "temperature")):
        if name in history:
            out[f"min_gas_{unit}_per_strut"] = jnp.min(history[name], axis=(-2, -1))
            out[f"peak_gas_{unit}_per_strut"] = jnp.max(history[name], axis=(-2, -1))
    if "body_position" in history and history["body_position"].shape[-2] > 1:
        out["peak_body_angle"] = jnp.max(jnp.abs(history["body_position"][..., 1:, :]), axis=-1)
    return out


@dataclasses.dataclass(frozen=True)
class Study:
    """A design study.

    Attributes:
        vehicle: vehicle model (`QuarterCar`, `RollPlane`, `FullVehicle`, or any model `simulate` takes) at the
            nominal load; the accumulators are charged at this load.
        strut: base strut; the design variables overwrite some of its (or the vehicle's) fields.
        excitation: inputs at half steps (`hpsjax.simulation.Excitation`, `Excitation.from_road`; for a
            `FullVehicle` an `hpsjax.full_vehicle.FullExcitation`, `road_excitation`, with its driver and path).
        dt: time step, s.
        variables: the design variables (`Variable`: path, bounds, scaling).
        metric: the objective, a key of `summary_metrics` (e.g. "rms_roll_angle", "wk_rms_sprung_acceleration";
            for a `FullVehicle` also the keys of `hpsjax.full_vehicle.summary_metrics` and, with a `course`, of
            `course_metrics`, e.g. "rms_roll_on_course"), or a function (trajectory, dt) -> scalar.
        constraints: the constraints.
        name: a label for reports.
        metric_scale: typical size of the metric (its unit), which weights the penalty against it.
        window: (start, end) in s for the roll metrics (`summary_metrics`' window).
        gradient: "auto", "forward" or "reverse": forward-mode derivatives (one tangent per variable) or reverse
            mode through the checkpointed scan (`simulate(..., checkpoint=True)`); "auto" takes forward mode for
            up to `FORWARD_MODE_MAX_VARIABLES` variables.
        course: a cone course (`hpsjax.manoeuvre.Course`) the full vehicle is driven through (its path is the
            driver's): adds `course_metrics` (cone strikes, path deviation, lane violation, RMS roll on the course)
            to the metrics and the cone constraint (`Constraints.cone_strikes`); `None` for none.
        batch: designs or loads per vmapped call of `evaluate_batch` (grids, load sweeps, the optimum's final
            evaluation): every call has this size (the last one padded), so that one compilation serves them all.
    """

    vehicle: object
    strut: Strut
    excitation: Excitation
    dt: float
    variables: tuple[Variable, ...]
    metric: str | Callable = "wk_rms_sprung_acceleration"
    constraints: Constraints = Constraints()
    name: str = "study"
    metric_scale: float = 1.0
    window: tuple[float, float] | None = None
    gradient: str = "auto"
    course: object = None
    batch: int = 64

    def __post_init__(self):
        object.__setattr__(self, "variables", tuple(self.variables))
        if not self.variables:
            raise ValueError("a study needs at least one design variable")
        if self.full:
            if not isinstance(self.excitation, FullExcitation):
                raise TypeError(
                    "excitation must be an hpsjax.full_vehicle.FullExcitation for a FullVehicle "
                    "(e.g. hpsjax.full_vehicle.road_excitation)"
                )
        elif not isinstance(self.excitation, Excitation):
            raise TypeError("excitation must be an hpsjax.simulation.Excitation (e.g. Excitation.from_road)")
        if self.course is not None and not self.full:
            raise ValueError("a cone course needs a FullVehicle (the other models have no planar motion)")
        check_positive("dt", self.dt, "s")
        check_positive("metric_scale", self.metric_scale, "(unit of the metric)")
        check_choice("gradient", self.gradient, GRADIENT_MODES)
        if not isinstance(self.batch, int) or self.batch < 1:
            raise ValueError(f"batch = {self.batch!r} is outside the allowed range [1, inf) (an int)")
        if isinstance(self.metric, str):
            check_choice("metric", self.metric, tuple(self.metric_units))
            if "roll" in self.metric and self.vehicle.n_struts < 2:
                raise ValueError(f"metric = {self.metric!r} needs a vehicle with roll (the quarter car has none)")
        keys = [v.key for v in self.variables]
        if len(set(keys)) != len(keys):
            raise ValueError(f"design variable names must be distinct: {keys}")
        for v in self.variables:
            check_path(v.path, self.strut, self.vehicle)
        self._check_variable_bounds()
        roads = self.excitation.road_height.shape[0]
        if roads != self.vehicle.n_struts:
            raise ValueError(f"excitation has {roads} road track(s), the vehicle {self.vehicle.n_struts} wheel(s)")

    def _check_variable_bounds(self) -> None:
        """Refuse a box that reaches outside a field's physical range, before anything is compiled: the base strut
        and vehicle must pass their `validate()`, and so must they with each variable's lower and upper bound
        written into its field (the other fields at their base values)."""
        _validate(self.vehicle, self.strut)
        for v in self.variables:
            for side in ("lower", "upper"):
                bound = getattr(v, side)
                try:
                    _validate(*assign(self.vehicle, self.strut, {v.path: bound}))
                except (TypeError, ValueError) as error:
                    name = repr(v.key) if v.key == v.path else f"{v.key!r} ({v.path})"
                    raise ValueError(
                        f"design variable {name}: its {side} bound {bound!r} is outside the field's physical range "
                        f"({error}); choose bounds inside that range"
                    ) from None

    @property
    def full(self) -> bool:
        """Whether the vehicle is a `FullVehicle`."""
        return isinstance(self.vehicle, FullVehicle)

    @property
    def metric_units(self) -> dict:
        """The unit of every metric the study reports (`METRIC_UNITS`, plus the full vehicle's)."""
        units = dict(METRIC_UNITS)
        if self.full:
            units.update(full_vehicle.METRIC_UNITS)
            if self.course is None:
                for key in ("cone_strikes", "max_path_deviation", "max_lane_violation"):
                    units.pop(key)
                for key in ("rms_roll_on_course", "peak_roll_on_course"):
                    units.pop(key)
        return units

    @property
    def box(self) -> Box:
        return Box.of(self.variables)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(v.key for v in self.variables)

    @property
    def metric_name(self) -> str:
        return self.metric if isinstance(self.metric, str) else getattr(self.metric, "__name__", "objective")

    @property
    def metric_unit(self) -> str:
        return self.metric_units.get(self.metric_name, "")

    @property
    def duration(self) -> float:
        return self.excitation.n_steps * self.dt

    @property
    def gradient_mode(self) -> str:
        """The resolved gradient mode, "forward" or "reverse"."""
        if self.gradient != "auto":
            return self.gradient
        return "forward" if len(self.variables) <= FORWARD_MODE_MAX_VARIABLES else "reverse"

    def replace(self, **changes) -> Study:
        return dataclasses.replace(self, **changes)

    def configure(self, design: dict, sprung_mass=None):
        """(vehicle, strut) with the design variables written into their fields and, optionally, another
        sprung mass (kg; the charges stay those of the nominal load)."""
        vehicle, strut = assign(self.vehicle, self.strut, {v.path: design[v.key] for v in self.variables})
        if sprung_mass is not None:
            nominal = vehicle.sprung_mass if vehicle.nominal_sprung_mass is None else vehicle.nominal_sprung_mass
            vehicle = vehicle.replace(sprung_mass=sprung_mass, nominal_sprung_mass=nominal)
        return vehicle, strut

    def apply(self, design: dict) -> Strut:
        """The strut of a design."""
        return self.configure(design)[1]

    def simulate(self, design: dict, sprung_mass=None, outputs=None):
        """The study's run of one design (`hpsjax.simulation.simulate`; traceable); `outputs` default: those the
        metrics and constraints read."""
        outputs = (_FULL_OUTPUTS if self.full else _OUTPUTS) if outputs is None else outputs
        vehicle, strut = self.configure(design, sprung_mass)
        return simulate(
            vehicle, strut, self.excitation, self.dt, outputs=outputs, checkpoint=self.gradient_mode == "reverse"
        )

    def evaluate(self, design: dict, sprung_mass=None) -> tuple[jax.Array, dict]:
        """Penalised objective J and the auxiliary results for one design at one sprung mass (kg).

        Pure and traceable: jit, grad and vmap it (over designs or masses). `aux` holds `metric` (the objective
        metric), `metrics` (every `summary_metrics` value), `peak_gas_pressure` (Pa), `max_compression` and
        `max_extension` (m, from the nominal static position, where the end stops are fixed), `min_tyre_force`
        (N), `full_stroke_pressure` (Pa), `constraint_values` (the g_i), `hard_constraints` (each hard limit by
        name: `satisfied`, its `value` and `limit`, see `constraint_warnings`) and `feasible` (the hard limits hold).
        """
        traj = self.simulate(design, sprung_mass)
        h, c = traj.history, self.constraints
        all_metrics = self.metrics(traj)
        value = all_metrics[self.metric] if isinstance(self.metric, str) else self.metric(traj, self.dt)
        ch = traj.setup.charge
        travel = h["compression"] + ch.static_offset[:, None]
        tyre = h["tyre_force"] / traj.setup.static_tyre_force[:, None]
        struts, charges = strut_states(*self.configure(design, sprung_mass))
        stroke = jnp.max(jax.vmap(full_stroke_pressure)(struts, charges))
        if c.full_stroke_sprung_mass is not None:
            laden = strut_states(*self.configure(design, c.full_stroke_sprung_mass))
            stroke = jnp.maximum(stroke, jnp.max(jax.vmap(full_stroke_pressure)(*laden)))
        # g: the smoothed, normalised constraint functions of the penalty; hard: name -> (holds, value, limit) of
        # the hard (non-smoothed) limits, whose conjunction is `feasible` (and `constraint_warnings`' numbers)
        g, hard = {}, {}
        if c.peak_gas_pressure is not None:
            g["pressure"] = _smooth_max(h["gas_pressure"] / c.peak_gas_pressure) - 1.0
            peak = jnp.max(h["gas_pressure"])
            hard["peak_gas_pressure"] = (peak <= c.peak_gas_pressure, peak, c.peak_gas_pressure)
            if c.full_stroke:
                g["stroke"] = stroke / c.peak_gas_pressure - 1.0
                hard["full_stroke_pressure"] = (g["stroke"] <= 0, stroke, c.peak_gas_pressure)
        if c.travel_margin is not None:
            bump_room = struts.bump_travel[:, None] - c.travel_margin
            rebound_room = struts.rebound_travel[:, None] - c.travel_margin
            g["bump"] = _smooth_max(travel / bump_room) - 1.0
            g["rebound"] = _smooth_max(-travel / rebound_room) - 1.0
            for name, excursion, room in (("bump", travel, bump_room), ("rebound", -travel, rebound_room)):
                # the strut that comes closest to (or goes furthest past) its stop's margin
                excess = jnp.max(excursion - room, axis=-1)
                k = jnp.argmax(excess)
                hard[f"{name}_travel"] = (jnp.all(excursion <= room), excess[k] + room[k, 0], room[k, 0])
        if c.liftoff_margin is not None:
            g["liftoff"] = 1.0 + _smooth_max(-tyre) / c.liftoff_margin
            hard["liftoff"] = (jnp.min(tyre) >= c.liftoff_margin, jnp.min(tyre), jnp.asarray(c.liftoff_margin))
        for b in c.bounds:
            m = all_metrics[b.metric]
            if b.upper is not None:
                g[f"{b.metric}_upper"] = m / b.upper - 1.0
                hard[f"{b.metric}_upper"] = (m <= b.upper, m, jnp.asarray(float(b.upper)))
            if b.lower is not None:
                g[f"{b.metric}_lower"] = 1.0 - m / b.lower
                hard[f"{b.metric}_lower"] = (m >= b.lower, m, jnp.asarray(float(b.lower)))
        penalty = sum(jnp.maximum(v + c.inner_margin, 0.0) ** 2 for v in g.values())
        if self.course is not None and c.cone_strikes:
            # the lane violation is >= 0 and exactly 0 for a clean run: no inner margin (it would always act)
            g["cones"] = all_metrics["max_lane_violation"] / c.lane_violation_scale
            penalty = penalty + jnp.maximum(g["cones"], 0.0) ** 2
            strikes = all_metrics["cone_strikes"]
            hard["cone_strikes"] = (strikes == 0, strikes, jnp.asarray(0.0))
        objective = value + self.metric_scale * c.penalty * penalty
        feasible = jnp.all(jnp.stack([ok for ok, _, _ in hard.values()])) if hard else jnp.asarray(True)
        aux = {
            "metric": value,
            # per wheel and strut, for the warnings: time off the ground or on a stop (s), lift-off episodes
            **contact_statistics(h, self.dt),
            "metrics": all_metrics,
            "peak_gas_pressure": jnp.max(h["gas_pressure"]),
            "max_compression": jnp.max(travel),
            "max_extension": jnp.max(-travel),
            "min_tyre_force": jnp.min(h["tyre_force"]),
            "full_stroke_pressure": stroke,
            "feasible": feasible,
            "constraint_values": g,
            "hard_constraints": {
                k: {"satisfied": ok, "value": jnp.asarray(v, dtype=float), "limit": jnp.asarray(lim, dtype=float)}
                for k, (ok, v, lim) in hard.items()
            },
        }
        return objective, aux

    def metrics(self, trajectory) -> dict:
        """Every metric of a run of the study (`summary_metrics`; for a `FullVehicle` those of
        `hpsjax.full_vehicle.summary_metrics`, plus `course_metrics` on a course)."""
        if not self.full:
            return summary_metrics(trajectory, self.dt, window=self.window)
        out = full_vehicle.summary_metrics(trajectory, self.dt, window=self.window)
        if self.course is not None:
            out.update(course_metrics(trajectory, self.course))
        return out

    @functools.cached_property
    def _batched_evaluate(self):
        # one jitted vmap per study (cached on the instance): every batch has the size `batch`
        return jax.jit(jax.vmap(self.evaluate))

    def evaluate_batch(self, designs: dict, sprung_masses, *, progress: Callable | None = None):
        """`evaluate` over n designs at n sprung masses (each value of `designs` and `sprung_masses` of shape
        (n,), kg), vmapped in calls of `batch` (the last padded by repeating its last entry): one compilation for
        every grid, load sweep and single evaluation of the study. Returns (J, aux) as NumPy arrays of leading
        axis n; `progress` is called with the number done after each call."""
        masses = np.asarray(sprung_masses, dtype=float)
        n = masses.shape[0]
        args = ({k: np.broadcast_to(np.asarray(designs[k], dtype=float), (n,)) for k in self.names}, masses)
        parts = []
        for start in range(0, n, self.batch):
            size = min(self.batch, n - start)
            part = jax.tree_util.tree_map(lambda x, s=start: x[s : s + self.batch], args)
            if size < self.batch:
                part = jax.tree_util.tree_map(
                    lambda x, k=size: np.concatenate([x, np.repeat(x[-1:], self.batch - k, 0)]), part
                )
            out = self._batched_evaluate(*part)
            parts.append(jax.tree_util.tree_map(lambda x, k=size: np.asarray(x)[:k], out))
            if progress is not None:
                progress(size)
        return jax.tree_util.tree_map(lambda *xs: np.concatenate(xs), *parts)

    @property
    def nominal_sprung_mass(self) -> float:
        """The sprung mass at which the accumulators are charged (the vehicle's nominal one), kg."""
        v = self.vehicle
        return float(v.sprung_mass if v.nominal_sprung_mass is None else v.nominal_sprung_mass)

    def evaluate_one(self, design: dict, sprung_mass=None) -> tuple[float, dict]:
        """`evaluate` of one design at one sprung mass (default the nominal one) through `evaluate_batch`'s
        compiled function; (J, aux) as plain floats and lists."""
        mass = self.nominal_sprung_mass if sprung_mass is None else float(sprung_mass)
        j, aux = self.evaluate_batch({k: [float(design[k])] for k in self.names}, [mass])
        return float(j[0]), jax.tree_util.tree_map(lambda x: np.asarray(x)[0].tolist(), aux)

    def objective(self, design: dict, sprung_mass=None) -> jax.Array:
        return self.evaluate(design, sprung_mass)[0]

    def static_state(self, design: dict, sprung_mass=None) -> dict:
        """The static state of the design's strut at the nominal (or the given) load, plain floats.

        Keys: `static_pressure_Pa`, `static_gas_temperature_K` (the gas sits at the ambient temperature at rest),
        `connected_gas_volume_m3` (accumulator 1, plus 2 as far as valve 3 is open), `piston_area_m2`,
        `stroke_to_bump_m` (from the static position) and `full_stroke_pressure_Pa` (`full_stroke_pressure`), of
        the strut with the highest full-stroke pressure (the one the constraint binds first: on the full vehicle
        the more heavily loaded axle's), and `strut` (its index: 0 left/front-left, ...; an int).
        """
        state = jax.jit(lambda d, m: _static_state(self, d, m))(design, sprung_mass)
        index = int(state.pop("strut"))
        return {**{k: float(v) for k, v in state.items()}, "strut": index}


def _violation(name: str, value: float, limit: float, study: Study) -> str:
    """What a violated hard limit of `Study.evaluate` means, with its value and limit."""
    c = study.constraints
    over = f"{100 * (value / limit - 1):.3g} % over" if limit else ""
    under = f"{100 * (1 - value / limit):.3g} % under" if limit else ""
    if name == "peak_gas_pressure":
        return (
            f"the peak gas pressure in the run is {value / 1e6:.4g} MPa, above the {limit / 1e6:.4g} MPa limit "
            f"(Constraints.peak_gas_pressure; {over})"
        )
    if name == "full_stroke_pressure":
        laden = (
            ""
            if c.full_stroke_sprung_mass is None
            else f", at the study's load or at full_stroke_sprung_mass = {c.full_stroke_sprung_mass:.0f} kg"
        )
        if value > 10 * limit:
            # beyond 95 % of the gas volume swept `full_stroke_pressure` is a linear continuation, not a pressure
            return (
                f"a fast compression through the whole stroke to the bump stop from rest{laden} would all but use "
                f"up the gas (more than 95 % of the connected gas volume swept; the full-stroke pressure, continued "
                f"linearly there, is {value / 1e6:.4g} MPa against the {limit / 1e6:.4g} MPa limit of "
                "Constraints.peak_gas_pressure with full_stroke = True)"
            )
        return (
            f"the full-stroke gas pressure (a fast compression through the whole stroke to the bump stop from rest"
            f"{laden}) is {value / 1e6:.4g} MPa, above the {limit / 1e6:.4g} MPa limit "
            f"(Constraints.peak_gas_pressure with full_stroke = True; {over})"
        )
    if name in ("bump_travel", "rebound_travel"):
        side = name.split("_")[0]
        motion = "compression" if side == "bump" else "extension"
        return (
            f"the {motion} reaches {value * 1e3:.4g} mm from the nominal static position, beyond the "
            f"{limit * 1e3:.4g} mm allowed (the {side} travel less the {c.travel_margin * 1e3:.3g} mm "
            f"Constraints.travel_margin)"
        )
    if name == "liftoff":
        return (
            f"the smallest tyre force is {100 * value:.3g} % of the static tyre force, below the "
            f"{100 * limit:.3g} % limit (Constraints.liftoff_margin = {limit:.3g})"
        )
    if name == "cone_strikes":
        return f"{value:.0f} cone(s) struck on the course, none allowed (Constraints.cone_strikes)"
    metric, side = name.rsplit("_", 1)
    unit = study.metric_units.get(metric, "")
    relation = (
        f"above its upper bound {limit:.4g} {unit} ({over})"
        if side == "upper"
        else (f"below its lower bound {limit:.4g} {unit} ({under})")
    )
    return f"{metric} = {value:.4g} {unit} is {relation} (Constraints.bounds)"


def constraint_warnings(study: Study, aux: dict, where: str = "at the optimum") -> list[str]:
    """One sentence per hard limit that a design violates (so that it is not `feasible`), with its value and
    limit, from `Study.evaluate`'s `aux` (`hard_constraints`; plain floats or arrays of one design)."""
    out = []
    for name, check in aux.get("hard_constraints", {}).items():
        if bool(np.asarray(check["satisfied"])):
            continue
        value, limit = float(np.asarray(check["value"])), float(np.asarray(check["limit"]))
        out.append(
            f"constraint violated {where}: {_violation(name, value, limit, study)}; the design is not feasible: "
            "widen the box where the optimum sits at a bound, run more steps, or relax the limit"
        )
    return out


def _static_state(study: Study, design: dict, sprung_mass):
    struts, charges = strut_states(*study.configure(design, sprung_mass))
    stroke = jax.vmap(full_stroke_pressure)(struts, charges)
    i = jnp.argmax(stroke)
    strut, ch = (jax.tree_util.tree_map(lambda x: x[i], tree) for tree in (struts, charges))
    return {
        "static_pressure_Pa": ch.static_pressure,
        "static_gas_temperature_K": jnp.asarray(strut.gas.ambient_temperature, dtype=float),
        "connected_gas_volume_m3": connected_gas_volume(strut, ch.static_volumes),
        "piston_area_m2": jnp.asarray(strut.piston_area, dtype=float),
        "stroke_to_bump_m": strut.bump_travel - ch.static_offset,
        "full_stroke_pressure_Pa": stroke[i],
        "strut": i,
    }


__all__ = [
    "FORWARD_MODE_MAX_VARIABLES",
    "GRADIENT_MODES",
    "Bound",
    "Constraints",
    "Study",
    "connected_gas_volume",
    "constraint_warnings",
    "full_stroke_pressure",
    "strut_states",
]
