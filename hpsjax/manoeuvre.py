"""Handling manoeuvres: prescribed lateral acceleration, driven courses, circle test and open-loop steering.

The roll-plane models are driven by the body's lateral acceleration a_y(t). `double_lane_change` builds the
ISO 3888-1 course for a vehicle of width b, a smooth path through the centres of its three gates, and the
lateral acceleration a_y = V² κ of a vehicle following that path at constant speed V.

For models with tyres and a driver (`hpsjax.driver`):

- `Path`: a three-lane centre line y(x) with `lateral_offset(x)`, `heading(x)`, `curvature(x)` and the
  driver's `lateral_error(x, y)`, `heading_at(x, y)`; `DoubleLaneChange.path` is the ISO 3888-1 one.
- `Course`: lanes, cones and path; `double_lane_change_course` (ISO 3888-1), `obstacle_avoidance_course`
  (ISO 3888-2); `course_result` counts cone strikes and measures lane violation and path deviation.
- `SteadyStateCircle` (ISO 4138-style constant radius, slowly rising speed) with its `CircularPath`.
- `SteeringInput`: open-loop steering-wheel angle, `step_steer`, `sine_steer`, `steering_from_csv`.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from hpsjax import _pytree
from hpsjax._checks import (
    as_numbers,
    check_allocation,
    check_choice,
    check_positive,
    check_range,
    is_concrete,
    short_repr,
)
from hpsjax.vehicle import DEFENDER_110_DATA, GRAVITY

#: g for quoting accelerations in g, m/s^2: the one value of g in hpsjax (`hpsjax.vehicle.GRAVITY`, 9.81 m/s^2, the
#: value of the sources; standard gravity 9.80665 m/s^2 differs by 0.03 %).
STANDARD_GRAVITY = GRAVITY

#: Overall width of a Land Rover Defender 110 (1983–2016, body without mirrors): 1790 mm as quoted in
#: Land Rover's Defender 110 technical specifications, m.
DEFENDER_110_WIDTH = DEFENDER_110_DATA.body_width  # m, 1.79

#: Default test speed: 45 km/h = 12.5 m/s. With the default Defender width and lateral offset the
#: centre-line path then peaks at 0.645 g (6.33 m/s^2, in the second transition, section 4): a severe lane
#: change for a heavy off-road vehicle (peak a_y grows with V², e.g. 0.80 g at 50 km/h). The 4S4 group's
#: test speed was not found.
DEFAULT_DLC_SPEED = 45.0 / 3.6  # m/s


class Gate(NamedTuple):
    """One lane of cones of the course; the vehicle body must stay between the cone lines."""

    entry: float  # m, course station where the lane begins
    exit: float  # m, course station where the lane ends
    right_boundary: float  # m, lateral position of the right cone line (y positive to the left)
    left_boundary: float  # m, lateral position of the left cone line

    @property
    def centre(self) -> float:
        """Lateral position of the lane centre, m."""
        return 0.5 * (self.right_boundary + self.left_boundary)

    @property
    def width(self) -> float:
        """Lane width between the cone lines, m."""
        return self.left_boundary - self.right_boundary


def _quintic(xi: jax.Array) -> tuple[jax.Array, jax.Array, jax.Array]:
    """q(ξ) = 10ξ³ − 15ξ⁴ + 6ξ⁵ and its first two derivatives (q, q', q'' vanish suitably at 0 and 1)."""
    q = xi**3 * (10.0 - 15.0 * xi + 6.0 * xi**2)
    dq = 30.0 * xi**2 * (1.0 - xi) ** 2
    d2q = 60.0 * xi * (1.0 - xi) * (1.0 - 2.0 * xi)
    return q, dq, d2q


@dataclasses.dataclass(frozen=True, eq=False)
class DoubleLaneChange:
    """An ISO 3888-1 double lane change at constant speed; build it with `double_lane_change`.

    Course (ISO 3888-1:2018, Fig. 1 and Table 1; b the vehicle width), stations x from the entry:

    ======= =========== ============ =======================================
    section x (m)       length (m)   lane
    ======= =========== ============ =======================================
    1       0 – 15      15           width 1.1 b + 0.25 m, centre y = 0
    2       15 – 45     30           free (transition)
    3       45 – 70     25           width 1.2 b + 0.25 m, offset 3.5 m left
    4       70 – 95     25           free (transition)
    5       95 – 110    15           width 1.3 b + 0.25 m
    ======= =========== ============ =======================================

    Lateral positions: the 3.5 m offset is measured from the centre line of section 1 to the near (right)
    cone line of section 3, and the right cone lines of sections 1 and 5 are aligned, as in Project Chrono's
    ISO 3888-1 course (`demo_VEH_HMMWV_DoubleLaneChange.cpp`, class `ISO3888_Wrapper`). Other
    implementations differ (e.g. MathWorks' Simscape Vehicle Templates put the lane centres 3.5 m apart);
    pass `lateral_offset` to change it.

    Path: the centre line y(x) is constant at each gate's centre in sections 1, 3 and 5, and moves between
    gate centres over sections 2 and 4 with the quintic (minimum-jerk) blend

        y = y_a + (y_b − y_a) q(ξ),  q(ξ) = 10ξ³ − 15ξ⁴ + 6ξ⁵,  ξ = (x − x_a)/L,

    whose slope and curvature vanish at both ends, so the vehicle is straight inside every gate and a_y is
    continuous. The vehicle follows the path at constant speed V, so

        a_y(t) = V² κ(x(t)),  κ = y''/(1 + y'²)^{3/2},  dx/dt = V/sqrt(1 + y'²),

    positive to the left. Before the entry (a lead-in of `start_time`) and after the exit a_y = 0. With
    `response_frequency` set, a_y is passed through the second-order low-pass
    H(s) = ω²/(s² + 2ζωs + ω²), ω = 2π f, a simple stand-in for the lag of the vehicle and driver response
    (passenger-car lateral-acceleration responses to steering roll off at about 1–1.5 Hz, cf. the
    ISO 7401 frequency-response tests; the frequency is an assumption to be set by the user, not a fitted
    Defender value). The history is tabulated (`table_time`, `table_lateral_acceleration`) and sampled by
    linear interpolation.
    """

    table_time: jax.Array  # s, shape (m,), from 0 (start of the lead-in)
    table_lateral_acceleration: jax.Array  # m/s^2, shape (m,)
    table_station: jax.Array  # m, course station x of the vehicle at table_time
    speed: float  # m/s, constant speed along the path
    vehicle_width: float  # m, b
    lateral_offset: float  # m, section-1 centre line to the right cone line of section 3
    start_time: float  # s, lead-in before the course entry
    settle_time: float  # s, time after the exit included in `duration`
    exit_time: float  # s, time at which the vehicle leaves section 5
    response_frequency: float | None  # Hz, low-pass natural frequency (None: unfiltered)
    response_damping: float  # (-), low-pass damping ratio ζ

    # ----- geometry -----------------------------------------------------------------------------------
    @property
    def gates(self) -> tuple[Gate, Gate, Gate]:
        """The cone lanes of sections 1, 3 and 5."""
        return _gates(self.vehicle_width, self.lateral_offset)

    @property
    def course_length(self) -> float:
        """Length of the course from the entry of section 1 to the exit of section 5, m."""
        return _SECTION_ENDS[-1]

    def lateral_position(self, x: jax.Array) -> jax.Array:
        """Path centre line y(x) in m (positive left) at course station x in m (any shape)."""
        return self._path(x)[0]

    def heading_slope(self, x: jax.Array) -> jax.Array:
        """Path slope dy/dx (-) at course station x in m."""
        return self._path(x)[1]

    def curvature(self, x: jax.Array) -> jax.Array:
        """Path curvature κ = y''/(1 + y'²)^{3/2} in 1/m (positive turning left) at station x in m."""
        _, dy, d2y = self._path(x)
        return d2y / (1.0 + dy**2) ** 1.5

    def _path(self, x: jax.Array) -> tuple[jax.Array, jax.Array, jax.Array]:
        return _blend_path(x, _SECTION_ENDS, tuple(gate.centre for gate in self.gates))

    @property
    def path(self) -> Path:
        """The centre-line path as a `Path` (what the driver follows)."""
        return Path(_SECTION_ENDS, tuple(gate.centre for gate in self.gates))

    def course(self, cone_spacing: float = 3.0) -> Course:
        """The cones and the path of this double lane change as a `Course` (cone strikes, path deviation)."""
        return double_lane_change_course(
            self.vehicle_width, lateral_offset=self.lateral_offset, cone_spacing=cone_spacing
        )

    # ----- time history -------------------------------------------------------------------------------
    @property
    def duration(self) -> float:
        """Lead-in + time on the course + settle time, s."""
        return self.exit_time + self.settle_time

    @property
    def peak_lateral_acceleration(self) -> float:
        """max |a_y| over the manoeuvre, m/s^2."""
        return float(np.max(np.abs(np.asarray(self.table_lateral_acceleration))))

    def lateral_acceleration(self, t: jax.Array) -> jax.Array:
        """Lateral acceleration a_y(t) in m/s^2 (positive left) at time t in s from the start of the lead-in.

        Zero before the course entry and after the table ends; jnp-compatible (jit, vmap, grad in t).
        """
        return jnp.interp(
            jnp.asarray(t, dtype=float),
            self.table_time,
            self.table_lateral_acceleration,
            left=0.0,
            right=0.0,
        )


_DATA_FIELDS = ("table_time", "table_lateral_acceleration", "table_station")
_META_FIELDS = (
    "speed",
    "vehicle_width",
    "lateral_offset",
    "start_time",
    "settle_time",
    "exit_time",
    "response_frequency",
    "response_damping",
)
jax.tree_util.register_dataclass(DoubleLaneChange, data_fields=list(_DATA_FIELDS), meta_fields=list(_META_FIELDS))

#: Course stations (m) of the section boundaries 1|2, 2|3, 3|4, 4|5 and the exit (ISO 3888-1).
_SECTION_ENDS = (15.0, 45.0, 70.0, 95.0, 110.0)


def _gates(vehicle_width: float, lateral_offset: float) -> tuple[Gate, Gate, Gate]:
    b = vehicle_width
    width_1, width_3, width_5 = 1.1 * b + 0.25, 1.2 * b + 0.25, 1.3 * b + 0.25
    right_1 = -0.5 * width_1
    return (
        Gate(0.0, _SECTION_ENDS[0], right_1, right_1 + width_1),
        Gate(_SECTION_ENDS[1], _SECTION_ENDS[2], lateral_offset, lateral_offset + width_3),
        Gate(_SECTION_ENDS[3], _SECTION_ENDS[4], right_1, right_1 + width_5),
    )


def _low_pass(time_step: float, signal: np.ndarray, frequency: float, damping: float) -> np.ndarray:
    """y'' + 2ζω y' + ω² y = ω² u, exact zero-order-hold discretisation, zero initial state."""
    omega = 2.0 * math.pi * frequency
    system = np.array([[0.0, 1.0], [-(omega**2), -2.0 * damping * omega]])
    augmented = np.zeros((3, 3))
    augmented[:2, :2] = system * time_step
    augmented[1, 2] = omega**2 * time_step
    transition = np.asarray(jax.scipy.linalg.expm(jnp.asarray(augmented)))
    state_map, input_map = transition[:2, :2], transition[:2, 2]
    state = np.zeros(2)
    out = np.empty_like(signal)
    for i, u in enumerate(signal):
        out[i] = state[0]
        state = state_map @ state + input_map * u
    return out


def double_lane_change(
    speed: float | None = None,
    *,
    vehicle_width: float = DEFENDER_110_WIDTH,
    lateral_offset: float = 3.5,
    start_time: float = 1.0,
    settle_time: float = 3.0,
    response_frequency: float | None = None,
    response_damping: float = 0.7,
    station_step: float = 0.01,
) -> DoubleLaneChange:
    """Build the ISO 3888-1 double lane change (see `DoubleLaneChange` for the course and the path).

    Args:
        speed: constant speed V along the path in m/s; default `DEFAULT_DLC_SPEED` = 45 km/h (12.5 m/s),
            which with the default width gives a peak |a_y| of 0.645 g (6.33 m/s^2).
        vehicle_width: vehicle width b in m (default: Land Rover Defender 110, 1.79 m).
        lateral_offset: section-1 centre line to the right cone line of section 3 in m (ISO 3888-1: 3.5).
        start_time: lead-in time before the course entry in s (>= 0), so a simulation starts at rest.
        settle_time: time after the exit included in `duration` in s (>= 0).
        response_frequency: natural frequency f in Hz of the optional second-order low-pass on a_y
            (None: the path's a_y unfiltered).
        response_damping: damping ratio ζ of that low-pass.
        station_step: course-station step in m of the tabulation.

    Returns:
        A `DoubleLaneChange`.

    Examples:
        >>> from hpsjax.manoeuvre import double_lane_change
        >>> dlc = double_lane_change()  # 45 km/h, Defender 110 width
        >>> round(dlc.peak_lateral_acceleration / 9.81, 3)  # g
        0.645
    """
    speed = DEFAULT_DLC_SPEED if speed is None else speed
    check_range("speed", speed, "m/s", lower=0.0, upper=100.0)  # 360 km/h: beyond it no tyre holds the lane change
    check_range("vehicle_width", vehicle_width, "m", lower=0.0, upper=3.0)
    check_positive("lateral_offset", lateral_offset, "m")
    check_range("start_time", start_time, "s", lower=0.0, lower_inclusive=True)
    check_range("settle_time", settle_time, "s", lower=0.0, lower_inclusive=True)
    if response_frequency is not None:
        check_positive("response_frequency", response_frequency, "Hz")
    check_positive("response_damping", response_damping, "(-)")
    check_range("station_step", station_step, "m", lower=1e-4, upper=1.0, lower_inclusive=True)

    shell = DoubleLaneChange(
        np.zeros(2), np.zeros(2), np.zeros(2), float(speed), float(vehicle_width),
        float(lateral_offset), float(start_time), float(settle_time), 0.0,
        None if response_frequency is None else float(response_frequency), float(response_damping),
    )  # fmt: skip
    n_stations = math.ceil(shell.course_length / station_step) + 1
    station = np.linspace(0.0, shell.course_length, n_stations)
    dy = np.asarray(shell.heading_slope(station))
    ds = np.sqrt(1.0 + dy**2)
    arc_length = np.concatenate(([0.0], np.cumsum(0.5 * (ds[1:] + ds[:-1]) * np.diff(station))))
    time = start_time + arc_length / speed
    acceleration = speed**2 * np.asarray(shell.curvature(station))
    exit_time = float(time[-1])
    end_time = exit_time + settle_time
    if response_frequency is not None:
        time_step = min(1e-3, 0.02 / response_frequency)
        uniform = np.arange(0.0, end_time + 0.5 * time_step, time_step)
        path_acceleration = np.interp(uniform, time, acceleration, left=0.0, right=0.0)
        acceleration = _low_pass(time_step, path_acceleration, response_frequency, response_damping)
        station = np.interp(uniform, time, station)
        time = uniform
    else:
        time = np.concatenate(([0.0], time, [end_time]))
        acceleration = np.concatenate(([0.0], acceleration, [0.0]))
        station = np.concatenate(([0.0], station, [station[-1]]))
    return dataclasses.replace(
        shell,
        exit_time=exit_time,
        table_time=jnp.asarray(time),
        table_lateral_acceleration=jnp.asarray(acceleration),
        table_station=jnp.asarray(station),
    )


def sample_lateral_acceleration(manoeuvre: DoubleLaneChange, dt: float, n_steps: int) -> jax.Array:
    """Lateral acceleration at the full and half steps of an RK4 integration.

    a_k = a_y(t_k), t_k = k dt/2, k = 0..2 n_steps (as `hpsjax.road.sample_road`).

    Args:
        manoeuvre: a `DoubleLaneChange`.
        dt: integrator step in s (> 0).
        n_steps: number of integrator steps (>= 1).

    Returns:
        a_y in m/s^2, shape (2 n_steps + 1,).
    """
    if not isinstance(manoeuvre, DoubleLaneChange):
        raise TypeError(f"manoeuvre = {short_repr(manoeuvre)} is not an hpsjax.manoeuvre.DoubleLaneChange")
    check_positive("dt", dt, "s", shape=())
    if not isinstance(n_steps, (int, np.integer)) or isinstance(n_steps, bool) or n_steps < 1:
        raise ValueError(f"n_steps = {n_steps!r} is outside the allowed range [1, inf) (an integer)")
    time = 0.5 * jnp.asarray(dt, dtype=float) * jnp.arange(2 * int(n_steps) + 1)
    return manoeuvre.lateral_acceleration(time)


# ===== paths, courses and open-loop inputs for the driven (full-vehicle) manoeuvres ====================


def _blend_path(
    x: jax.Array, section_ends: tuple[float, ...], centres: tuple[float, float, float]
) -> tuple[jax.Array, jax.Array, jax.Array]:
    """y, dy/dx, d²y/dx² of a three-lane path: constant in each lane, quintic blends over the two transitions.

    `section_ends` are the stations of the ends of sections 1..5 (lane, free, lane, free, lane), `centres` the
    lane centres; y holds the first centre before the course and the last after it.
    """
    x = jnp.asarray(x, dtype=float)
    first, middle, last = centres
    y = jnp.full(x.shape, first)
    dy = jnp.zeros(x.shape)
    d2y = jnp.zeros(x.shape)
    for (x_a, x_b), (y_a, y_b) in (
        ((section_ends[0], section_ends[1]), (first, middle)),
        ((section_ends[2], section_ends[3]), (middle, last)),
    ):
        span = x_b - x_a
        xi = jnp.clip((x - x_a) / span, 0.0, 1.0)
        q, dq, d2q = _quintic(xi)
        inside = (x > x_a) & (x < x_b)
        rise = y_b - y_a
        y = jnp.where(x >= x_b, y_b, jnp.where(inside, y_a + rise * q, y))
        dy = jnp.where(inside, rise * dq / span, dy)
        d2y = jnp.where(inside, rise * d2q / span**2, d2y)
    return y, dy, d2y


@dataclasses.dataclass(frozen=True)
class Path:
    """A lane-change centre line y(x) (x forward along the course, y positive left), for the driver.

    Constant at the centre of each of the three lanes, quintic (minimum-jerk) blends between them over the
    free sections (see `DoubleLaneChange`). Geometry is static (a pytree with no leaves): jit-friendly.

    The driver sees every path through `lateral_error(x, y)` and `heading_at(x, y)` (also provided by
    `CircularPath`); `lateral_offset(x)` and `heading(x)` are the path itself.
    """

    section_ends: tuple[float, ...]  # m, stations of the ends of sections 1..5
    centres: tuple[float, float, float]  # m, lateral positions of the three lane centres

    def __post_init__(self):  # static geometry (also rebuilt by JAX from its own values): always concrete
        ends = np.asarray(self.section_ends, dtype=float)
        if ends.shape != (5,) or not np.all(np.isfinite(ends)) or not np.all(np.diff(ends) > 0) or ends[0] <= 0:
            raise ValueError(
                f"section_ends = {self.section_ends!r} m: expected the five stations of the sections' ends, positive "
                "and increasing"
            )
        if np.shape(self.centres) != (3,) or not np.all(np.isfinite(np.asarray(self.centres, dtype=float))):
            raise ValueError(f"centres = {self.centres!r} m: expected three finite lane centres")

    def lateral_offset(self, x: jax.Array) -> jax.Array:
        """Path centre line y(x) in m at station x in m (any shape)."""
        return _blend_path(x, self.section_ends, self.centres)[0]

    def heading(self, x: jax.Array) -> jax.Array:
        """Path heading ψ_path = atan(dy/dx) in rad at station x in m."""
        return jnp.arctan(_blend_path(x, self.section_ends, self.centres)[1])

    def curvature(self, x: jax.Array) -> jax.Array:
        """κ = y''/(1 + y'²)^{3/2} in 1/m (positive turning left)."""
        _, dy, d2y = _blend_path(x, self.section_ends, self.centres)
        return d2y / (1.0 + dy**2) ** 1.5

    def lateral_error(self, x: jax.Array, y: jax.Array) -> jax.Array:
        """Signed distance of the point (x, y) from the path in m, positive left of it: (y − y(x)) cos ψ_path(x).

        The perpendicular distance to first order in the path's curvature times the error (exact on straights).
        """
        y_path, dy, _ = _blend_path(x, self.section_ends, self.centres)
        return (jnp.asarray(y, dtype=float) - y_path) / jnp.sqrt(1.0 + dy**2)

    def heading_at(self, x: jax.Array, y: jax.Array) -> jax.Array:
        """Path heading in rad at the point nearest (x, y) (to first order: at station x)."""
        del y
        return self.heading(x)


jax.tree_util.register_dataclass(Path, data_fields=[], meta_fields=["section_ends", "centres"])


@dataclasses.dataclass(frozen=True)
class CircularPath:
    """A circle of radius R entered at the origin heading along +x; turning left (centre (0, R)) or right.

    Attributes:
        radius: R, m.
        turn: +1.0 turning left (counter-clockwise seen from above), −1.0 turning right.
    """

    radius: float  # m
    turn: float = 1.0  # +1 left, -1 right

    def __post_init__(self):  # static (JAX rebuilds it from the same concrete values)
        check_positive("radius", self.radius, "m", shape=())
        if isinstance(self.turn, bool) or self.turn not in (1.0, -1.0):
            raise ValueError(f"turn = {self.turn!r} is not one of 1.0 (left), -1.0 (right)")

    def _centre_offset(self, x, y):
        return jnp.asarray(x, dtype=float), jnp.asarray(y, dtype=float) - self.turn * self.radius

    def lateral_error(self, x: jax.Array, y: jax.Array) -> jax.Array:
        """Signed distance from the circle in m, positive left of the direction of travel.

        Left turn: R − |p − c| (inside is left); right turn: |p − c| − R.
        """
        dx, dy = self._centre_offset(x, y)
        return self.turn * (self.radius - jnp.sqrt(dx**2 + dy**2))

    def heading_at(self, x: jax.Array, y: jax.Array) -> jax.Array:
        """Heading of the circle's tangent at the point nearest (x, y), rad in (−π, π]."""
        dx, dy = self._centre_offset(x, y)
        return jnp.arctan2(self.turn * dx, -self.turn * dy)

    def curvature(self, x: jax.Array) -> jax.Array:
        """κ = ±1/R in 1/m (positive turning left)."""
        return jnp.full(jnp.shape(x), self.turn / self.radius)


jax.tree_util.register_dataclass(CircularPath, data_fields=[], meta_fields=["radius", "turn"])


@dataclasses.dataclass(frozen=True)
class SteadyStateCircle:
    """ISO 4138-style steady-state circular test, constant radius with a slowly rising speed (method 1).

    The driver follows `path` (a `CircularPath` of radius R) while the speed rises so that the path's lateral
    acceleration V²/R grows at a constant, slow rate:

        a_ref(t) = V_0²/R + ȧ t,   V(t) = sqrt(V_0² + R ȧ t),
        s(t) = 2/(3 R ȧ) ((V_0² + R ȧ t)^{3/2} − V_0³),   ψ_ref(t) = ±s(t)/R,   r_ref(t) = ±V(t)/R.

    ISO 4138 asks for data at lateral-acceleration increments of at most 0.5 m/s²; the rate
    `lateral_acceleration_rate` (default 0.1 m/s² per s) and the radius (default 40 m) are assumptions to set per
    test. How slow is quasi-steady depends on the vehicle: on the full vehicle the understeer gradient came out
    4.4 % below the linear closed form at 0.01 m/s³ and 0.3 % at 0.002 m/s³ (docs/models/full-vehicle.md).
    The circle is also the full vehicle's speed history: `speed(t)`, a pytree (radius, speeds and rate are
    differentiable leaves, the turn direction static).

    Attributes:
        radius: R, m.
        initial_speed: V_0, m/s.
        lateral_acceleration_rate: ȧ, m/s^3.
        duration: s.
        turn: +1 left, −1 right.
    """

    radius: float = 40.0  # m
    initial_speed: float = 5.0  # m/s
    lateral_acceleration_rate: float = 0.1  # m/s^3
    duration: float = 60.0  # s
    turn: float = dataclasses.field(default=1.0, metadata={"static": True})  # +1 left, -1 right

    def __post_init__(self):
        if is_concrete((self.radius, self.initial_speed, self.lateral_acceleration_rate, self.duration)):
            check_positive("radius", self.radius, "m")
            check_positive("initial_speed", self.initial_speed, "m/s")
            check_positive("lateral_acceleration_rate", self.lateral_acceleration_rate, "m/s^3")
            check_positive("duration", self.duration, "s")
            if isinstance(self.turn, bool) or self.turn not in (1.0, -1.0):
                raise ValueError(f"turn = {self.turn!r} is not one of 1.0 (left), -1.0 (right)")

    @property
    def path(self) -> CircularPath:
        return CircularPath(self.radius, self.turn)

    def speed(self, t: jax.Array) -> jax.Array:
        """V(t) in m/s (V_0 before t = 0). A speed history for the full vehicle (`hpsjax.full_vehicle.
        road_excitation(..., speed=circle)`): its rate at t = 0 is the rising one."""
        t = jnp.asarray(t, dtype=float)
        t = jnp.where(t >= 0.0, t, 0.0)
        return jnp.sqrt(self.initial_speed**2 + self.radius * self.lateral_acceleration_rate * t)

    def reference_lateral_acceleration(self, t: jax.Array) -> jax.Array:
        """V(t)²/R in m/s^2 (positive to the inside of the turn)."""
        return self.speed(t) ** 2 / self.radius

    def distance(self, t: jax.Array) -> jax.Array:
        """Distance travelled along the circle, s(t) in m."""
        t = jnp.clip(jnp.asarray(t, dtype=float), 0.0, None)
        k = self.radius * self.lateral_acceleration_rate
        return 2.0 / (3.0 * k) * ((self.initial_speed**2 + k * t) ** 1.5 - self.initial_speed**3)

    def reference_yaw(self, t: jax.Array) -> jax.Array:
        """ψ_ref(t) = ±s(t)/R in rad (unwrapped)."""
        return self.turn * self.distance(t) / self.radius

    def reference_yaw_rate(self, t: jax.Array) -> jax.Array:
        """r_ref(t) = ±V(t)/R in rad/s."""
        return self.turn * self.speed(t) / self.radius


# a pytree (the floats differentiable, the turn direction static), so that it can be the full vehicle's speed history;
# JAX rebuilds it without `__post_init__` (hpsjax._pytree), so that its checks never see gradients or tracers
_pytree.parameters(SteadyStateCircle)


@_pytree.parameters
@dataclasses.dataclass(frozen=True)
class SpeedHistory:
    """A prescribed forward speed U(t), piecewise linear through the knots (time[i], speed[i]) and constant
    outside them: the full vehicle's speed history (`hpsjax.full_vehicle.road_excitation(..., speed=history)`).
    Both arrays are differentiable.

    Attributes:
        times: knot times, s, strictly increasing, shape (K,) (K >= 2).
        speeds: the speeds there, m/s (> 0), shape (K,).
    """

    times: jax.Array  # s
    speeds: jax.Array  # m/s

    def __post_init__(self):
        if is_concrete((self.times, self.speeds)):
            time = as_numbers("SpeedHistory: times", self.times, "s")
            speed = as_numbers("SpeedHistory: speeds", self.speeds, "m/s", allowed="(0, inf)")
            if time.ndim != 1 or time.shape != speed.shape or time.size < 2:
                raise ValueError(
                    f"SpeedHistory: times and speeds must be 1-D of the same length >= 2, got shapes {time.shape} "
                    f"and {speed.shape}"
                )
            if not np.all(np.isfinite(time)) or np.any(np.diff(time) <= 0.0):
                raise ValueError(f"SpeedHistory: times = {time.tolist()!r} s must be finite and strictly increasing")
            if not np.all(np.isfinite(speed)) or np.any(speed <= 0.0):
                raise ValueError(
                    f"SpeedHistory: speeds = {speed.tolist()!r} m/s is outside the allowed range (0, inf) m/s"
                )

    def speed(self, t: jax.Array) -> jax.Array:
        """U(t) in m/s."""
        return jnp.interp(jnp.asarray(t, dtype=float), jnp.asarray(self.times), jnp.asarray(self.speeds))


@dataclasses.dataclass(frozen=True)
class SteeringInput:
    """An open-loop steering-wheel angle history δ_SW(t) (positive to the left), tabulated.

    Build it with `step_steer`, `sine_steer` or `steering_from_csv`. Road-wheel angle = δ_SW / steering ratio.
    """

    table_time: jax.Array  # s, shape (m,), increasing
    table_angle: jax.Array  # rad, steering-wheel angle at table_time
    kind: str  # "step" | "sine" | "table"

    def steering_wheel_angle(self, t: jax.Array) -> jax.Array:
        """δ_SW(t) in rad; the first value before the table, the last after it; jnp (jit, vmap, grad in t)."""
        return jnp.interp(jnp.asarray(t, dtype=float), self.table_time, self.table_angle)

    def road_wheel_angle(self, t: jax.Array, steering_ratio: float) -> jax.Array:
        """δ(t) = δ_SW(t)/i_s in rad for a steering ratio i_s (-)."""
        return self.steering_wheel_angle(t) / steering_ratio

    @property
    def duration(self) -> float:
        return float(np.asarray(self.table_time)[-1])


jax.tree_util.register_dataclass(SteeringInput, data_fields=["table_time", "table_angle"], meta_fields=["kind"])


def step_steer(
    amplitude: float,
    *,
    start_time: float = 1.0,
    rise_time: float = 0.2,
    duration: float = 6.0,
    time_step: float = 1e-3,
) -> SteeringInput:
    """Step steer (ISO 7401 style): 0 until `start_time`, then a minimum-jerk ramp to `amplitude` (rad, SW angle).

    The ramp is q(ξ) = 10ξ³ − 15ξ⁴ + 6ξ⁵ over `rise_time` (ISO 7401 asks for a steering rise time of 0.15 s or
    less in the step test; 0.2 s default is an assumption for a heavy off-road vehicle).
    """
    check_range("amplitude", amplitude, "rad", lower=-10.0, upper=10.0)
    check_range("start_time", start_time, "s", lower=0.0, lower_inclusive=True)
    check_positive("rise_time", rise_time, "s")
    check_range("duration", duration, "s", lower=start_time + rise_time)
    check_range("time_step", time_step, "s", lower=0.0, upper=0.1)
    check_allocation(f"a steering table of duration = {duration:g} s", 16.0 * duration / time_step, "shorten it")
    t = np.arange(0.0, duration + 0.5 * time_step, time_step)
    xi = np.clip((t - start_time) / rise_time, 0.0, 1.0)
    angle = amplitude * np.asarray(_quintic(jnp.asarray(xi))[0])
    return SteeringInput(jnp.asarray(t), jnp.asarray(angle), "step")


def sine_steer(
    amplitude: float,
    frequency: float,
    *,
    start_time: float = 1.0,
    cycles: float = 1.0,
    duration: float | None = None,
    time_step: float = 1e-3,
) -> SteeringInput:
    """Sinusoidal steer: δ_SW = A sin(2π f (t − t_0)) for `cycles` periods after `start_time`, 0 elsewhere.

    Args:
        amplitude: A in rad (steering-wheel angle).
        frequency: f in Hz.
        start_time: t_0 in s.
        cycles: number of periods (> 0).
        duration: table length in s (default: the input plus 3 s).
        time_step: tabulation step in s.
    """
    check_range("amplitude", amplitude, "rad", lower=-10.0, upper=10.0)
    check_positive("frequency", frequency, "Hz")
    check_range("start_time", start_time, "s", lower=0.0, lower_inclusive=True)
    check_positive("cycles", cycles, "(-)")
    end = start_time + cycles / frequency
    duration = end + 3.0 if duration is None else duration
    check_range("duration", duration, "s", lower=0.0)
    check_range("time_step", time_step, "s", lower=0.0, upper=0.1 / frequency)
    check_allocation(f"a steering table of duration = {duration:g} s", 16.0 * duration / time_step, "shorten it")
    t = np.arange(0.0, duration + 0.5 * time_step, time_step)
    active = (t >= start_time) & (t <= end)
    angle = np.where(active, amplitude * np.sin(2.0 * math.pi * frequency * (t - start_time)), 0.0)
    return SteeringInput(jnp.asarray(t), jnp.asarray(angle), "sine")


def steering_from_csv(path: str | os.PathLike, *, angle_unit: str = "rad") -> SteeringInput:
    """Read a steering-wheel angle history from a CSV file with the header `time,steering_wheel_angle`.

    Args:
        path: the CSV file (comma-separated, one header line, then rows of time in s and angle).
        angle_unit: "rad" or "deg", the unit of the angle column.

    Raises:
        ValueError: naming the file and line for a missing header, a non-numeric or non-finite value, fewer
            than two rows, or times that do not increase.
    """
    check_choice("angle_unit", angle_unit, ("rad", "deg"))
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"path = {path!r} is not a file name: expected the CSV file's path")
    file = str(path)
    with open(file, encoding="utf-8") as handle:
        lines = handle.read().splitlines()
    rows = [(number, line) for number, line in enumerate(lines, start=1) if line.strip() and not line.startswith("#")]
    if not rows:
        raise ValueError(f"{file}: empty steering CSV (expected the header 'time,steering_wheel_angle')")
    header_line, header = rows[0]
    columns = [name.strip().lower() for name in header.split(",")]
    if columns[:2] != ["time", "steering_wheel_angle"]:
        raise ValueError(
            f"{file}, line {header_line}: header {header.strip()!r} does not start with 'time,steering_wheel_angle'"
        )
    time, angle = [], []
    for number, line in rows[1:]:
        fields = line.split(",")
        try:
            values = [float(fields[0]), float(fields[1])]
        except (ValueError, IndexError):
            raise ValueError(
                f"{file}, line {number}: expected two numbers 'time,steering_wheel_angle', got {line.strip()!r}"
            ) from None
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"{file}, line {number}: non-finite value in {line.strip()!r}")
        time.append(values[0])
        angle.append(values[1])
    if len(time) < 2:
        raise ValueError(f"{file}: a steering history needs at least two rows, found {len(time)}")
    time_array = np.asarray(time)
    if np.any(np.diff(time_array) <= 0.0):
        bad = int(np.flatnonzero(np.diff(time_array) <= 0.0)[0]) + 1
        raise ValueError(f"{file}, line {rows[1 + bad][0]}: time {time[bad]!r} s does not increase")
    angle_array = np.asarray(angle) * (math.pi / 180.0 if angle_unit == "deg" else 1.0)
    return SteeringInput(jnp.asarray(time_array), jnp.asarray(angle_array), "table")


# ----- courses: cones, strikes, deviation -----------------------------------------------------------------


class CourseResult(NamedTuple):
    """How a trajectory went through a course (jnp scalars; strikes are counts, the rest m)."""

    cone_strikes: jax.Array  # number of distinct cones inside the body's footprint at some time
    struck: jax.Array  # bool, shape (n_cones,), which cones were struck
    max_path_deviation: jax.Array  # m, max |lateral error| from the path over the course
    max_lane_violation: jax.Array  # m, max distance a body corner went past a cone line inside a lane (0: clean)


@dataclasses.dataclass(frozen=True, eq=False)
class Course:
    """A cone course: lanes (`Gate`s), cone positions on their lines, and the centre-line path.

    Attributes:
        name: which course.
        gates: the lanes, in order.
        path: the centre-line `Path` the driver follows.
        vehicle_width: the width b the lane widths were computed for, m.
        cones: (n, 2) array of cone positions (x, y), m: on each lane line, at the lane's entry and exit and
            evenly in between at most `cone_spacing` apart (an assumption: the standards' figures place cones
            at the section ends and along the lanes; their exact count was not available).
    """

    name: str
    gates: tuple[Gate, ...]
    path: Path
    vehicle_width: float
    cones: np.ndarray

    @property
    def course_length(self) -> float:
        return self.gates[-1].exit - self.gates[0].entry

    def evaluate(
        self,
        x,
        y,
        yaw,
        vehicle_width: float | None = None,
        vehicle_length: float = 4.6,
        reference_to_front: float | None = None,
    ) -> CourseResult:
        """Cone strikes and path deviation of a body trajectory; see `course_result`."""
        return course_result(
            self,
            x,
            y,
            yaw,
            self.vehicle_width if vehicle_width is None else vehicle_width,
            vehicle_length,
            reference_to_front,
        )


def _cone_line(entry: float, exit_: float, y: float, spacing: float) -> list[tuple[float, float]]:
    n = max(1, math.ceil((exit_ - entry) / spacing - 1e-9))
    return [(entry + (exit_ - entry) * i / n, y) for i in range(n + 1)]


def _make_course(name: str, gates, path: Path, vehicle_width: float, cone_spacing: float) -> Course:
    # cones at least 0.1 m apart (a cone's base is about 0.3 m wide): closer, a course would hold millions of them
    check_range("cone_spacing", cone_spacing, "m", lower=0.1, upper=1000.0, lower_inclusive=True)
    cones = []
    for gate in gates:
        cones += _cone_line(gate.entry, gate.exit, gate.right_boundary, cone_spacing)
        cones += _cone_line(gate.entry, gate.exit, gate.left_boundary, cone_spacing)
    return Course(name, tuple(gates), path, float(vehicle_width), np.asarray(cones, dtype=float))


def double_lane_change_course(
    vehicle_width: float = DEFENDER_110_WIDTH, *, lateral_offset: float = 3.5, cone_spacing: float = 3.0
) -> Course:
    """The ISO 3888-1 double lane change as a `Course` (geometry as in `DoubleLaneChange`)."""
    check_range("vehicle_width", vehicle_width, "m", lower=0.0, upper=3.0)
    check_positive("lateral_offset", lateral_offset, "m")
    gates = _gates(vehicle_width, lateral_offset)
    return _make_course(
        "ISO 3888-1 double lane change",
        gates,
        Path(_SECTION_ENDS, tuple(g.centre for g in gates)),
        vehicle_width,
        cone_spacing,
    )


#: Section ends of the ISO 3888-2 obstacle-avoidance track (12 + 13.5 + 11 + 12.5 + 12 = 61 m), m.
_OBSTACLE_SECTION_ENDS = (12.0, 25.5, 36.5, 49.0, 61.0)


def obstacle_avoidance_course(vehicle_width: float = DEFENDER_110_WIDTH, *, cone_spacing: float = 3.0) -> Course:
    """The ISO 3888-2 severe lane change (obstacle avoidance, "moose test") course as a `Course`.

    ISO 3888-2:2011, 4.1, Table 1 (b the vehicle width; total length 61 m), stations from the entry:

    ======= ============ ============ =====================================================
    section x (m)        length (m)   lane
    ======= ============ ============ =====================================================
    1       0 – 12       12           width 1.1 b + 0.25 m, centre y = 0
    2       12 – 25.5    13.5         free
    3       25.5 – 36.5  11           width b + 1 m; its right line 1 m left of lane 1's left line
    4       36.5 – 49    12.5         free
    5       49 – 61      12           width 1.3 b + 0.25 m, at least 3 m; right line aligned with lane 1's
    ======= ============ ============ =====================================================

    Sources: the section lengths, the lane-1 and lane-3 widths and the 1 m gap are those of Project Chrono's
    `demo_VEH_Controller_DLC.cpp` (`ISO3888_Wrapper`, variant ISO3888_2), consistent with the 61 m total of
    ISO 3888-2:2011, 4.1; Chrono uses 3 m for the exit lane. The "1.3 b + 0.25 m, at least 3 m" rule for lane 5
    is from secondary descriptions of the standard, not checked against its text; it gives Chrono's 3 m for
    b < 2.115 m. The path is the
    quintic blend between the lane centres (as for ISO 3888-1); the course is driven left first.
    """
    check_range("vehicle_width", vehicle_width, "m", lower=0.0, upper=3.0)
    b = vehicle_width
    ends = _OBSTACLE_SECTION_ENDS
    width_1, width_3, width_5 = 1.1 * b + 0.25, b + 1.0, max(1.3 * b + 0.25, 3.0)
    right_1 = -0.5 * width_1
    right_3 = 0.5 * width_1 + 1.0
    gates = (
        Gate(0.0, ends[0], right_1, right_1 + width_1),
        Gate(ends[1], ends[2], right_3, right_3 + width_3),
        Gate(ends[3], ends[4], right_1, right_1 + width_5),
    )
    return _make_course(
        "ISO 3888-2 obstacle avoidance", gates, Path(ends, tuple(g.centre for g in gates)), vehicle_width, cone_spacing
    )


def course_result(
    course: Course, x, y, yaw, vehicle_width: float, vehicle_length: float, reference_to_front: float | None = None
) -> CourseResult:
    """Count cone strikes and measure the deviation of a body trajectory through a course (jnp, jittable).

    The body is a rectangle `vehicle_length` x `vehicle_width` whose front is `reference_to_front` ahead of the
    reference point (x, y) along the heading `yaw` (default: the reference point is the rectangle's centre).
    A cone is struck when it lies inside the rectangle at some sample. The lane violation is the largest
    distance by which a body corner lies beyond a lane's cone line while the corner is inside the lane's
    station range (a smooth measure for optimisation; 0 for a clean run). The path deviation is the largest
    |`path.lateral_error`| of the reference point over the course's stations.

    Args:
        course: a `Course`.
        x: trajectory samples of the course station, m, shape (..., n): time last, any leading batch axes.
        y: lateral position samples, m (positive left), same shape.
        yaw: heading samples, rad, same shape.
        vehicle_width: body width, m.
        vehicle_length: body length, m.
        reference_to_front: distance from the reference point to the front of the body, m.

    Returns:
        A `CourseResult`, each field with the leading (batch) shape of the trajectory (`struck`: plus the cones).
    """
    check_positive("vehicle_width", vehicle_width, "m")
    check_positive("vehicle_length", vehicle_length, "m")
    front = 0.5 * vehicle_length if reference_to_front is None else reference_to_front
    if is_concrete((front, vehicle_length)):
        check_range("reference_to_front", front, "m", lower=0.0, upper=vehicle_length, lower_inclusive=True)
    x, y, yaw = jnp.broadcast_arrays(*(jnp.asarray(v, dtype=float) for v in (x, y, yaw)))
    return _course_result(course, x, y, yaw, vehicle_width, vehicle_length, front)


@functools.partial(jax.jit, static_argnums=0)
def _course_result(course: Course, x, y, yaw, vehicle_width, vehicle_length, front) -> CourseResult:
    # time is the last axis; any leading axes (a batch of trajectories) are kept
    cos, sin = jnp.cos(yaw), jnp.sin(yaw)
    centre_ahead = front - 0.5 * vehicle_length  # body centre ahead of the reference point
    cones = jnp.asarray(course.cones)
    dx = cones[:, 0] - x[..., :, None]  # (..., n, n_cones)
    dy = cones[:, 1] - y[..., :, None]
    along = dx * cos[..., :, None] + dy * sin[..., :, None] - centre_ahead
    across = -dx * sin[..., :, None] + dy * cos[..., :, None]
    inside = (jnp.abs(along) <= 0.5 * vehicle_length) & (jnp.abs(across) <= 0.5 * vehicle_width)
    struck = jnp.any(inside, axis=-2)

    violation = jnp.zeros(x.shape[:-1])
    for s_along, s_across in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
        a = centre_ahead + s_along * 0.5 * vehicle_length
        c = s_across * 0.5 * vehicle_width
        corner_x = x + a * cos - c * sin
        corner_y = y + a * sin + c * cos
        for gate in course.gates:
            within = (corner_x >= gate.entry) & (corner_x <= gate.exit)
            beyond = jnp.maximum(corner_y - gate.left_boundary, gate.right_boundary - corner_y)
            violation = jnp.maximum(violation, jnp.max(jnp.where(within, jnp.maximum(beyond, 0.0), 0.0), axis=-1))

    on_course = (x >= course.gates[0].entry) & (x <= course.gates[-1].exit)
    deviation = jnp.max(jnp.where(on_course, jnp.abs(course.path.lateral_error(x, y)), 0.0), axis=-1)
    return CourseResult(jnp.sum(struck, axis=-1), struck, deviation, violation)


__all__ = [
    "DEFAULT_DLC_SPEED",
    "DEFENDER_110_WIDTH",
    "STANDARD_GRAVITY",
    "CircularPath",
    "Course",
    "CourseResult",
    "DoubleLaneChange",
    "Gate",
    "Path",
    "SpeedHistory",
    "SteadyStateCircle",
    "SteeringInput",
    "course_result",
    "double_lane_change",
    "double_lane_change_course",
    "obstacle_avoidance_course",
    "sample_lateral_acceleration",
    "sine_steer",
    "step_steer",
    "steering_from_csv",
]
