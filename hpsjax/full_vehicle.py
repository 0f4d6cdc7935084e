"""The full vehicle: a sprung body on four 4S4 struts, two beam axles, planar motion at a given forward speed.

Axes (ISO 8855): x forward, y to the left, z up. Corners in the order FL, FR, RL, RR. The body is a rigid sprung
mass m_s with its centre of gravity (CG) a behind the front axle, b = L - a ahead of the rear axle and h above the
ground at static rest. Both axles are beam (rigid) axles, as on the Land Rover Defender 110 (radius arms and a
Panhard rod at the front, trailing links and an A-frame at the rear): the unsprung mass of an axle is two point
masses m_u at the wheels, so an axle heaves and rolls on its tyres, and its lateral locating link sets the roll
centre at height h_rc above the ground.

Coordinates and velocities (displacements from static rest):

- body heave z (up), roll phi (positive with the left side up), pitch theta (positive nose down);
- wheel vertical displacements z_u,i (the axle at wheel i);
- planar motion: forward speed U (given: constant, or a prescribed history U(t), e.g. the rising speed of
  `hpsjax.manoeuvre.SteadyStateCircle`), lateral velocity v of the sprung CG and yaw rate r in the vehicle
  frame, and the earth-frame position (X, Y) and yaw angle psi of the CG,
  X' = U cos psi - v sin psi,  Y' = U sin psi + v cos psi,  psi' = r  (large yaw angles);
- the relaxed slip angle alpha_i of each tyre.

Kinematics: roll and pitch are small (linearised, as in the quarter car and the roll plane); yaw is not. With the
generalised velocities u = (w, p, q, v, r, w_u,FL..RR) every kinematic quantity is a constant matrix times u:

- strut compression rate (bump positive) of a strut at lateral position y_s on its axle (half strut spacing),
  at the axle station x_i: x_i' = (1/2 + y_s/t) w_uL + (1/2 - y_s/t) w_uR - w - y_s p + x_i q (the beam axle
  between the two wheel points, minus the body point above it);
- lateral velocity of the contact patches of an axle (frame axes): c_i = v + x_i r + (h - h_rc) p
  + h_rc (w_uL - w_uR)/t: the body's roll-centre point carries the axle laterally (the body rolls about the roll
  centre relative to the axle) and the axle's roll on its tyres swings it about the ground;
- lateral velocity of the unsprung masses of an axle, at the wheel-centre height h_u (their centre of gravity):
  l_i = c_i - h_u (w_uL - w_uR)/t, the same rigid axle's point h_u higher;
- longitudinal velocity of contact patch i: U - y_i r (y_i = +-t/2).

The kinetic energy T = 1/2 u^T M u (sprung mass: m_s (v^2 + w^2), I_x p^2, I_y q^2, I_z r^2 about its CG;
unsprung point masses at the wheels: m_u (w_u^2 + l^2 + (y r)^2), their lateral motion at the wheel centre)
gives the constant mass matrix M, inverted once per simulation. The equations of motion are

    M u' = -S^T F_strut + E_u^T F_tyre,z + C^T F_y,frame + L^T F_x,frame - g (m_s e_w + m_u E_u^T 1)
           + m_s g h' sin(phi) e_p - U r (m_s e_v + W^T m_u),

with S, C, L the strut, contact-lateral and contact-longitudinal matrices, W the unsprung masses' lateral matrix
(l = W u), h' = h - (b h_rc,f + a h_rc,r)/L the CG's height above the roll axis (the destabilising gravity moment
of the roll plane), and the last term the transport acceleration U r of every mass in the rotating frame. Through
C the lateral tyre forces give the roll moment F_y (h - h_rc) on the body and the kinematic load transfer
+-F_y h_rc/t on the axle's wheels; through W the unsprung masses' own lateral inertia m_u a_y at h_u moves
+-2 m_u a_y h_u/t across each axle straight to its tyres, as in the roll plane (`hpsjax.vehicle.RollPlane`). A
drive force F_drive = m U' - r (m_s v + sum m_u l_i) - sum F_x (m the whole mass) gives the forward speed its prescribed
history; its power enters the energy balance. The forward motion is prescribed, not a degree of freedom: with the
unsprung masses equal left and right, U' does not enter the other equations (the kinetic energy is
1/2 m U^2 + 1/2 u^T M u exactly), and the drive force and the inertia force m U' are taken to act in the plane of
the CG, so that the model has no longitudinal load transfer (m U' h/L per axle: 73 N at 0.1 m/s^2, 0.6 % of a
Defender axle's load) and no pitch from them; the tyres' longitudinal slip is not modelled.

Tyres: vertical as in the other models (linear spring and damper that cannot pull); laterally the Magic Formula
force of `hpsjax.tyre.MagicFormulaTyre` at the relaxed slip angle (relaxation length, `hpsjax.tyre.slip_angle_rate`)
and the actual vertical load, so that load transfer changes the cornering force; steering on the front wheels (both
at the same angle delta, no Ackermann).

Verified in tests/test_full_vehicle.py: decoupling into quarter cars, steady cornering against the bicycle model,
energy balance, SciPy Radau on the same equations written separately, finite-difference gradients, vmap.
"""

from __future__ import annotations

import dataclasses
import functools
import warnings
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from hpsjax._checks import as_numbers, check_allocation, check_positive, check_range, is_concrete, short_repr
from hpsjax.strut import Charge, Strut, charge, cylinder_pressure, end_stop_energy, end_stop_force
from hpsjax.tyre import MagicFormulaTyre, default_tyre, slip_angle_rate
from hpsjax.vehicle import DEFENDER_110_DATA, GRAVITY

#: Corner names in the order of every corner array.
CORNERS = ("FL", "FR", "RL", "RR")
_AXLE = np.array([0, 0, 1, 1])  # axle of each corner (0 front, 1 rear)
_SIDE = np.array([1.0, -1.0, 1.0, -1.0])  # +1 left, -1 right
# generalised velocities u = (w, p, q, v, r, w_u FL, FR, RL, RR)
_W, _P, _Q, _V, _R = range(5)
_N_U = 9
# the columns of the kinematic matrices that `FullVehicle.kinematics` can make non-zero (their structure): the
# strut and the contact rows hold heave, roll and pitch, or roll, lateral and yaw, and the unsprung coordinates of
# their axle; the longitudinal rows only the yaw rate
_STRUT_COLUMNS = (_W, _P, _Q, 5, 6, 7, 8)
_CONTACT_COLUMNS = (_P, _V, _R, 5, 6, 7, 8)
_LONGITUDINAL_COLUMNS = (_R,)


def _pair(value):
    """A (front, rear) pair from a number or a pair, as a float array of shape (2,)."""
    return jnp.broadcast_to(jnp.asarray(value, dtype=float), (2,))


def _corners(value):
    """The (front, rear) pair expanded to the four corners FL, FR, RL, RR."""
    return _pair(value)[_AXLE]


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class FullVehicle:
    """Full-vehicle parameters (see the module docstring for the model). Pairs are (front, rear); a number applies
    to both axles. Every float is differentiable and vmappable. The defaults are the Defender 110-class vehicle
    `hpsjax.vehicle.DEFENDER_110_DATA`, the same vehicle as the roll plane's (one axle of it) and the quarter car's
    (one corner) defaults; `defender_110` (sources and assumptions there, and on docs/models/vehicles.md).

    Attributes:
        sprung_mass: the whole sprung body, kg.
        roll_inertia, pitch_inertia, yaw_inertia: moments of inertia of the sprung body about its CG, kg m^2.
        wheelbase: L, m.
        cg_to_front_axle: a, horizontal distance from the front axle to the sprung CG, m (0 < a < L).
        cg_height: h, height of the sprung CG above the ground at static rest, m.
        track_width: lateral distance between the tyre contact centres, m (pair).
        strut_spacing: lateral distance between the two struts of an axle, m (pair); `None`: the track width.
            A strut inboard of the wheel moves less than the wheel in roll (motion ratio s/t in roll, 1 in heave
            on a beam axle).
        roll_centre_height: height of each axle's roll centre above the ground, m (pair).
        unsprung_mass: per wheel, kg (pair).
        wheel_centre_height: height h_u of the unsprung masses' centre of gravity (the wheel centre: the tyre's
            loaded radius) above the ground, m (pair); their own lateral inertia moves 2 m_u a_y h_u/t across the
            axle, as in the roll plane.
        tyre_stiffness: vertical, per tyre, N/m (pair).
        tyre_damping: vertical, per tyre, N s/m (pair).
        tyre: the lateral tyre model of all four wheels (`hpsjax.tyre.MagicFormulaTyre`: Magic Formula lateral
            force at the actual vertical load, relaxation length); default `hpsjax.tyre.default_tyre()`.
        strut_rear: the rear axle's strut, or `None` for the strut passed to `simulate` at all four corners.
            Its static choices (gas model, damper law, topology, levelling) and valve time constant must equal
            the front strut's.
        nominal_sprung_mass: sprung mass at which every corner's accumulators were charged (distributed over the
            corners as the actual load), kg; `None`: the actual sprung mass.
    """

    sprung_mass: float = DEFENDER_110_DATA.sprung_mass  # kg, 2400
    roll_inertia: float = DEFENDER_110_DATA.roll_inertia  # kg m^2, 1090
    pitch_inertia: float = DEFENDER_110_DATA.pitch_inertia  # kg m^2, 4680
    yaw_inertia: float = DEFENDER_110_DATA.yaw_inertia  # kg m^2, 4870
    wheelbase: float = DEFENDER_110_DATA.wheelbase  # m, 2.794
    cg_to_front_axle: float = DEFENDER_110_DATA.cg_to_front_axle  # m, 1.397
    cg_height: float = DEFENDER_110_DATA.cg_height  # m, 0.85
    track_width: Any = DEFENDER_110_DATA.track_width  # m, 1.486
    strut_spacing: Any = None  # m (the track)
    roll_centre_height: Any = DEFENDER_110_DATA.roll_centre_height  # m, 0.30
    unsprung_mass: Any = DEFENDER_110_DATA.unsprung_mass  # kg, 80
    wheel_centre_height: Any = DEFENDER_110_DATA.wheel_centre_height  # m, 0.38
    tyre_stiffness: Any = DEFENDER_110_DATA.tyre_stiffness  # N/m, 275e3
    tyre_damping: Any = DEFENDER_110_DATA.tyre_damping  # N s/m, 0
    tyre: MagicFormulaTyre = dataclasses.field(default_factory=default_tyre)
    strut_rear: Strut | None = None
    nominal_sprung_mass: float | None = None  # kg

    n_struts = 4

    def validate(self) -> None:
        """Raise `ValueError` naming the parameter for any value outside its physical range."""
        check_positive("sprung_mass", self.sprung_mass, "kg", shape=())
        check_positive("roll_inertia", self.roll_inertia, "kg m^2", shape=())
        check_positive("pitch_inertia", self.pitch_inertia, "kg m^2", shape=())
        check_positive("yaw_inertia", self.yaw_inertia, "kg m^2", shape=())
        check_positive("wheelbase", self.wheelbase, "m", shape=())
        if is_concrete((self.wheelbase, self.cg_to_front_axle)):
            check_range(
                "cg_to_front_axle",
                self.cg_to_front_axle,
                "m",
                lower=0.0,
                upper=float(self.wheelbase),
                upper_inclusive=False,
                shape=(),
            )
        check_range("cg_height", self.cg_height, "m", lower=0.0, upper=5.0, shape=())
        check_range("track_width", self.track_width, "m", lower=0.0, upper=5.0, shape=(2,))
        if self.strut_spacing is not None:
            check_positive("strut_spacing", self.strut_spacing, "m", shape=(2,))
            if is_concrete((self.strut_spacing, self.track_width)) and np.any(
                np.broadcast_to(np.asarray(self.strut_spacing, dtype=float), (2,))
                > np.broadcast_to(np.asarray(self.track_width, dtype=float), (2,))
            ):
                raise ValueError(
                    f"strut_spacing = {self.strut_spacing!r} m is outside the allowed range "
                    f"(0, track_width = {self.track_width!r}] m"
                )
        if is_concrete(self.cg_height):
            check_range(
                "roll_centre_height",
                self.roll_centre_height,
                "m",
                lower=-1.0,
                upper=float(self.cg_height),
                upper_inclusive=False,
                shape=(2,),
            )
        check_positive("unsprung_mass", self.unsprung_mass, "kg", shape=(2,))
        check_range(
            "wheel_centre_height", self.wheel_centre_height, "m", lower=0.0, lower_inclusive=True, upper=2.0, shape=(2,)
        )
        check_positive("tyre_stiffness", self.tyre_stiffness, "N/m", shape=(2,))
        check_range("tyre_damping", self.tyre_damping, "N s/m", lower=0.0, lower_inclusive=True, shape=(2,))
        self.tyre.validate()
        if self.nominal_sprung_mass is not None:
            check_positive("nominal_sprung_mass", self.nominal_sprung_mass, "kg", shape=())
        if self.strut_rear is not None:
            self.strut_rear.validate()

    def replace(self, **changes) -> FullVehicle:
        return dataclasses.replace(self, **changes)

    # ----- geometry --------------------------------------------------------------------------------------------
    @property
    def cg_to_rear_axle(self):
        """b = L - a, m."""
        return self.wheelbase - self.cg_to_front_axle

    def corner_stations(self):
        """Longitudinal positions x_i of the axles relative to the CG, m: (a, a, -b, -b)."""
        a, b = self.cg_to_front_axle, self.cg_to_rear_axle
        return jnp.stack([a, a, -b, -b]).astype(float)

    def corner_lateral_positions(self):
        """Lateral positions y_i of the tyre contact centres, m: (t_f/2, -t_f/2, t_r/2, -t_r/2)."""
        return 0.5 * _corners(self.track_width) * _SIDE

    def roll_axis_height(self):
        """Height of the roll axis at the CG station, (b h_rc,f + a h_rc,r)/L, m."""
        h_rc = _pair(self.roll_centre_height)
        return (self.cg_to_rear_axle * h_rc[0] + self.cg_to_front_axle * h_rc[1]) / self.wheelbase

    def body_mass(self):
        """Masses of the body coordinates (heave, roll, pitch): m_s (kg), I_x, I_y (kg m^2), shape (3,)."""
        return jnp.stack([self.sprung_mass, self.roll_inertia, self.pitch_inertia]).astype(float)

    def strut_load(self, sprung_mass):
        """Static strut loads, N, shape (4,): m_s g b/(2L) at the front struts, m_s g a/(2L) at the rear."""
        share = jnp.stack([self.cg_to_rear_axle, self.cg_to_front_axle]) / (2.0 * self.wheelbase)
        return sprung_mass * GRAVITY * share[_AXLE]

    def kinematics(self):
        """The constant kinematic matrices (strut, contact-lateral, contact-longitudinal), each (4, 9).

        Rows are the corners FL, FR, RL, RR; columns the generalised velocities (w, p, q, v, r, w_u FL..RR).
        """
        t = _corners(self.track_width)
        half_strut = 0.5 * (t if self.strut_spacing is None else _corners(self.strut_spacing)) * _SIDE
        x = self.corner_stations()
        y = self.corner_lateral_positions()
        h_rc = _corners(self.roll_centre_height)
        left = np.array([0, 0, 2, 2])  # the left wheel of each corner's axle
        right = left + 1
        rows = np.arange(4)
        strut = jnp.zeros((4, _N_U))
        strut = strut.at[:, _W].set(-1.0).at[:, _P].set(-half_strut).at[:, _Q].set(x)
        strut = strut.at[rows, 5 + left].add(0.5 + half_strut / t).at[rows, 5 + right].add(0.5 - half_strut / t)
        contact = jnp.zeros((4, _N_U))
        contact = contact.at[:, _V].set(1.0).at[:, _R].set(x).at[:, _P].set(self.cg_height - h_rc)
        contact = contact.at[rows, 5 + left].add(h_rc / t).at[rows, 5 + right].add(-h_rc / t)
        longitudinal = jnp.zeros((4, _N_U)).at[:, _R].set(-y)
        return strut, contact, longitudinal

    def unsprung_lateral_matrix(self):
        """W (4, 9): the lateral velocities (frame axes) of the unsprung masses at the wheel-centre height h_u,
        l_i = W u = c_i - h_u (w_uL - w_uR)/t, the contact-patch velocity c_i less the axle's roll on its tyres
        times h_u (the axle is rigid: its point h_u above the ground)."""
        _, contact, _ = self.kinematics()
        t = _corners(self.track_width)
        h_u = _corners(self.wheel_centre_height)
        left = np.array([0, 0, 2, 2])
        rows = np.arange(4)
        return contact.at[rows, 5 + left].add(-h_u / t).at[rows, 6 + left].add(h_u / t)

    def mass_matrix(self):
        """The constant mass matrix M (9, 9) of the kinetic energy 1/2 u^T M u, kg (kg m, kg m^2)."""
        _, _, longitudinal = self.kinematics()
        unsprung_lateral = self.unsprung_lateral_matrix()
        m_u = _corners(self.unsprung_mass)
        body = jnp.stack(
            [self.sprung_mass, self.roll_inertia, self.pitch_inertia, self.sprung_mass, self.yaw_inertia]
        ).astype(float)
        diagonal = jnp.concatenate([body, m_u])
        lateral = unsprung_lateral.T @ (m_u[:, None] * unsprung_lateral) + longitudinal.T @ (
            m_u[:, None] * longitudinal
        )
        return jnp.diag(diagonal) + lateral


class FullVehicleState(NamedTuple):
    """State of the full vehicle, displacements from static rest (corner arrays in the order FL, FR, RL, RR).

    body_position: heave z (m), roll phi, pitch theta (rad), shape (3,).
    body_velocity: their rates, shape (3,).
    unsprung_position: wheel vertical displacements, m, shape (4,).
    unsprung_velocity: m/s, shape (4,).
    gas_volume: accumulator gas volumes, m^3, shape (4, 2).
    gas_temperature: K, shape (4, 2).
    valves: openings (bypass 1, bypass 2, valve 3), shape (4, 3).
    planar_position: earth-frame X, Y of the CG (m) and yaw angle psi (rad), shape (3,).
    planar_velocity: lateral velocity v of the CG (m/s, vehicle frame) and yaw rate r (rad/s), shape (2,).
    slip_angle: relaxed slip angles of the tyres, rad (positive gives a force to the left), shape (4,).
    driver_steering: the driver's road-wheel angle (its state, `hpsjax.driver`), rad; 0 without a driver.
    time: the time since the start, s (its rate is 1): the clock of a prescribed speed history U(t).
    """

    body_position: jax.Array
    body_velocity: jax.Array
    unsprung_position: jax.Array
    unsprung_velocity: jax.Array
    gas_volume: jax.Array
    gas_temperature: jax.Array
    valves: jax.Array
    planar_position: jax.Array
    planar_velocity: jax.Array
    slip_angle: jax.Array
    driver_steering: jax.Array
    time: jax.Array


class FullExcitation(NamedTuple):
    """Inputs of the full vehicle; the first three are sampled at half steps t_k = k dt/2, k = 0..2N.

    road_height: road height under each tyre (FL, FR, RL, RR), m, shape (4, 2N + 1).
    road_rate: its time derivative, m/s, shape (4, 2N + 1).
    steering_angle: open-loop road-wheel steering angle of the front wheels, rad (positive left), (2N + 1,).
    speed: forward speed U, m/s: a number (constant), or a speed history, any pytree with a method `speed(t)` (t
        in s, jnp-differentiable; e.g. `hpsjax.manoeuvre.SpeedHistory` or `hpsjax.manoeuvre.SteadyStateCircle`).
    driver: a path-following driver (`hpsjax.driver.PreviewDriver`), whose lagged road-wheel angle is added to the
        open-loop steering, or None.
    path: the path the driver follows (with `lateral_error(x, y)`, e.g. `hpsjax.manoeuvre.Path`), or None.
    start: the initial earth-frame position X, Y of the CG (m) and yaw angle (rad), shape (3,); None: (0, 0, 0).
    """

    road_height: jax.Array
    road_rate: jax.Array
    steering_angle: jax.Array
    speed: Any
    driver: Any = None
    path: Any = None
    start: Any = None

    @property
    def n_steps(self) -> int:
        return (self.road_height.shape[-1] - 1) // 2


def _strut_arrays(strut: Strut) -> Strut:
    """The strut with its pair-valued fields as float arrays (so that two struts stack leaf by leaf)."""
    return strut.replace(
        **{
            name: jnp.broadcast_to(jnp.asarray(getattr(strut, name), dtype=float), (2,))
            for name in ("accumulator_volumes", "damper_coefficients", "bypass_coefficients", "bypass_valves_open")
        }
    )


def check_axle_struts(front: Strut, rear: Strut) -> None:
    """Raise `ValueError` unless the rear strut has the front strut's static choices and valve time constant."""
    for name in ("damper_law", "levelling", "accumulators"):
        if getattr(front, name) != getattr(rear, name):
            raise ValueError(
                f"strut_rear.{name} = {getattr(rear, name)!r} differs from the front strut's "
                f"{getattr(front, name)!r}; the static choices must be the same on both axles"
            )
    if (front.gas.name, front.gas.constants) != (rear.gas.name, rear.gas.constants):
        raise ValueError(
            f"strut_rear.gas = {rear.gas.name!r} differs from the front strut's {front.gas.name!r}; "
            f"the gas model must be the same on both axles"
        )
    if (front.gas.polytropic_exponent is None) != (rear.gas.polytropic_exponent is None):
        raise ValueError("strut_rear.gas.polytropic_exponent must be given on both axles or on neither")
    if is_concrete((front.valve_time_constant, rear.valve_time_constant)) and float(front.valve_time_constant) != float(
        rear.valve_time_constant
    ):
        raise ValueError(
            f"strut_rear.valve_time_constant = {float(rear.valve_time_constant)!r} s differs from the "
            f"front strut's {float(front.valve_time_constant)!r} s; it must be the same on both axles"
        )


def corner_struts(vehicle: FullVehicle, strut: Strut) -> Strut:
    """The struts of the four corners as one `Strut` whose float leaves have a leading corner axis of 4."""
    rear = strut if vehicle.strut_rear is None else vehicle.strut_rear
    front, rear = _strut_arrays(strut), _strut_arrays(rear)
    return jax.tree_util.tree_map(lambda f, r: jnp.stack([f, f, r, r]).astype(float), front, rear)


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class FullSetup:
    """Everything the full vehicle's right-hand side needs that does not change in time."""

    vehicle: FullVehicle
    strut: Strut  # the front strut as passed to `simulate`
    corner_strut: Strut  # per-corner struts, leaves with a leading axis of 4
    charge: Charge  # per corner, leading axis 4
    static_tyre_force: jax.Array  # N, (4,)
    inverse_mass: jax.Array  # (9, 9)
    strut_matrix: jax.Array  # (4, 9)
    contact_matrix: jax.Array  # (4, 9)
    longitudinal_matrix: jax.Array  # (4, 9)
    unsprung_lateral_matrix: jax.Array  # (4, 9), the unsprung masses' lateral velocities at the wheel centres
    speed: Any  # m/s: a scalar, or a speed history with `speed(t)` (`forward_speed`)
    driver: Any = None
    path: Any = None
    start: Any = None  # initial (X, Y, yaw), m, m, rad


def make_setup(vehicle: FullVehicle, strut: Strut, excitation: FullExcitation | None = None) -> FullSetup:
    """Charges at the corners' static loads (or the nominal ones), the mass matrix's inverse, the kinematics."""
    nominal = vehicle.sprung_mass if vehicle.nominal_sprung_mass is None else vehicle.nominal_sprung_mass
    loads = vehicle.strut_load(vehicle.sprung_mass)
    nominal_loads = vehicle.strut_load(nominal)
    struts = corner_struts(vehicle, strut)
    ch = jax.vmap(charge)(struts, nominal_loads, loads)
    strut_matrix, contact, longitudinal = vehicle.kinematics()
    speed = 1.0 if excitation is None else excitation.speed
    if not hasattr(speed, "speed"):
        speed = jnp.asarray(speed, dtype=float)
    return FullSetup(
        vehicle=vehicle,
        strut=strut,
        corner_strut=struts,
        charge=ch,
        static_tyre_force=loads + _corners(vehicle.unsprung_mass) * GRAVITY,
        inverse_mass=jnp.linalg.inv(vehicle.mass_matrix()),
        strut_matrix=strut_matrix,
        contact_matrix=contact,
        longitudinal_matrix=longitudinal,
        unsprung_lateral_matrix=vehicle.unsprung_lateral_matrix(),
        speed=speed,
        driver=None if excitation is None else excitation.driver,
        path=None if excitation is None else excitation.path,
        start=None if excitation is None or excitation.start is None else jnp.asarray(excitation.start, dtype=float),
    )


def passive_commands(setup: FullSetup) -> jax.Array:
    """The passive valve openings of the four corners, shape (4, 3)."""
    return jax.vmap(lambda s: s.valve_commands())(setup.corner_strut)


def initial_state(setup: FullSetup, valves: jax.Array | None = None) -> FullVehicleState:
    """Static equilibrium at the actual load, running straight: zero displacements and rates, gas at ambient
    temperature, the CG at the excitation's start position (default the origin, heading along X)."""
    s = setup.corner_strut
    valves = passive_commands(setup) if valves is None else jnp.broadcast_to(valves, (4, 3))
    temperature = jnp.broadcast_to(jnp.asarray(s.gas.ambient_temperature, dtype=float)[:, None], (4, 2))
    return FullVehicleState(
        body_position=jnp.zeros(3),
        body_velocity=jnp.zeros(3),
        unsprung_position=jnp.zeros(4),
        unsprung_velocity=jnp.zeros(4),
        gas_volume=setup.charge.static_volumes,
        gas_temperature=temperature,
        valves=valves.astype(float),
        planar_position=jnp.zeros(3) if setup.start is None else setup.start,
        planar_velocity=jnp.zeros(2),
        slip_angle=jnp.zeros(4),
        driver_steering=jnp.zeros(()),
        time=jnp.zeros(()),
    )


def forward_speed(history, time):
    """The forward speed U (m/s) and its rate U' (m/s^2) at `time` (s): a number is a constant speed (U' = 0); a
    speed history (anything with `speed(t)`) gives U(t) and, by forward-mode differentiation, U'(t)."""
    if hasattr(history, "speed"):
        time = jnp.asarray(time, dtype=float)
        return jax.jvp(history.speed, (time,), (jnp.ones_like(time),))
    speed = jnp.asarray(history, dtype=float)
    return speed, jnp.zeros_like(speed)


def _corner_strut(s: Strut, ch: Charge, valves, gas_volume, gas_temperature, compression, compression_rate):
    """One corner's strut (scalar leaves): force, pressures, gas rates and losses, as the quarter car's."""
    mass = ch.gas_mass
    if s.single_accumulator:
        p1, heating1 = s.gas.pressure_and_heating(mass[0], gas_volume[0], gas_temperature[0])
        gas_pressure = jnp.stack([p1, jnp.asarray(ch.static_pressure, dtype=p1.dtype)])
        heating = jnp.stack([heating1, jnp.zeros_like(heating1)])
        heat_flow = s.accumulator_gas(0).heat_flow(mass[0], gas_volume[0], gas_temperature[0])
    else:
        gas_pressure, heating = s.gas.pressure_and_heating(mass, gas_volume, gas_temperature)
        heat_flow = jnp.sum(s.accumulator_gas().heat_flow(mass, gas_volume, gas_temperature))
    pc, flows = cylinder_pressure(s, valves, gas_pressure, s.piston_area * compression_rate)
    end_stop = end_stop_force(s, compression + ch.static_offset)
    strut_force = (pc - s.atmospheric_pressure) * s.piston_area + end_stop
    volume_rate = -flows
    # each accumulator's own thermal time constant (Strut.thermal_time_constant_reference_volume)
    temperature_rate = s.accumulator_gas().heating_rate(gas_temperature) + heating * volume_rate
    if s.single_accumulator:
        temperature_rate = temperature_rate.at[1].set(0.0)
    hydraulic_loss = jnp.sum(flows * (pc - gas_pressure))
    return strut_force, end_stop, pc, gas_pressure, volume_rate, temperature_rate, hydraulic_loss, heat_flow


@functools.partial(jax.custom_jvp, nondiff_argnums=(2,))
def _matvec(matrix, vector, columns=None):
    """matrix @ vector for the full vehicle's small matrices, written as a sum over the columns.

    As `dot_general`s under `vmap` the (4, 9) and (9, 9) products of one load's vectors were separate library
    calls (YNNPACK), and as broadcast products with a sum they were reductions: either way a kernel each, with
    its operands in memory. The sum of columns is elementwise and fuses with its producers and consumers
    (docs/PERFORMANCE_NOTES.md). `columns`: those that can be non-zero (the others are skipped), default all.
    The derivative is the same product as `dot`s (`_matvec_jvp`).
    """
    columns = range(matrix.shape[1]) if columns is None else columns
    # lax.index_in_dim, not matrix[:, j]: jnp's indexing is slow to trace, and the step is traced several times
    column, element = jax.lax.index_in_dim, jax.lax.index_in_dim
    return sum(column(matrix, j, 1, False) * element(vector, j, 0, False) for j in columns)


def _product_tangent(out, d_vector, d_matrix, vector_term, matrix_term):
    """The tangent of a product from its nonzero parts: symbolic zeros (an undifferentiated matrix, e.g. the
    kinematics when only strut parameters are design variables) add no `dot`."""
    terms = [
        term(d)
        for d, term in ((d_vector, vector_term), (d_matrix, matrix_term))
        if not isinstance(d, jax.custom_derivatives.SymbolicZero)
    ]
    return sum(terms) if terms else jnp.zeros_like(out)


@functools.partial(_matvec.defjvp, symbolic_zeros=True)
def _matvec_jvp(columns, primals, tangents):
    # the tangents (and in reverse mode their transposes) as `dot`s: differentiating the column sums gave a
    # slice, a product and a pad per column, which made the full vehicle's `jit(grad)` take 30 % longer to compile
    matrix, vector = primals
    d_matrix, d_vector = tangents
    out = _matvec(matrix, vector, columns)
    return out, _product_tangent(out, d_vector, d_matrix, lambda d: matrix @ d, lambda d: d @ vector)


@jax.custom_jvp
def _rmatvec(matrix, vector):
    """matrix.T @ vector in the form of `_matvec` (a sum over the rows; its derivative as `dot`s)."""
    take = jax.lax.index_in_dim
    return sum(take(matrix, i, 0, False) * take(vector, i, 0, False) for i in range(matrix.shape[0]))


@functools.partial(_rmatvec.defjvp, symbolic_zeros=True)
def _rmatvec_jvp(primals, tangents):
    matrix, vector = primals
    d_matrix, d_vector = tangents
    out = _rmatvec(matrix, vector)
    return out, _product_tangent(out, d_vector, d_matrix, lambda d: matrix.T @ d, lambda d: d.T @ vector)


def _velocity(y: FullVehicleState):
    return jnp.concatenate([y.body_velocity, y.planar_velocity, y.unsprung_velocity])


def derivatives(setup: FullSetup, y: FullVehicleState, road_height, road_rate, steering_angle, commands):
    """The right-hand side dy/dt and the instantaneous outputs of the full vehicle (see the module docstring)."""
    v = setup.vehicle
    speed, speed_rate = forward_speed(setup.speed, y.time)
    u = _velocity(y)
    position = jnp.concatenate([y.body_position, jnp.zeros(2), y.unsprung_position])
    compression = _matvec(setup.strut_matrix, position, _STRUT_COLUMNS)
    compression_rate = _matvec(setup.strut_matrix, u, _STRUT_COLUMNS)
    (strut_force, end_stop, pc, gas_pressure, volume_rate, temperature_rate, hydraulic_loss, heat_flow) = jax.vmap(
        _corner_strut
    )(setup.corner_strut, setup.charge, y.valves, y.gas_volume, y.gas_temperature, compression, compression_rate)

    k_t, c_t = _corners(v.tyre_stiffness), _corners(v.tyre_damping)
    deflection = setup.static_tyre_force / k_t + road_height - y.unsprung_position
    tyre_force = jnp.maximum(k_t * deflection + c_t * (road_rate - y.unsprung_velocity), 0.0)

    # steering: open loop plus the driver, on the front wheels
    x_e, y_e, yaw = y.planar_position[0], y.planar_position[1], y.planar_position[2]
    lateral_velocity, yaw_rate = y.planar_velocity[0], y.planar_velocity[1]
    steer = steering_angle
    driver_rate = jnp.zeros_like(y.driver_steering)
    if setup.driver is not None:
        from hpsjax.driver import state_rate

        steer = steer + y.driver_steering
        driver_rate = state_rate(
            setup.driver, y.driver_steering, setup.path, x_e, y_e, yaw, lateral_velocity, yaw_rate, speed
        )
    # the front wheels share one angle and the rear ones are not steered: two transcendentals, not eight
    cos_steer, sin_steer = jnp.cos(steer), jnp.sin(steer)
    cos_d = jnp.stack([cos_steer, cos_steer, jnp.ones_like(steer), jnp.ones_like(steer)])
    sin_d = jnp.stack([sin_steer, sin_steer, jnp.zeros_like(steer), jnp.zeros_like(steer)])
    contact_lateral = _matvec(setup.contact_matrix, u, _CONTACT_COLUMNS)
    contact_forward = speed + _matvec(setup.longitudinal_matrix, u, _LONGITUDINAL_COLUMNS)
    wheel_forward = contact_forward * cos_d + contact_lateral * sin_d
    wheel_lateral = -contact_forward * sin_d + contact_lateral * cos_d
    slip_rate = slip_angle_rate(y.slip_angle, wheel_lateral, wheel_forward, v.tyre.relaxation_length)
    lateral_force = v.tyre.lateral_force(y.slip_angle, tyre_force)
    force_x = -lateral_force * sin_d
    force_y = lateral_force * cos_d

    m_s = v.sprung_mass
    m_u = _corners(v.unsprung_mass)
    h_axis = v.cg_height - v.roll_axis_height()
    phi = y.body_position[1]
    transport = speed * yaw_rate
    generalised = (
        -_rmatvec(setup.strut_matrix, strut_force)
        + _rmatvec(setup.contact_matrix, force_y)
        + _rmatvec(setup.longitudinal_matrix, force_x)
        - transport * _rmatvec(setup.unsprung_lateral_matrix, m_u)
    )
    generalised = generalised.at[5:].add(tyre_force - m_u * GRAVITY)
    generalised = generalised.at[_W].add(-m_s * GRAVITY).at[_V].add(-transport * m_s)
    generalised = generalised.at[_P].add(m_s * GRAVITY * h_axis * jnp.sin(phi))
    acceleration = _matvec(setup.inverse_mass, generalised)

    planar_rate = jnp.stack(
        [
            speed * jnp.cos(yaw) - lateral_velocity * jnp.sin(yaw),
            speed * jnp.sin(yaw) + lateral_velocity * jnp.cos(yaw),
            yaw_rate,
        ]
    )
    valve_rate = (commands - y.valves) * (1.0 / setup.strut.valve_time_constant)
    dy = FullVehicleState(
        y.body_velocity,
        acceleration[:3],
        y.unsprung_velocity,
        acceleration[5:],
        volume_rate,
        temperature_rate,
        valve_rate,
        planar_rate,
        acceleration[3:5],
        slip_rate,
        driver_rate,
        jnp.ones_like(y.time),
    )

    lateral_momentum = m_s * lateral_velocity + jnp.sum(
        m_u * _matvec(setup.unsprung_lateral_matrix, u, _CONTACT_COLUMNS)
    )
    drive_force = (m_s + jnp.sum(m_u)) * speed_rate - yaw_rate * lateral_momentum - jnp.sum(force_x)
    tyre_loss = jnp.where(tyre_force > 0, c_t * (road_rate - y.unsprung_velocity) ** 2, 0.0)
    outputs = {
        "body_acceleration": acceleration[:3],
        "lateral_acceleration": acceleration[_V] + transport,
        "yaw_rate": yaw_rate,
        "lateral_velocity": lateral_velocity,
        "planar_position": y.planar_position,
        "steering_angle": steer,
        "compression": compression,
        "compression_rate": compression_rate,
        "strut_force": strut_force,
        "end_stop_force": end_stop,
        "cylinder_pressure": pc,
        "gas_pressure": gas_pressure,
        "gas_temperature": y.gas_temperature,
        "gas_volume": y.gas_volume,
        "tyre_force": tyre_force,
        "lateral_tyre_force": lateral_force,
        "slip_angle": y.slip_angle,
        "valves": y.valves,
        "body_position": y.body_position,
        "body_velocity": y.body_velocity,
        "road_power": jnp.sum(tyre_force * road_rate),
        # power of the tyres' lateral forces at their contact patches and of the drive force holding U
        "manoeuvre_power": jnp.sum(force_x * contact_forward + force_y * contact_lateral) + speed * drive_force,
        "dissipated_power": jnp.sum(hydraulic_loss + tyre_loss),
        "heat_to_gas": jnp.sum(heat_flow),
    }
    return dy, outputs


def mechanical_energy(setup: FullSetup, y: FullVehicleState, road_height):
    """Kinetic energy (of the forward motion, 1/2 m U^2, and of the motion relative to straight running at U),
    gravitational, tyre, end-stop and gas stored energy plus p_atm V, J;
    dE/dt = road_power + manoeuvre_power - dissipated_power + heat_to_gas."""
    v, s, ch = setup.vehicle, setup.corner_strut, setup.charge
    u = _velocity(y)
    m_u = _corners(v.unsprung_mass)
    speed, _ = forward_speed(setup.speed, y.time)
    kinetic = 0.5 * u @ v.mass_matrix() @ u + 0.5 * (v.sprung_mass + jnp.sum(m_u)) * speed**2
    h_axis = v.cg_height - v.roll_axis_height()
    gravity = GRAVITY * (
        v.sprung_mass * y.body_position[0]
        + jnp.sum(m_u * y.unsprung_position)
        + v.sprung_mass * h_axis * (jnp.cos(y.body_position[1]) - 1.0)
    )
    k_t = _corners(v.tyre_stiffness)
    deflection = setup.static_tyre_force / k_t + road_height - y.unsprung_position
    tyre = 0.5 * jnp.sum(k_t * jnp.maximum(deflection, 0.0) ** 2)
    position = jnp.concatenate([y.body_position, jnp.zeros(2), y.unsprung_position])
    compression = setup.strut_matrix @ position
    stops = jnp.sum(jax.vmap(end_stop_energy)(s, compression + ch.static_offset))
    gas = jnp.sum(
        jax.vmap(lambda si, m, vol, temp: si.gas.stored_energy(m, vol, temp))(
            s, ch.gas_mass, y.gas_volume, y.gas_temperature
        )
    )
    return kinetic + gravity + tyre + stops + gas + jnp.sum(s.atmospheric_pressure[:, None] * y.gas_volume)


def axle_setups(setup: FullSetup):
    """The two axles as quarter-car `hpsjax.simulation.Setup`s of two corners each (front, rear), for the checks
    that `simulate` makes per strut (static position, fast modes, pressure equalisation)."""
    from hpsjax.simulation import Setup
    from hpsjax.vehicle import QuarterCar

    v = setup.vehicle
    rear = setup.strut if v.strut_rear is None else v.strut_rear
    m_u, k_t, c_t = _pair(v.unsprung_mass), _pair(v.tyre_stiffness), _pair(v.tyre_damping)
    loads = v.strut_load(v.sprung_mass)
    axles = []
    for j, (strut, rows) in enumerate(((setup.strut, slice(0, 2)), (rear, slice(2, 4)))):
        ch = jax.tree_util.tree_map(lambda leaf, rows=rows: leaf[rows], setup.charge)
        corner = QuarterCar(
            sprung_mass=loads[2 * j] / GRAVITY, unsprung_mass=m_u[j], tyre_stiffness=k_t[j], tyre_damping=c_t[j]
        )
        axles.append(Setup(vehicle=corner, strut=strut, charge=ch, static_tyre_force=setup.static_tyre_force[rows]))
    return tuple(axles)


def equalisation_time_constant(setup: FullSetup, valves=None):
    """The smallest pressure-equalisation time constant over the two axles' struts, s (see
    `hpsjax.simulation.equalisation_time_constant`)."""
    from hpsjax.simulation import equalisation_time_constant as one_axle

    valves = jnp.ones((4, 3)) if valves is None else jnp.broadcast_to(valves, (4, 3))
    front, rear = axle_setups(setup)
    return jnp.minimum(one_axle(front, valves[:2]), one_axle(rear, valves[2:]))


def road_excitation(
    vehicle: FullVehicle,
    dt: float,
    n_steps: int,
    speed,
    left=None,
    right=None,
    *,
    steering=None,
    driver=None,
    path=None,
    start=None,
) -> FullExcitation:
    """The full vehicle's excitation: roads on the four wheel paths, open-loop steering, a driver.

    Args:
        vehicle: the `FullVehicle` (its wheelbase delays the rear wheels).
        dt: time step, s.
        n_steps: number of steps.
        speed: forward speed U, m/s (> 0): a number, or a speed history U(t) (anything with `speed(t)`, e.g.
            `hpsjax.manoeuvre.SpeedHistory`, `hpsjax.manoeuvre.SteadyStateCircle`), on a flat road only.
        left: road (`hpsjax.road.Road`) of the left wheel track; `None` is a flat road.
        right: road of the right wheel track; `None` drives both sides with `left`.
        steering: open-loop front-wheel steering angle, rad: a function of time t (s, jnp-compatible) or `None`.
        driver: a path-following driver (`hpsjax.driver.PreviewDriver`), or `None`.
        path: the path the driver follows (`hpsjax.manoeuvre.Path`), or `None`.
        start: initial (X, Y, yaw) of the CG (m, m, rad); `None`: the origin, heading along X.
    """
    from hpsjax.road import Flat, sample_wheel_paths

    if isinstance(n_steps, (int, np.integer)) and not isinstance(n_steps, bool):
        # four tracks' heights and rates and the steering at 2N + 1 half steps, and as much again while sampling
        check_allocation(f"n_steps = {n_steps}", 2 * 8.0 * 9 * (2 * float(n_steps) + 1), "shorten the run or raise dt")
    time = 0.5 * jnp.asarray(dt, dtype=float) * jnp.arange(2 * int(n_steps) + 1)
    if hasattr(speed, "speed"):  # a speed history U(t)
        if not all(road is None or isinstance(road, Flat) for road in (left, right)):
            raise ValueError(
                "a speed history U(t) needs a flat road (left and right None or Flat): the wheel paths are "
                "sampled at a constant speed"
            )
        samples = speed.speed(time)
        if is_concrete(samples) and not bool(jnp.all(samples > 0.0)):
            raise ValueError(
                f"the speed history reaches {float(jnp.min(samples))!r} m/s within the run; the allowed range is "
                "(0, inf) m/s"
            )
        height, rate = sample_wheel_paths(Flat(), None, float(samples[0]), dt, n_steps, vehicle.wheelbase)
    else:
        check_positive("speed", speed, "m/s")
        left = Flat() if left is None else left
        height, rate = sample_wheel_paths(left, right, speed, dt, n_steps, vehicle.wheelbase)
        speed = jnp.asarray(speed, dtype=float)
    if steering is not None and not callable(steering):
        advice = (
            ": pass lambda t: steering.road_wheel_angle(t, steering_ratio)"
            if hasattr(steering, "road_wheel_angle")
            else ""
        )
        what = "is not a function of time t (s) -> road-wheel angle (rad)"
        raise TypeError(f"steering = {short_repr(steering)} {what}{advice}")
    steer = jnp.zeros_like(time) if steering is None else jnp.asarray(steering(time), dtype=float)
    if driver is not None:
        if not callable(getattr(driver, "validate", None)):
            raise TypeError(f"driver = {short_repr(driver)} is not a driver: expected an hpsjax.driver.PreviewDriver")
        driver.validate()  # a zero or negative lag, gain or preview would steer the vehicle with NaN
        if not callable(getattr(path, "lateral_error", None)):
            raise TypeError(
                f"path = {short_repr(path)} is not a path: a driver needs the path it follows (an "
                "hpsjax.manoeuvre.Path, e.g. double_lane_change_course().path)"
            )
    if start is not None:
        check_range("start", start, "m, m, rad", shape=(3,))
        if np.shape(start) != (3,):
            raise ValueError(f"start = {short_repr(start)} has shape {np.shape(start)}: expected (X, Y, yaw)")
    return FullExcitation(
        height,
        rate,
        steer,
        speed,
        driver,
        path,
        None if start is None else jnp.asarray(start, dtype=float),
    )


def _full_history(function: str, trajectory, needed: tuple[str, ...]) -> dict:
    """The history of a full-vehicle `trajectory`, or a `TypeError` for anything else (a quarter-car or roll-plane
    trajectory, whose body has 1 or 2 coordinates, not 3) and a `ValueError` naming the outputs that `function`
    reads and `simulate(..., outputs=...)` dropped."""
    history = getattr(trajectory, "history", None)
    if not isinstance(history, dict):
        raise TypeError(f"trajectory = {short_repr(trajectory)} is not a Trajectory of hpsjax.simulate")
    setup = getattr(trajectory, "setup", None)
    body = next((np.shape(history[k]) for k in ("body_position", "body_acceleration") if k in history), None)
    kind = None
    if setup is not None and not isinstance(setup, FullSetup):
        kind = type(getattr(setup, "vehicle", setup)).__name__
    elif body is not None and (len(body) < 2 or body[-2] != 3):
        kind = f"vehicle of {body[-2] if len(body) >= 2 else 0} body coordinate(s)"
    if kind is not None:
        raise TypeError(
            f"{function}: the trajectory is of a {kind}, not of a full vehicle: simulate an "
            "hpsjax.full_vehicle.FullVehicle (hpsjax.simulation.summary_metrics reduces the other vehicles)"
        )
    missing = [name for name in needed if name not in history]
    if missing:
        raise ValueError(
            f"{function}: the trajectory lacks the outputs {missing}, which it reads: keep them in "
            "simulate(..., outputs=...) (or outputs=None, every output)"
        )
    return history


_SUMMARY_OUTPUTS = (
    "body_acceleration",
    "body_position",
    "body_velocity",
    "compression",
    "end_stop_force",
    "gas_pressure",
    "gas_temperature",
    "gas_volume",
    "lateral_acceleration",
    "lateral_tyre_force",
    "tyre_force",
    "yaw_rate",
)


def course_metrics(
    trajectory,
    course,
    *,
    vehicle_width: float | None = None,
    vehicle_length: float = 4.6,
    reference_to_front: float | None = None,
) -> dict:
    """How the vehicle went through a cone course (`hpsjax.manoeuvre.Course`): cone strikes, the largest path
    deviation and lane violation (`Course.evaluate` on the CG's earth-frame track), and the RMS and peak roll
    angle while the CG is on the course (0 <= X <= course length).

    Args:
        trajectory: a full-vehicle `Trajectory`.
        course: the `Course` (its path is the one the driver followed).
        vehicle_width: the body's width, m (default: the course's).
        vehicle_length: the body's length, m.
        reference_to_front: distance from the CG to the front of the body, m (default: the footprint's centre).
    """
    from hpsjax.manoeuvre import Course

    h = _full_history("course_metrics", trajectory, ("planar_position", "body_position"))
    if not isinstance(course, Course):
        raise TypeError(
            f"course = {short_repr(course)} is not an hpsjax.manoeuvre.Course: e.g. double_lane_change_course()"
        )
    x, y, yaw = h["planar_position"][..., 0, :], h["planar_position"][..., 1, :], h["planar_position"][..., 2, :]
    if is_concrete(x):
        _check_course_reached(np.asarray(x), course)
    result = course.evaluate(x, y, yaw, vehicle_width, vehicle_length, reference_to_front)
    roll = h["body_position"][..., 1, :]
    on_course = ((x >= 0.0) & (x <= course.course_length)).astype(roll.dtype)
    return {
        "cone_strikes": result.cone_strikes,
        "max_path_deviation": result.max_path_deviation,
        "max_lane_violation": result.max_lane_violation,
        "rms_roll_on_course": jnp.sqrt(jnp.sum(on_course * roll**2, axis=-1) / jnp.sum(on_course, axis=-1)),
        "peak_roll_on_course": jnp.max(on_course * jnp.abs(roll), axis=-1),
    }


def _check_course_reached(x: np.ndarray, course) -> None:
    """A run whose CG never comes onto the course (0 <= X <= its length) has no roll on it to average (NaN): a
    `ValueError`; one that ends before the course's end has struck only the cones it passed: a warning."""
    on = (x >= 0.0) & (x <= course.course_length)
    if not np.all(np.any(on, axis=-1)):
        raise ValueError(
            f"trajectory: the CG's X ranges over [{float(np.min(x)):.4g}, {float(np.max(x)):.4g}] m and never comes "
            f"onto the course, [0, {course.course_length:g}] m: nothing to measure (start the run before the course "
            "and drive it through)"
        )
    reached = float(np.min(np.max(x, axis=-1)))
    end = float(course.gates[-1].exit)
    last_step = float(np.max(np.abs(x[..., -1] - x[..., -2]))) if x.shape[-1] > 1 else 0.0
    if reached + last_step < end:  # a run that ends on the exit, to within its last step, has driven the course
        from hpsjax.simulation import SimulationWarning

        warnings.warn(
            f"course_metrics: the run ends with the CG at X = {reached:.4g} m, before the course's end at X = "
            f"{end:g} m: the metrics cover only the part driven (lengthen the run)",
            SimulationWarning,
            stacklevel=3,
        )


def _weighted_slope(x, y, weight):
    """Least-squares slope of y on x with weights (0 or 1: the samples used), differentiable."""
    total = jnp.sum(weight, axis=-1, keepdims=True)
    x_mean = jnp.sum(weight * x, axis=-1, keepdims=True) / total
    y_mean = jnp.sum(weight * y, axis=-1, keepdims=True) / total
    dx = x - x_mean
    return jnp.sum(weight * dx * (y - y_mean), axis=-1) / jnp.sum(weight * dx**2, axis=-1)


def circle_metrics(trajectory, circle, dt: float, *, lateral_acceleration_range=(0.0, jnp.inf), start_time=0.0):
    """ISO 4138 method 1 (constant radius, `hpsjax.manoeuvre.SteadyStateCircle`) read from a full-vehicle run.

    Over the samples with t >= `start_time` and the lateral acceleration a_y inside `lateral_acceleration_range`
    (m/s^2, taken on the inside of the turn), by least squares against a_y:

    - `steer_angle_gradient`: d delta/d a_y, rad/(m/s^2), the road-wheel angle's gradient (the steering-wheel
      angle's divided by the steering ratio): on a constant radius the understeer gradient of ISO 8855 if the
      vehicle were in a steady state;
    - `understeer_gradient`: d(delta - L/R_ss)/d a_y with the steady-state path radius R_ss = V/r (ISO 8855:
      speed over yaw velocity), rad/(m/s^2). While the speed rises the side slip angle beta changes, the yaw rate
      is V/R - beta' rather than V/R, and the steer angle gradient carries + L (dbeta/dt)/V's change with a_y
      (about -L (m_r/C_r) a_y' R/(2 V^3) for the bicycle model); this form does not;
    - `max_radius_deviation`: the largest |distance of the CG from the circle's centre - R| over those samples, m;
    - `lateral_acceleration_span`: (lowest, highest) a_y of the samples used, m/s^2.

    Args:
        trajectory: a full-vehicle `Trajectory` driven round `circle.path` with the speed history `circle`.
        circle: the `SteadyStateCircle`.
        dt: time step, s.
        lateral_acceleration_range: (lowest, highest) a_y used, m/s^2.
        start_time: samples before it (the entry into the circle) are left out, s.
    """
    from hpsjax.manoeuvre import SteadyStateCircle

    h = _full_history(
        "circle_metrics", trajectory, ("yaw_rate", "lateral_acceleration", "steering_angle", "planar_position")
    )
    if not isinstance(circle, SteadyStateCircle):
        raise TypeError(f"circle = {short_repr(circle)} is not an hpsjax.manoeuvre.SteadyStateCircle")
    if getattr(trajectory, "setup", None) is None:
        raise TypeError("circle_metrics: the trajectory has no setup (its vehicle's wheelbase): pass simulate's own")
    check_positive("dt", dt, "s", shape=())
    if is_concrete(lateral_acceleration_range):
        bounds = as_numbers("lateral_acceleration_range", lateral_acceleration_range, "m/s^2")
        if bounds.shape != (2,) or np.isnan(bounds).any() or not bounds[0] < bounds[1]:
            raise ValueError(
                f"lateral_acceleration_range = {short_repr(lateral_acceleration_range)} m/s^2 is outside the allowed "
                "range: (lowest, highest) with lowest < highest (either may be infinite)"
            )
    check_range("start_time", start_time, "s", lower=0.0, lower_inclusive=True, shape=())
    h = trajectory.history
    n = h["yaw_rate"].shape[-1]
    time = dt * jnp.arange(n)
    speed = circle.speed(time)
    ay = circle.turn * h["lateral_acceleration"]
    steer = circle.turn * h["steering_angle"]
    path_curvature = circle.turn * h["yaw_rate"] / speed  # 1/R_ss = r/V
    wheelbase = trajectory.setup.vehicle.wheelbase
    low, high = lateral_acceleration_range
    used = ((time >= start_time) & (ay >= low) & (ay <= high)).astype(ay.dtype)
    if is_concrete(used):
        fewest = int(np.min(np.sum(np.asarray(used), axis=-1)))
        if fewest < 2:  # a slope needs two samples: fewer give 0/0 (NaN) and an empty span
            raise ValueError(
                f"lateral_acceleration_range = ({float(low):g}, {float(high):g}) m/s^2 with start_time = "
                f"{float(start_time):g} s selects {fewest} sample(s) of the run (t <= {(n - 1) * float(dt):g} s, a_y "
                f"from {float(jnp.min(ay)):.4g} to {float(jnp.max(ay)):.4g} m/s^2): at least 2 are needed"
            )
    x, y = h["planar_position"][..., 0, :], h["planar_position"][..., 1, :]
    deviation = jnp.abs(jnp.hypot(x, y - circle.turn * circle.radius) - circle.radius)
    return {
        "steer_angle_gradient": _weighted_slope(ay, steer, used),
        "understeer_gradient": _weighted_slope(ay, steer - wheelbase * path_curvature, used),
        "max_radius_deviation": jnp.max(used * deviation, axis=-1),
        "lateral_acceleration_span": (
            jnp.min(jnp.where(used > 0, ay, jnp.inf), axis=-1),
            jnp.max(jnp.where(used > 0, ay, -jnp.inf), axis=-1),
        ),
    }


def defender_110() -> tuple[FullVehicle, Strut]:
    """A Land Rover Defender 110-class vehicle on 4S4 struts: (vehicle, strut) = (`FullVehicle()`, `Strut()`).

    One set of data (`hpsjax.vehicle.DEFENDER_110_DATA`) gives this preset, the roll plane's defaults (one axle:
    `hpsjax.vehicle.RollPlane()`, `hpsjax.design.defender_roll_plane()`) and the quarter car's (one corner:
    `hpsjax.vehicle.QuarterCar()`); docs/models/vehicles.md gives the source of each number:

    - wheelbase 2.794 m and track 1.486 m front and rear (Land Rover's Defender 110 specifications, docs/references.md),
      beam axles at both ends (radius arms and Panhard rod front, trailing links and A-frame rear), as modelled;
    - sprung mass 2,400 kg shared evenly by the axles, CG 0.85 m above the ground, roll centres 0.30 m, 80 kg
      unsprung per wheel, 235/85 R16 tyres of 275 kN/m (issue 11's review of a Defender 110; the gross vehicle mass,
      about 3,050 kg, less the unsprung masses leaves room for this and a payload);
    - inertias about the CG of a uniform box of the body's size (4.6 m x 1.79 m x 1.5 m): 1,090, 4,680, 4,870 kg m^2
      (assumption; dynamic index I_y/(m a b) = 0.999);
    - struts at the track (motion ratio 1); the default `Strut` (32 mm bore, 0.15 L + 0.25 L): each corner carries
      600 kg, as the quarter car, at 7.42 MPa static, inside the 6-10 MPa of Els (2006, ch. 2, after Els 1993);
    - the lateral tyre `hpsjax.tyre.default_tyre()` (a 235/85 R16, sources there).
    """
    return FullVehicle(), Strut()


#: Overall length of a Defender 110 station wagon, about 4.6 m (Land Rover specifications quote 4,599-4,639 mm
#: depending on the bumper), m: the footprint for cone strikes (`hpsjax.vehicle.DEFENDER_110_DATA.body_length`).
DEFENDER_LENGTH = DEFENDER_110_DATA.body_length  # m


#: Units of the metrics the full vehicle adds to `hpsjax.simulation.summary_metrics` (`summary_metrics`,
#: `course_metrics`).
METRIC_UNITS = {
    "wk_rms_seat_acceleration": "m/s^2",
    "rms_pitch_angle": "rad",
    "peak_pitch_angle": "rad",
    "peak_roll_rate": "rad/s",
    "peak_pitch_rate": "rad/s",
    "peak_lateral_acceleration": "m/s^2",
    "peak_yaw_rate": "rad/s",
    "peak_lateral_tyre_force": "N",
    "cone_strikes": "-",
    "max_path_deviation": "m",
    "max_lane_violation": "m",
    "rms_roll_on_course": "rad",
    "peak_roll_on_course": "rad",
}

#: Metrics reported per corner (FL, FR, RL, RR), each of shape (..., 4).
PER_CORNER_METRICS = ("max_compression", "max_extension", "min_tyre_force", "peak_gas_pressure", "peak_gas_temperature")


def per_corner_metrics(trajectory) -> dict:
    """Per-corner maxima of a full-vehicle trajectory, each of shape (..., 4) in the order FL, FR, RL, RR.

    Keys: `max_compression`, `max_extension` (m), `min_tyre_force` (N, vertical), `peak_gas_pressure` (Pa, over the
    two accumulators), `peak_gas_temperature` (K).
    """
    h = _full_history(
        "per_corner_metrics", trajectory, ("compression", "tyre_force", "gas_pressure", "gas_temperature")
    )
    comp = h["compression"]
    return {
        "max_compression": jnp.max(comp, axis=-1),
        "max_extension": jnp.max(-comp, axis=-1),
        "min_tyre_force": jnp.min(h["tyre_force"], axis=-1),
        "peak_gas_pressure": jnp.max(h["gas_pressure"], axis=(-2, -1)),
        "peak_gas_temperature": jnp.max(h["gas_temperature"], axis=(-2, -1)),
    }


def seat_acceleration(trajectory, seat_position):
    """Vertical acceleration at a seat at (x, y) from the CG (m; x forward, y left), from heave, roll and pitch:
    a = w' + y p' - x q' (small angles), m/s^2, shape (..., N)."""
    acc = _full_history("seat_acceleration", trajectory, ("body_acceleration",))["body_acceleration"]
    check_range("seat_position", seat_position, "m", shape=(2,))
    if np.shape(seat_position) != (2,):
        raise ValueError(
            f"seat_position = {short_repr(seat_position)} m has shape {np.shape(seat_position)}: expected (x, y)"
        )
    x, y = seat_position
    setup = getattr(trajectory, "setup", None)
    if setup is not None and is_concrete((seat_position, setup.vehicle.wheelbase, setup.vehicle.track_width)):
        # on the body: within a wheelbase of the CG (any overhang) and a track width of the centre line
        reach = float(np.max(setup.vehicle.wheelbase)), float(np.max(setup.vehicle.track_width))
        if abs(float(x)) > reach[0] or abs(float(y)) > reach[1]:
            raise ValueError(
                f"seat_position = ({float(x):g}, {float(y):g}) m is outside the allowed range: |x| <= wheelbase = "
                f"{reach[0]:g} m, |y| <= track_width = {reach[1]:g} m from the CG (a seat on the body)"
            )
    return acc[..., 0, :] + y * acc[..., 1, :] - x * acc[..., 2, :]


def summary_metrics(trajectory, dt: float, *, seat_position=(0.0, 0.0), window=None) -> dict:
    """The metrics of `hpsjax.simulation.summary_metrics` (maxima over the corners) plus the full vehicle's own.

    Added keys: `wk_rms_seat_acceleration` (ISO 2631-1 Wk RMS at `seat_position`, m/s^2), `rms_pitch_angle`,
    `peak_pitch_angle` (rad), `peak_roll_rate`, `peak_pitch_rate` (rad/s), `peak_lateral_acceleration` (m/s^2, at
    the CG), `peak_yaw_rate` (rad/s), `peak_lateral_tyre_force` (N). `window` = (start, end) in s restricts the roll
    metrics (`rms_roll_angle`, `peak_roll_angle`: the RMS roll on the course).
    """
    from hpsjax import metrics
    from hpsjax.simulation import summary_metrics as common

    h = _full_history("summary_metrics", trajectory, _SUMMARY_OUTPUTS)
    out = common(trajectory, dt, window=window)
    pitch = h["body_position"][..., 2, :]
    rates = h["body_velocity"]
    out.update(
        {
            "wk_rms_seat_acceleration": metrics.wk_weighted_rms(seat_acceleration(trajectory, seat_position), dt),
            "rms_pitch_angle": metrics.rms(pitch),
            "peak_pitch_angle": metrics.peak(pitch),
            "peak_roll_rate": metrics.peak(rates[..., 1, :]),
            "peak_pitch_rate": metrics.peak(rates[..., 2, :]),
            "peak_lateral_acceleration": metrics.peak(h["lateral_acceleration"]),
            "peak_yaw_rate": metrics.peak(h["yaw_rate"]),
            "peak_lateral_tyre_force": jnp.max(jnp.abs(h["lateral_tyre_force"]), axis=(-2, -1)),
        }
    )
    return out


__all__ = [
    "CORNERS",
    "DEFENDER_LENGTH",
    "METRIC_UNITS",
    "PER_CORNER_METRICS",
    "FullExcitation",
    "FullSetup",
    "FullVehicle",
    "FullVehicleState",
    "axle_setups",
    "check_axle_struts",
    "circle_metrics",
    "corner_struts",
    "course_metrics",
    "defender_110",
    "derivatives",
    "equalisation_time_constant",
    "forward_speed",
    "initial_state",
    "make_setup",
    "mechanical_energy",
    "passive_commands",
    "per_corner_metrics",
    "road_excitation",
    "seat_acceleration",
    "summary_metrics",
]
