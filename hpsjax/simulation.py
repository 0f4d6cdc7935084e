"""Time integration of a vehicle with 4S4 struts: a pure step function, fixed-step RK4 in `jax.lax.scan`.

The state is a small pytree (`VehicleState`). The excitation is sampled at half steps, t_k = k dt/2, because the
classical RK4 step evaluates the right-hand side at t, t + dt/2 and t + dt. Valve commands come from a controller
evaluated once per step (zero-order hold over the step) from the measurements at the step's start; they pass
through the strut's first-order valve lag.

Why RK4 without substeps: with the default parameters the fastest modes are the tyre/unsprung mode (about 11 Hz),
the end-stop contact (about 25 Hz with the unsprung mass) and the pressure equalisation through valve 3 (time
constant of order 10 ms); RK4 at dt = 0.5-1 ms resolves them with margin (omega dt < 0.2; RK4 is stable up to
2.8). The measurements of integrator order and agreement with SciPy's Radau are in tests/test_simulate.py.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import warnings
from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.flatten_util
import jax.numpy as jnp
import numpy as np

from hpsjax import full_vehicle, metrics
from hpsjax._checks import check_allocation, check_positive, check_range, check_window, is_concrete, short_repr
from hpsjax._fusion import computed_once
from hpsjax.full_vehicle import FullExcitation, FullSetup, FullVehicle
from hpsjax.gas import polytropic_spring_rate
from hpsjax.integrate import rk4_step
from hpsjax.strut import (
    Charge,
    Strut,
    charge,
    check_static_position,
    cylinder_pressure,
    end_stop_energy,
    end_stop_force,
    equivalent_damping,
)
from hpsjax.vehicle import GRAVITY, QuarterCar, RollPlane

Vehicle = QuarterCar | RollPlane | FullVehicle


class VehicleState(NamedTuple):
    """State of a vehicle with W struts (W = 1 quarter car, 2 roll plane), displacements from static rest.

    body_position: generalised body coordinates q (m; rad for roll), shape (B,).
    body_velocity: dq/dt, shape (B,).
    unsprung_position: unsprung vertical displacements, m, shape (W,).
    unsprung_velocity: m/s, shape (W,).
    gas_volume: accumulator gas volumes, m^3, shape (W, 2).
    gas_temperature: accumulator gas temperatures, K, shape (W, 2).
    valves: openings (bypass 1, bypass 2, valve 3), shape (W, 3).
    """

    body_position: jax.Array
    body_velocity: jax.Array
    unsprung_position: jax.Array
    unsprung_velocity: jax.Array
    gas_volume: jax.Array
    gas_temperature: jax.Array
    valves: jax.Array


class Excitation(NamedTuple):
    """Inputs sampled at half steps t_k = k dt/2, k = 0..2N (N steps).

    road_height: road height under each tyre, m, shape (W, 2N + 1).
    road_rate: its time derivative, m/s, shape (W, 2N + 1).
    lateral_acceleration: lateral acceleration of the vehicle, m/s^2 (positive to the left), shape (2N + 1,).
    """

    road_height: jax.Array
    road_rate: jax.Array
    lateral_acceleration: jax.Array

    @property
    def n_steps(self) -> int:
        return (self.road_height.shape[-1] - 1) // 2

    @classmethod
    def from_road(
        cls, road, speed: float, duration: float, dt: float, vehicle=None, *, lateral_acceleration=None
    ) -> Excitation:
        """The excitation of a drive over `road` at a constant `speed` (m/s) for `duration` (s), step `dt` (s).

        Args:
            road: a road profile (`hpsjax.road`), under every wheel, or a sequence of one profile per wheel
                track (left, right for the roll plane).
            speed: forward speed, m/s.
            duration: s; the run has N = round(duration/dt) steps.
            dt: time step, s.
            vehicle: the vehicle (its number of wheel tracks, `n_struts`); default one track.
            lateral_acceleration: a `hpsjax.manoeuvre.DoubleLaneChange` (sampled at the half steps), an array of
                shape (2N + 1,), m/s^2, or `None` (straight driving).
        """
        from hpsjax.manoeuvre import DoubleLaneChange, sample_lateral_acceleration
        from hpsjax.road import sample_road

        check_positive("speed", speed, "m/s")
        check_positive("duration", duration, "s")
        check_positive("dt", dt, "s")
        steps = duration / dt
        # the excitation's three arrays of 2N + 1 half-step samples per track, and about as much while sampling
        check_allocation(
            f"duration = {duration:g} s at dt = {dt:g} s ({steps:.3g} steps)",
            2 * 8.0 * 3 * (2 * steps + 1) * (1 if vehicle is None else vehicle.n_struts),
            "shorten the run or raise dt",
        )
        n = int(round(steps))
        if n < 1:
            raise ValueError(f"duration = {duration:g} s is shorter than one time step dt = {dt:g} s")
        tracks = 1 if vehicle is None else vehicle.n_struts
        roads = list(road) if isinstance(road, (list, tuple)) else [road] * tracks
        if len(roads) != tracks:
            raise ValueError(f"road: {len(roads)} wheel track(s) given, the vehicle has {tracks}")
        for r in roads:
            if not callable(getattr(r, "height", None)):
                raise TypeError(f"road = {short_repr(r)} is not a road profile: expected one of hpsjax.road's")
        samples = [sample_road(r, speed, dt, n) for r in roads]
        height = jnp.stack([jnp.asarray(z) for z, _ in samples])
        rate = jnp.stack([jnp.asarray(zr) for _, zr in samples])
        if lateral_acceleration is None:
            ay = jnp.zeros(2 * n + 1)
        elif isinstance(lateral_acceleration, DoubleLaneChange):
            ay = jnp.asarray(sample_lateral_acceleration(lateral_acceleration, dt, n))
        else:
            ay = jnp.asarray(lateral_acceleration, dtype=float)
            if ay.shape != (2 * n + 1,):
                raise ValueError(
                    f"lateral_acceleration has shape {ay.shape}, expected ({2 * n + 1},) (2N + 1 "
                    f"half-step samples for N = {n} steps)"
                )
        return cls(height, rate, ay)


class Measurements(NamedTuple):
    """What a vehicle's sensors give the controller at the start of each step.

    time: s. vertical_acceleration: body heave acceleration, m/s^2. lateral_acceleration: m/s^2.
    roll_rate: rad/s (0 for the quarter car). travel: strut compressions, m, shape (W,).
    travel_velocity: m/s, shape (W,).
    steering_angle: the front wheels' road-wheel angle, rad (positive left; the full vehicle's open-loop steer plus
    the driver's), or `None` for the models without steering.
    gas_pressure: the gas pressures of accumulators 1 and 2 at each strut, Pa, shape (W, 2) (pressure transducers),
    or `None`.
    """

    time: jax.Array
    vertical_acceleration: jax.Array
    lateral_acceleration: jax.Array
    roll_rate: jax.Array
    travel: jax.Array
    travel_velocity: jax.Array
    steering_angle: jax.Array | None = None
    gas_pressure: jax.Array | None = None


Controller = Callable[[Measurements, Any, Any], tuple[jax.Array, Any]]


def passive_controller(measurements: Measurements, state: Any, valve_commands: jax.Array):
    """The passive suspension: constant valve commands (`Strut.valve_commands`), no controller state."""
    return jnp.broadcast_to(valve_commands, measurements.travel.shape + (3,)), state


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Setup:
    """Everything the right-hand side needs that does not change in time (derived once per simulation)."""

    vehicle: Vehicle
    strut: Strut
    charge: Charge
    static_tyre_force: jax.Array  # N, shape (W,)


def make_setup(vehicle: Vehicle, strut: Strut, excitation=None) -> Setup | FullSetup:
    if isinstance(vehicle, FullVehicle):
        return full_vehicle.make_setup(vehicle, strut, excitation)
    nominal = vehicle.sprung_mass if vehicle.nominal_sprung_mass is None else vehicle.nominal_sprung_mass
    loads = vehicle.strut_load(vehicle.sprung_mass)
    nominal_loads = vehicle.strut_load(nominal)
    # one strut design for all corners: the charge is a function of the load, evaluated per strut
    ch = jax.vmap(lambda nominal_load, load: charge(strut, nominal_load, load))(nominal_loads, loads)
    # the struts' static loads reach the tyres through the motion ratios (G^T F)
    tyre = vehicle.wheel_motion_ratio().T @ loads + vehicle.unsprung_mass * GRAVITY
    return Setup(vehicle=vehicle, strut=strut, charge=ch, static_tyre_force=tyre)


def initial_state(setup: Setup, valves: jax.Array | None = None) -> VehicleState:
    """Static equilibrium at the actual load: zero displacements, gas at ambient temperature."""
    if isinstance(setup, FullSetup):
        return full_vehicle.initial_state(setup, valves)
    v, s = setup.vehicle, setup.strut
    w = v.n_struts
    b = v.body_mass().shape[0]
    valves = jnp.broadcast_to(s.valve_commands() if valves is None else valves, (w, 3))
    return VehicleState(
        body_position=jnp.zeros(b),
        body_velocity=jnp.zeros(b),
        unsprung_position=jnp.zeros(w),
        unsprung_velocity=jnp.zeros(w),
        gas_volume=setup.charge.static_volumes,
        gas_temperature=jnp.full((w, 2), s.gas.ambient_temperature, dtype=float),
        valves=valves.astype(float),
    )


def derivatives(setup: Setup, y: VehicleState, road_height, road_rate, lateral_acceleration, commands):
    """The right-hand side dy/dt and the instantaneous outputs (forces, pressures, accelerations)."""
    if isinstance(setup, FullSetup):
        return full_vehicle.derivatives(setup, y, road_height, road_rate, lateral_acceleration, commands)
    v, s, ch = setup.vehicle, setup.strut, setup.charge
    jac = v.strut_jacobian()
    ratio = v.wheel_motion_ratio()
    body_mass = v.body_mass()
    body_at_strut = jac @ y.body_position
    body_rate_at_strut = jac @ y.body_velocity
    compression = ratio @ y.unsprung_position - body_at_strut
    compression_rate = ratio @ y.unsprung_velocity - body_rate_at_strut

    mass = ch.gas_mass
    single = s.single_accumulator
    if single:
        # static one-accumulator topology: accumulator 2 is isolated at its static charge, only accumulator 1's
        # gas is evaluated
        m1, v1, t1 = mass[..., 0], y.gas_volume[..., 0], y.gas_temperature[..., 0]
        p1, heating1 = s.gas.pressure_and_heating(m1, v1, t1)
        gas_pressure = jnp.stack([p1, jnp.broadcast_to(ch.static_pressure, p1.shape).astype(p1.dtype)], axis=-1)
    else:
        gas_pressure, heating = s.gas.pressure_and_heating(mass, y.gas_volume, y.gas_temperature)
    pc, flows = cylinder_pressure(s, y.valves, gas_pressure, s.piston_area * compression_rate)
    end_stop = end_stop_force(s, compression + ch.static_offset)
    # the strut and tyre forces enter several equations (and RK4's stage sums): computed once, not inside each
    # consumer kernel (hpsjax._fusion; 1.5-1.7 x faster forward runs, docs/PERFORMANCE_NOTES.md)
    strut_force = computed_once((pc - s.atmospheric_pressure) * s.piston_area + end_stop, body_mass[0])

    deflection = setup.static_tyre_force / v.tyre_stiffness + road_height - y.unsprung_position
    tyre_force = computed_once(
        jnp.maximum(v.tyre_stiffness * deflection + v.tyre_damping * (road_rate - y.unsprung_velocity), 0.0),
        body_mass[0],
    )

    # divisions by parameters are multiplications by their (loop-invariant) reciprocals
    gravity = jnp.zeros_like(body_mass).at[0].set(body_mass[0] * GRAVITY)
    body_acc = (jac.T @ strut_force + v.external_load(y.body_position, lateral_acceleration) - gravity) * (
        1.0 / body_mass
    )
    wheel_load = v.wheel_load(lateral_acceleration)
    unsprung_acc = (tyre_force - ratio.T @ strut_force + wheel_load) * (1.0 / v.unsprung_mass) - GRAVITY

    volume_rate = -flows
    if single:
        t_rate1 = s.accumulator_gas(0).heating_rate(t1) + heating1 * volume_rate[..., 0]
        temperature_rate = jnp.stack([t_rate1, jnp.zeros_like(t_rate1)], axis=-1)
    else:
        temperature_rate = s.accumulator_gas().heating_rate(y.gas_temperature) + heating * volume_rate
    valve_rate = (commands - y.valves) * (1.0 / s.valve_time_constant)

    dy = VehicleState(
        y.body_velocity, body_acc, y.unsprung_velocity, unsprung_acc, volume_rate, temperature_rate, valve_rate
    )
    hydraulic_loss = jnp.sum(flows * (pc[..., None] - gas_pressure), axis=-1)
    tyre_loss = jnp.where(tyre_force > 0, v.tyre_damping * (road_rate - y.unsprung_velocity) ** 2, 0.0)
    outputs = {
        "body_acceleration": body_acc,
        "compression": compression,
        "compression_rate": compression_rate,
        "strut_force": strut_force,
        "end_stop_force": end_stop,
        "cylinder_pressure": pc,
        "gas_pressure": gas_pressure,
        "gas_temperature": y.gas_temperature,
        "gas_volume": y.gas_volume,
        "tyre_force": tyre_force,
        "valves": y.valves,
        "body_position": y.body_position,
        # power terms for the energy balance, W
        "road_power": jnp.sum(tyre_force * road_rate),
        # work of the manoeuvre's inertial load (the external load less its gravity part, which has a potential)
        "manoeuvre_power": jnp.dot(
            v.external_load(y.body_position, lateral_acceleration) - v.external_load(y.body_position, 0.0),
            y.body_velocity,
        )
        + jnp.dot(wheel_load, y.unsprung_velocity),
        "dissipated_power": jnp.sum(hydraulic_loss + tyre_loss),
        "heat_to_gas": jnp.sum(
            s.accumulator_gas(0).heat_flow(m1, v1, t1)
            if single
            else s.accumulator_gas().heat_flow(mass, y.gas_volume, y.gas_temperature)
        ),
    }
    return dy, outputs


def mechanical_energy(setup: Setup, y: VehicleState, road_height):
    """Kinetic + gravitational + tyre + end-stop energy + gas stored energy + p_atm V (the rod-side atmosphere
    does work p_atm dV), J. With `derivatives`' power terms:
    dE/dt = road_power + manoeuvre_power - dissipated_power + heat_to_gas."""
    if isinstance(setup, FullSetup):
        return full_vehicle.mechanical_energy(setup, y, road_height)
    v, s, ch = setup.vehicle, setup.strut, setup.charge
    body_mass = v.body_mass()
    kinetic = 0.5 * jnp.sum(body_mass * y.body_velocity**2) + 0.5 * v.unsprung_mass * jnp.sum(y.unsprung_velocity**2)
    gravity = body_mass[0] * GRAVITY * y.body_position[0] + v.unsprung_mass * GRAVITY * jnp.sum(y.unsprung_position)
    deflection = setup.static_tyre_force / v.tyre_stiffness + road_height - y.unsprung_position
    tyre = 0.5 * v.tyre_stiffness * jnp.sum(jnp.maximum(deflection, 0.0) ** 2)
    compression = v.wheel_motion_ratio() @ y.unsprung_position - v.strut_jacobian() @ y.body_position
    stops = jnp.sum(end_stop_energy(s, compression + ch.static_offset))
    gas = jnp.sum(s.gas.stored_energy(ch.gas_mass, y.gas_volume, y.gas_temperature))
    gravity = gravity + v.external_potential(y.body_position)
    return kinetic + gravity + tyre + stops + gas + s.atmospheric_pressure * jnp.sum(y.gas_volume)


def equalisation_time_constant(setup: Setup, valves=None):
    """Time constant of the pressure equalisation between the two accumulators at the static state, s.

    With valve 3 open, accumulators 1 and 2 exchange oil through branch 1 and branch 2 in series: an RC mode with
    tau = (R_1 + R_2) C_1 C_2/(C_1 + C_2), C_i = V_i/(n p_s) the gas compliance (n = 1.4, nearly adiabatic) and
    R_i = 1/G_i the branch resistances. It is the stiffest mode of the strut; RK4 is stable for dt < 2.78 tau.
    `inf` with valve 3 closed or with the one-accumulator topology (`Strut.accumulators = 1`). `valves` (W, 3)
    defaults to fully open valves (the worst case a controller can set).
    """
    from hpsjax.strut import branch_conductances, series_conductance

    if isinstance(setup, FullSetup):
        return full_vehicle.equalisation_time_constant(setup, valves)
    s, ch = setup.strut, setup.charge
    valves = jnp.ones((setup.vehicle.n_struts, 3)) if valves is None else valves
    g1, g2d, g3 = branch_conductances(s, valves)
    g2 = series_conductance(g3, g2d)
    compliance = ch.static_volumes / (1.4 * ch.static_pressure[:, None])
    c_series = compliance[:, 0] * compliance[:, 1] / (compliance[:, 0] + compliance[:, 1])
    resistance = 1.0 / g1 + jnp.where(g2 > 0, 1.0 / jnp.where(g2 > 0, g2, 1.0), jnp.inf)
    return jnp.min(resistance * c_series)


# RK4's stability interval on the negative real axis is [-2.785, 0]; the pressure rises in compression and
# shortens tau, so refuse time steps beyond 2 tau at the static state.
_STABILITY_FACTOR = 2.0


# RK4's stability limits: |lambda dt| <= 2.785 on the negative real axis, <= 2 sqrt(2) = 2.83 on the imaginary axis.
_RK4_REAL_LIMIT = 2.785
_ADIABATIC_EXPONENT = 1.4  # the gas spring's stiffness n p A^2/V, nearly adiabatic in a fast mode
#: valve openings outside [0, 1] by more than this are a fault (`first_fault`): a valve is closed (0) or open (1)
VALVE_TOLERANCE = 1e-6

#: the fast modes whose time-step limits `time_step_limits` gives, and what each is, for the messages
FAST_MODES = {
    "pressure equalisation": "the pressure equalisation between the accumulators (valve 3 and the damper branches)",
    "thermal": "the gas-to-wall heat transfer of the -ee gas models",
    "wheel hop": "the wheel-hop mode (tyre, end stop and gas stiffness on the unsprung mass)",
    "wheel damping": "the wheel-hop damping mode (the strut's and the tyre's damping on the unsprung mass)",
    "valve lag": "the valves' first-order lag (valve_time_constant)",
}


def _wheel_hop_stiffness(setup: Setup):
    """k_t + k_stop + n p A^2/V_1 (the stiffest gas spring, accumulator 1 alone), N/m (traceable)."""
    strut, vehicle, ch = setup.strut, setup.vehicle, setup.charge
    gas_stiffness = jnp.max(
        polytropic_spring_rate(
            _ADIABATIC_EXPONENT, ch.static_pressure, ch.static_volumes[..., 0], jnp.asarray(strut.piston_area)
        )
    )
    stop = jnp.max(jnp.asarray(strut.bump_stop_stiffness))
    return jnp.max(jnp.asarray(vehicle.tyre_stiffness)) + stop + gas_stiffness


def _strut_damping(setup: Setup, controlled: bool):
    """The largest linear damping of one strut at the piston, N s/m (traceable): A^2/(G_1 + G_2) at the passive
    valve openings, or with every valve closed (the most a controller can set: only damper 1 passes the flow);
    the `orifice` law's incremental damping reaches twice its coefficient at high flows (the bleed path alone)."""
    s = setup.strut
    if s.damper_law == "orifice":
        s = s.replace(damper_coefficients=2.0 * jnp.asarray(s.damper_coefficients, dtype=float))
    return equivalent_damping(s, jnp.zeros(3) if controlled else s.valve_commands())


def _wheel_damping_rate(setup: Setup, controlled: bool):
    """The fastest decay rate of the vehicle's damping alone, 1/s (traceable): the largest eigenvalue of
    M^-1 C with C the strut damping (`_strut_damping`, through the strut and wheel motion ratios) and the tyre
    damping, M the body and unsprung masses. With the body much heavier than the wheel it is about
    (r^2 c + c_t)/m_u, the wheel-hop mode in its overdamped limit (its eigenvalue -c/m on the real axis)."""
    v = setup.vehicle
    c = _strut_damping(setup, controlled)
    jac, ratio = v.strut_jacobian(), v.wheel_motion_ratio()
    w = ratio.shape[0]
    c_tyre = jnp.broadcast_to(jnp.asarray(v.tyre_damping, dtype=float), (w,))
    damping = jnp.block(
        [[c * jac.T @ jac, -c * jac.T @ ratio], [-c * ratio.T @ jac, c * ratio.T @ ratio + jnp.diag(c_tyre)]]
    )
    mass = jnp.concatenate([v.body_mass(), jnp.broadcast_to(jnp.asarray(v.unsprung_mass, dtype=float), (w,))])
    scale = 1.0 / jnp.sqrt(mass)
    return jnp.max(jnp.linalg.eigvalsh(scale[:, None] * damping * scale[None, :]))


def _mode_limits(setup: Setup, controlled: bool) -> dict:
    """The largest stable dt of each fast mode of one axle's struts but the pressure equalisation, s (traceable).

    - thermal mode of the `-ee` gas models: dT/dt = (T_a - T)/tau, eigenvalue -1/tau: dt <= 2.785 tau;
    - wheel hop with the end stop engaged: omega^2 = (k_t + k_stop + n p A^2/V_1)/m_u, refused beyond omega dt = 2
      (the imaginary-axis limit is 2.83; the gas stiffens in compression, as in the equalisation check);
    - wheel damping: the real eigenvalue -lambda of the damping on the unsprung mass (`_wheel_damping_rate`):
      dt <= 2.785/lambda;
    - valve lag, only when a controller moves the valves (the passive strut's openings are constant): dv/dt =
      (command - v)/tau_v: dt <= 2.785 tau_v.
    """
    strut, vehicle = setup.strut, setup.vehicle
    limits = {}
    if strut.gas.has_energy_equation:
        limits["thermal"] = _RK4_REAL_LIMIT * jnp.min(jnp.asarray(strut.gas.thermal_time_constant))
    omega = jnp.sqrt(_wheel_hop_stiffness(setup) / jnp.min(jnp.asarray(vehicle.unsprung_mass)))
    limits["wheel hop"] = _STABILITY_FACTOR / omega
    limits["wheel damping"] = _RK4_REAL_LIMIT / _wheel_damping_rate(setup, controlled)
    if controlled:
        limits["valve lag"] = _RK4_REAL_LIMIT * jnp.asarray(strut.valve_time_constant, dtype=float)
    return limits


def time_step_limits(vehicle: Vehicle, strut: Strut, *, controlled: bool = False) -> dict:
    """The largest time step RK4 is stable at for each fast mode of a vehicle and strut, s (`FAST_MODES`' keys).

    The limits `simulate` checks before it compiles, at the static state of the vehicle's actual load: the
    pressure equalisation (dt <= 2 tau_eq, with the passive valve openings, or every valve open when
    `controlled`), the thermal mode of the `-ee` models, the wheel hop, the wheel-hop damping and, when
    `controlled` (a controller moves the valves), the valve lag. Traceable: vmap it over loads (the design
    layer's `load_warnings` does, for the Monte Carlo loads that `simulate` never sees concretely).
    """
    setup = make_setup(vehicle, strut)
    full = isinstance(setup, FullSetup)
    commands = full_vehicle.passive_commands(setup) if full else strut.valve_commands()
    worst_valves = None if controlled else jnp.broadcast_to(commands, (vehicle.n_struts, 3))
    limits = {"pressure equalisation": _STABILITY_FACTOR * equalisation_time_constant(setup, worst_valves)}
    for axle in full_vehicle.axle_setups(setup) if full else (setup,):
        for name, limit in _mode_limits(axle, controlled).items():
            limits[name] = limit if name not in limits else jnp.minimum(limits[name], limit)
    return limits


def _check_fast_modes(setup: Setup, dt: float, controlled: bool = False) -> None:
    """Refuse a time step beyond RK4's stability limit of the thermal mode, the unsprung (wheel hop) mode, the
    wheel-hop damping or (`controlled`: a controller moves the valves) the valve lag (`_mode_limits`)."""
    strut, vehicle = setup.strut, setup.vehicle
    limits = {name: float(limit) for name, limit in _mode_limits(setup, controlled).items()}
    # NaN-safe comparisons: an overflowing limit is refused
    if "thermal" in limits and not dt <= limits["thermal"]:
        tau = float(np.min(strut.gas.thermal_time_constant))
        raise ValueError(
            f"dt = {dt:g} s is outside the allowed range (0, {_RK4_REAL_LIMIT * tau:.3g}] s: the gas-to-wall "
            f"heat transfer has a thermal_time_constant of {tau:.3g} s, and RK4 is unstable beyond "
            f"{_RK4_REAL_LIMIT} times that. Reduce dt, or raise thermal_time_constant"
        )
    if not dt <= limits["wheel hop"]:
        stiffness = float(_wheel_hop_stiffness(setup))
        omega = _STABILITY_FACTOR / limits["wheel hop"]
        raise ValueError(
            f"dt = {dt:g} s is outside the allowed range (0, {limits['wheel hop']:.3g}] s: the wheel-hop "
            f"mode (tyre, end stop and gas stiffness {stiffness:.3g} N/m on the unsprung mass "
            f"{float(np.min(vehicle.unsprung_mass)):g} kg) has omega = {omega:.4g} rad/s, and RK4 is unstable beyond "
            f"omega dt = 2.8. Reduce dt"
        )
    if not dt <= limits["wheel damping"]:
        c = float(_strut_damping(setup, controlled))
        rate = _RK4_REAL_LIMIT / limits["wheel damping"]
        setting = "with every valve closed (the most a controller can set)" if controlled else "at its valve setting"
        raise ValueError(
            f"dt = {dt:g} s is outside the allowed range (0, {limits['wheel damping']:.3g}] s: the wheel-hop "
            f"damping mode (the strut's damping of {c:.4g} N s/m {setting} and the tyre damping of "
            f"{float(np.max(vehicle.tyre_damping)):g} N s/m on the unsprung mass "
            f"{float(np.min(vehicle.unsprung_mass)):g} kg) decays at a rate lambda = {rate:.4g} 1/s, and RK4 is "
            f"unstable beyond lambda dt = {_RK4_REAL_LIMIT}. Reduce dt, or lower the damper coefficients"
        )
    if "valve lag" in limits and not dt <= limits["valve lag"]:
        tau = float(strut.valve_time_constant)
        raise ValueError(
            f"dt = {dt:g} s is outside the allowed range (0, {limits['valve lag']:.3g}] s: the valves' first-order "
            f"lag has a valve_time_constant of {tau:.3g} s, and with a controller moving the valves RK4 is "
            f"unstable beyond {_RK4_REAL_LIMIT} times that. Reduce dt, or raise valve_time_constant"
        )


class _StateLayout:
    """The integrated state, and the way back to a `VehicleState`: a tuple of per-load scalars, or one flat vector.

    Each scalar is one element of one `VehicleState` leaf. States whose derivative is exactly zero are frozen at
    their initial value and left out: the valve openings of the passive strut (its commands equal the initial
    openings) and accumulator 2 of the one-accumulator topology.

    - Tuple (`flat=False`, the quarter car and the roll plane, 6-12 scalars): under `vmap` each scalar is one
      contiguous (batch,) array, so every RK4 stage sum and every right-hand-side operation is a vector loop over
      the batch (measured faster than a flat (batch, n) state: docs/PERFORMANCE_NOTES.md).
    - Flat (`flat=True`, the full vehicle, 48 scalars): one (n,) vector. Rebuilding the (4,), (4, 2) and (4, 3)
      leaves from 48 separate scalars at every stage was 15 % of the full vehicle's kernel time (a concatenation
      per stage) and doubled its compile time; measured alternately in one process (64 loads x 2,000 steps, one
      device): forward CPU time 0.33 against 0.39-0.40 s, forward compile 4.9 against 10.3 s, `jit(grad)`
      compile 32 s against 103 s, results equal to 4e-15 (docs/performance.md).
    """

    def __init__(self, y0: VehicleState, frozen: VehicleState, flat: bool = False):
        fields = type(y0)._fields  # VehicleState or FullVehicleState
        self.dynamic = [
            (name, i) for name, mask in zip(fields, frozen) for i in range(int(np.size(mask))) if not np.ravel(mask)[i]
        ]
        self.slot = {key: j for j, key in enumerate(self.dynamic)}
        self._y0_flat, self._unravel = jax.flatten_util.ravel_pytree(y0)
        self._keys = [(name, i) for name, leaf in zip(fields, y0) for i in range(int(np.size(leaf)))]
        self.flat = flat
        self._y0 = y0
        # the flat layout's pieces: per leaf, runs of consecutive elements that are either all integrated (a slice
        # of the flat state) or all frozen. Slices and concatenations fuse with their neighbours; index arrays
        # (gathers) did not, and cost 17 % of the full vehicle's step at 1024 loads (docs/PERFORMANCE_NOTES.md)
        self._runs = {
            name: _runs([self.slot.get((name, i)) for i in range(int(np.size(leaf)))]) for name, leaf in zip(fields, y0)
        }

    def pack(self, y: VehicleState) -> tuple | jax.Array:
        if self.flat:
            pieces = [
                jnp.ravel(jnp.asarray(leaf, dtype=float))[start:stop]
                for name, leaf in zip(type(y)._fields, y)
                for start, stop, slot in self._runs[name]
                if slot is not None
            ]
            return jnp.concatenate(pieces)
        return tuple(jnp.ravel(getattr(y, name))[i] for name, i in self.dynamic)

    def unpack(self, state: tuple | jax.Array) -> VehicleState:
        if self.flat:
            leaves = []
            for name, leaf0 in zip(type(self._y0)._fields, self._y0):
                flat0 = jnp.ravel(jnp.asarray(leaf0, dtype=float))
                pieces = [
                    flat0[start:stop] if slot is None else state[slot : slot + stop - start]
                    for start, stop, slot in self._runs[name]
                ]
                leaf = pieces[0] if len(pieces) == 1 else jnp.concatenate(pieces)
                leaves.append(leaf.reshape(np.shape(leaf0)))
            return type(self._y0)(*leaves)
        scalars = state
        # one stack of all elements and `ravel_pytree`'s unravel: measured faster than stacking leaf by leaf (XLA
        # simplifies the slices of the stack; leaf-wise stacks leave more copies in the JVP)
        return self._unravel(
            jnp.stack(
                [scalars[self.slot[key]] if key in self.slot else self._y0_flat[j] for j, key in enumerate(self._keys)]
            )
        )


def _runs(slots: list) -> list[tuple[int, int, int | None]]:
    """(start, stop, first slot) of each run of a leaf's elements that are consecutive in the flat state, or
    (start, stop, None) of a run of frozen elements."""
    runs = []
    for i, slot in enumerate(slots):
        if runs:
            start, stop, first = runs[-1]
            if (slot is None and first is None) or (
                slot is not None and first is not None and slot == first + (stop - start)
            ):
                runs[-1] = (start, i + 1, first)
                continue
        runs.append((i, i + 1, slot))
    return runs


def _frozen_states(y0: VehicleState, strut: Strut, passive: bool) -> VehicleState:
    frozen = jax.tree_util.tree_map(lambda leaf: np.zeros(leaf.shape, bool), y0)
    if passive:
        frozen = frozen._replace(valves=np.ones(y0.valves.shape, bool))
    if strut.single_accumulator:
        second = np.zeros(y0.gas_volume.shape, bool)
        second[..., 1] = True
        frozen = frozen._replace(gas_volume=second, gas_temperature=second)
    return frozen


def saturate_commands(commands):
    """Valve commands saturated to [0, 1] (a valve is between closed, 0, and fully open, 1), as a real valve
    saturates a command beyond its travel. Inside [0, 1] the commands are returned unchanged, and the derivative
    is 1 there, at exactly 0 and 1 included (common settings and design variables); 0 outside."""
    return jnp.where(commands < 0.0, 0.0, jnp.where(commands > 1.0, 1.0, commands))


def _step_inputs(excitation: Excitation):
    """The inputs at the start, middle and end of every step, each of shape (N, ...): scanned over as `xs`, so
    each step reads them once (the scan's slice) instead of indexing the half-step arrays per stage."""
    n = excitation.n_steps

    def at(samples, offset):
        return jnp.moveaxis(jax.lax.slice_in_dim(samples, offset, offset + 2 * n - 1, stride=2, axis=-1), -1, 0)

    # the half-step-sampled inputs are the first three fields (the full vehicle's third is the steering angle)
    fields = tuple(excitation[:3])
    return tuple(tuple(at(f, offset) for f in fields) for offset in (0, 1, 2))


def _simulate(
    vehicle, strut, excitation, dt, controller, controller_params, controller_state, outputs, checkpoint=False
):
    setup = make_setup(vehicle, strut, excitation)
    y0 = initial_state(setup)
    frozen = _frozen_states(y0, strut, controller is passive_controller)
    layout = _StateLayout(y0, frozen, flat=isinstance(setup, FullSetup))

    def step(carry, xs):
        y_t, c_state = carry
        n_index, (start, middle, end) = xs
        y = layout.unpack(y_t)
        dy1, out = derivatives(setup, y, *start, y.valves)
        roll_rate = y.body_velocity[1] if y.body_velocity.shape[0] > 1 else jnp.zeros(())
        meas = Measurements(
            time=n_index * dt,
            vertical_acceleration=dy1.body_velocity[0],
            lateral_acceleration=out.get("lateral_acceleration", start[2]),
            roll_rate=roll_rate,
            travel=out["compression"],
            travel_velocity=out["compression_rate"],
            steering_angle=out.get("steering_angle"),
            gas_pressure=out["gas_pressure"],
        )
        requested, c_state = controller(meas, c_state, controller_params)
        commands = requested if controller is passive_controller else saturate_commands(requested)
        k1 = layout.pack(dy1._replace(valves=(commands - y.valves) * (1.0 / strut.valve_time_constant)))

        # jitted: the three stages share one trace of the right-hand side (XLA inlines the calls), which cuts the
        # full vehicle's tracing time
        @jax.jit
        def rhs(y_stage, inputs):
            return layout.pack(derivatives(setup, layout.unpack(y_stage), *inputs, commands)[0])

        y_next = rk4_step(rhs, y_t, dt, start, middle, end, k1=k1)
        saved = {name: out[name] for name in outputs} if outputs is not None else out
        saved["commands"] = requested  # the controller's own commands (`simulate` warns when they leave [0, 1])
        return (y_next, c_state), saved

    n = excitation.n_steps
    xs = (jnp.arange(n), _step_inputs(excitation))
    (y_end, _), history = checkpointed_scan(step, (layout.pack(y0), controller_state), xs, n, checkpoint)
    history = {k: jnp.moveaxis(v, 0, -1) for k, v in history.items()}
    return Trajectory(history=history, final_state=layout.unpack(y_end), setup=setup)


def segment_length(checkpoint: bool | str | int, n_steps: int) -> int | None:
    """Steps per checkpointed segment of `simulate(..., checkpoint=...)`; `None` stores every step's residuals.

    `False` -> None; `True` or "segments" -> ceil(sqrt(N)); "steps" -> 1; an int k >= 1 -> min(k, N).
    """
    if checkpoint is False or checkpoint is None:
        return None
    if checkpoint is True or checkpoint == "segments":
        return max(1, math.isqrt(n_steps - 1) + 1) if n_steps > 1 else 1
    if checkpoint == "steps":
        return 1
    if isinstance(checkpoint, (int, np.integer)) and not isinstance(checkpoint, bool) and checkpoint >= 1:
        return min(int(checkpoint), n_steps)
    raise ValueError(
        f"checkpoint = {checkpoint!r} is not one of False, True, 'segments', 'steps' or an integer "
        f"number of steps per segment >= 1"
    )


def checkpointed_scan(step: Callable, carry: Any, xs: Any, n_steps: int, checkpoint: bool | str | int = False):
    """`jax.lax.scan(step, carry, xs)` over `n_steps` steps, with a checkpointing schedule for reverse mode.

    The forward values are those of the plain scan (the same steps in the same order). What changes is what
    reverse-mode differentiation stores and recomputes (k = `segment_length(checkpoint, n_steps)`):
    - k = None (`checkpoint=False`): every residual of every step, O(N R) memory (R residuals per step);
    - k = 1 ("steps"): one carry per step; each step is recomputed in the backward pass (`jax.checkpoint` on
      the scan body);
    - k > 1 (`True`: k = ceil(sqrt(N))): two levels. An outer scan over N/k segments stores one carry per
      segment; in the backward pass each segment is rerun once to store its k carries, then walked backwards
      step by step with the step recomputed, as for "steps". Memory O(N/k + k) carries (about 2 sqrt(N)), at
      the cost of one extra forward pass (Griewank & Walther, *Evaluating Derivatives*, 2nd ed., 2008, ch. 12).
      A remainder of N mod k steps is one more, shorter segment.
    Storing the residuals of a whole segment and differentiating it without per-step recomputation was measured
    slower than both (docs/performance.md): the step's residuals are many and cheap to recompute.

    `prevent_cse=False`: inside a scan the rematerialised step cannot be merged with the forward one, so
    `jax.checkpoint`'s optimisation barriers are not needed (JAX's documentation of `jax.checkpoint`).
    """
    k = segment_length(checkpoint, n_steps)
    if k is None:
        return jax.lax.scan(step, carry, xs)
    remat_step = jax.checkpoint(step, prevent_cse=False)
    if k == 1:
        return jax.lax.scan(remat_step, carry, xs)

    @functools.partial(jax.checkpoint, prevent_cse=False)
    def segment(c, segment_xs):
        return jax.lax.scan(remat_step, c, segment_xs)

    full = n_steps // k
    head = jax.tree_util.tree_map(lambda x: x[: full * k].reshape((full, k) + x.shape[1:]), xs)
    carry, history = jax.lax.scan(segment, carry, head)
    history = jax.tree_util.tree_map(lambda h: h.reshape((full * k,) + h.shape[2:]), history)
    if full * k < n_steps:
        tail = jax.tree_util.tree_map(lambda x: x[full * k :], xs)
        carry, rest = segment(carry, tail)
        history = jax.tree_util.tree_map(lambda h, r: jnp.concatenate([h, r]), history, rest)
    return carry, history


class Trajectory(NamedTuple):
    """Result of `simulate`: outputs sampled at the start of each step, t = 0, dt, ..., (N - 1) dt.

    history: dict of arrays with time as the last axis (e.g. `compression` has shape (W, N)).
    final_state: the state at t = N dt.
    setup: the derived static setup (charges, static tyre forces).
    """

    history: dict
    final_state: VehicleState
    setup: Setup


_simulate_jit = jax.jit(_simulate, static_argnames=("controller", "outputs", "checkpoint"))


class SimulationWarning(UserWarning):
    """A run of `simulate` reached a state that is not physical (a non-finite value, a gas volume <= 0, a valve
    opening outside [0, 1], a negative absolute oil pressure: cavitation, which the model does not represent) or a
    controller asked for valve openings outside [0, 1] (saturated)."""


def first_fault(trajectory: Trajectory) -> tuple[int, str] | None:
    """The first step at which a run is not physical, and what: a non-finite output (of those kept) or final
    state, a gas volume <= 0 (the charge used up: pressure and temperature are meaningless after it) or a valve
    opening outside [0, 1] by more than `VALVE_TOLERANCE` (an unstable valve lag); `None` for a sound run. Needs
    concrete arrays (a run outside `jit`). The step is N for the final state."""
    events = []  # (step index, message)
    steps = int(np.shape(trajectory.history["commands"])[-1])
    for name, values in trajectory.history.items():
        flat = np.asarray(values).reshape(-1, steps)
        nonfinite = ~np.isfinite(flat).all(axis=0)
        if nonfinite.any():
            events.append((int(np.argmax(nonfinite)), f"non-finite {name}"))
        if name == "gas_volume":
            used_up = (flat <= 0.0).any(axis=0)
            if used_up.any():
                k = int(np.argmax(used_up))
                events.append((k, f"a gas volume reached {float(flat[:, k].min()):.3g} m^3 <= 0"))
        if name == "valves":
            outside = ((flat < -VALVE_TOLERANCE) | (flat > 1.0 + VALVE_TOLERANCE)).any(axis=0)
            if outside.any():
                k = int(np.argmax(outside))
                events.append((k, _valve_fault(flat[:, k])))
    final = trajectory.final_state
    if not all(np.isfinite(np.asarray(leaf)).all() for leaf in final):
        events.append((steps, "non-finite final state"))
    if (np.asarray(final.gas_volume) <= 0.0).any():
        events.append((steps, f"a gas volume reached {float(np.min(final.gas_volume)):.3g} m^3 <= 0"))
    valves = np.asarray(final.valves)
    if ((valves < -VALVE_TOLERANCE) | (valves > 1.0 + VALVE_TOLERANCE)).any():
        events.append((steps, _valve_fault(valves)))
    return min(events, key=lambda event: event[0]) if events else None


def _valve_fault(openings) -> str:
    openings = np.ravel(openings)
    worst = openings[np.argmax(np.maximum(-openings, openings - 1.0))]
    return f"a valve opening reached {float(worst):.3g}, outside [0, 1] (closed to fully open)"


_WARNED = ("cylinder_pressure", "commands")


def _strut_names(n_struts: int) -> list[str]:
    if n_struts == 4:
        return [f"the {corner} strut" for corner in full_vehicle.CORNERS]
    return {1: ["the strut"], 2: ["the left strut", "the right strut"]}.get(
        n_struts, [f"strut {i + 1}" for i in range(n_struts)]
    )


def _run_warnings(trajectory: Trajectory, dt: float, n_struts: int, controlled: bool, end: int | None) -> list[str]:
    """What `simulate` warns of besides a fault (a run outside `jit`), before step `end` (the fault's; `None`: the
    whole run): a negative absolute cylinder pressure (the oil would cavitate; the model has no cavitation) and,
    with a controller, valve commands outside [0, 1]."""
    h = {k: np.asarray(v, dtype=float)[..., :end] for k, v in trajectory.history.items() if k in _WARNED}
    out = []
    if "cylinder_pressure" in h:
        pc = h["cylinder_pressure"].reshape(n_struts, -1)
        negative = pc < 0.0  # NaN-safe: a non-finite run is `first_fault`'s
        for name, p, below in zip(_strut_names(n_struts), pc, negative, strict=True):
            if below.any():
                k = int(np.nanargmin(p))
                out.append(
                    f"simulate: the oil pressure in {name}'s cylinder fell to {p[k] / 1e6:.3g} MPa absolute at "
                    f"t = {k * dt:.4g} s (below 0 for {below.sum() * dt:.3g} s in all, from t = "
                    f"{int(np.argmax(below)) * dt:.4g} s): the oil would cavitate (the model has no cavitation), "
                    "so the strut force there is not physical (lower the rebound damping, a milder input or a higher "
                    "static pressure)"
                )
    if controlled:
        commands = h["commands"]
        outside = (commands < -VALVE_TOLERANCE) | (commands > 1.0 + VALVE_TOLERANCE)
        if outside.any():
            steps = outside.reshape(-1, commands.shape[-1]).any(axis=0)
            out.append(
                f"simulate: the controller's valve commands ranged from {float(np.nanmin(commands)):.3g} to "
                f"{float(np.nanmax(commands)):.3g}, outside [0, 1] (closed to fully open), from t = "
                f"{int(np.argmax(steps)) * dt:.4g} s in {int(steps.sum())} of {steps.size} steps: they were "
                "saturated to [0, 1]"
            )
    return out


def _check_excitation_shapes(excitation: Excitation | FullExcitation, tracks: int) -> None:
    """The excitation's arrays as `simulate` reads them: road height and rate (tracks, 2N + 1), the third input
    (2N + 1,), N >= 1 (shapes are known even for traced arrays, so this runs inside `jit` too)."""
    kind = type(excitation).__name__
    height, rate, third = (np.shape(getattr(excitation, name)) for name in type(excitation)._fields[:3])
    third_name = type(excitation)._fields[2]
    if len(height) != 2 or height[0] != tracks or height[1] < 3 or height[1] % 2 == 0:
        raise ValueError(
            f"{kind}.road_height has shape {height}: expected ({tracks}, 2N + 1) with N >= 1 steps, one row per "
            f"wheel track of this vehicle ({tracks}) sampled at the half steps k dt/2, k = 0..2N"
        )
    if rate != height:
        raise ValueError(f"{kind}.road_rate has shape {rate}: expected the road height's {height}")
    if third != (height[1],):
        raise ValueError(f"{kind}.{third_name} has shape {third}: expected ({height[1]},), one value per half step")


@functools.cache
def output_names(vehicle_type: type) -> frozenset[str]:
    """The names `simulate(..., outputs=...)` can keep for a vehicle class: the outputs of its right-hand side
    (found by tracing it abstractly once, `jax.eval_shape`, on the default vehicle and strut) and `commands`."""
    vehicle = vehicle_type()
    n = 1
    if vehicle_type is FullVehicle:
        excitation = FullExcitation(jnp.zeros((4, 2 * n + 1)), jnp.zeros((4, 2 * n + 1)), jnp.zeros(2 * n + 1), 10.0)
    else:
        tracks = vehicle.n_struts
        excitation = Excitation(jnp.zeros((tracks, 2 * n + 1)), jnp.zeros((tracks, 2 * n + 1)), jnp.zeros(2 * n + 1))

    def outputs():
        setup = make_setup(vehicle, Strut(), excitation)
        y0 = initial_state(setup)
        start = tuple(x[0] for x in _step_inputs(excitation)[0])
        return derivatives(setup, y0, *start, y0.valves)[1]

    return frozenset(jax.eval_shape(outputs)) | {"commands"}


def _check_outputs(outputs: Any, vehicle_type: type) -> None:
    if isinstance(outputs, str) or not all(isinstance(name, str) for name in outputs):
        raise TypeError(f"outputs = {short_repr(outputs)} must be a sequence of output names, e.g. ('compression',)")
    known = output_names(vehicle_type)
    unknown = [name for name in outputs if name not in known]
    if unknown:
        raise ValueError(
            f"outputs {unknown} of a {vehicle_type.__name__} are not among its outputs: {', '.join(sorted(known))}"
        )


def _check_controller_parameters(params: Any, vehicle, dt) -> None:
    """`hpsjax.control`'s parameters made for this vehicle and time step (its filters and noise are per step)."""
    if params is None:
        raise TypeError(
            "controller_params = None: controller_params is required with a controller; for hpsjax.control's "
            "controllers build them with control.parameters(vehicle, dt)"
        )
    positions = getattr(params, "strut_lateral_positions", None)
    if positions is not None and np.shape(positions)[0] != vehicle.n_struts:
        raise ValueError(
            f"controller_params are for a vehicle of {np.shape(positions)[0]} strut(s), not this "
            f"{type(vehicle).__name__}'s {vehicle.n_struts}: build them with control.parameters(vehicle, dt)"
        )
    time_step = getattr(params, "time_step", None)
    if time_step is not None and is_concrete((time_step, dt)) and not math.isclose(float(time_step), float(dt)):
        raise ValueError(
            f"controller_params.time_step = {float(time_step):g} s is not the run's dt = {float(dt):g} s: build them "
            "with control.parameters(vehicle, dt)"
        )
    from hpsjax.control import ControllerParameters  # here: hpsjax.control imports this module

    if isinstance(params, ControllerParameters):
        params.validate()  # ranges, flags and the steering table (the concrete values; tracers are skipped)


def simulate(
    vehicle: Vehicle,
    strut: Strut,
    excitation: Excitation,
    dt: float,
    *,
    controller: Controller | None = None,
    controller_params: Any = None,
    controller_state: Any = None,
    outputs: tuple[str, ...] | None = None,
    checkpoint: bool | str | int = False,
) -> Trajectory:
    """Simulate from static equilibrium with fixed-step RK4 (jit-compiled, vmap- and grad-able).

    Args:
        vehicle: `QuarterCar` or `RollPlane` parameters.
        strut: `Strut` parameters (the same strut at every corner).
        excitation: inputs at half steps; its length fixes the number of steps N.
        dt: time step, s.
        controller: a pure function (measurements, controller_state, controller_params) -> (valve commands of
            shape (W, 3), new controller state), evaluated once per step inside the scan; default passive (the
            strut's own valve settings). Static: a new function compiles anew.
        controller_params: the controller's parameters (a pytree); required with a controller
            (`hpsjax.control.parameters(vehicle, dt)` builds those of `hpsjax.control`'s controllers).
        controller_state: the controller's initial state (a pytree).
        outputs: names of the outputs to keep (static); `None` keeps all. The valve commands (`commands`,
            shape (W, 3, N)) are always kept.
        checkpoint: what reverse-mode differentiation (`jax.grad`, `jax.vjp`) stores and recomputes (static;
            values and forward-mode derivatives are unchanged, forward mode does not need it):
            `False` keeps every intermediate of every step (memory O(N) times the step's residuals, about
            50 MB per load at 10,000 steps); `True` (or "segments"): the state at the start of each of ~sqrt(N)
            segments of ceil(sqrt(N)) steps is stored, and in the backward pass each segment is rerun once and
            walked backwards step by step with each step recomputed (memory O(sqrt(N)) states, one extra
            forward run): the measured fastest for long runs and large batches, and the one to use with
            `jax.grad`; an int k: the same with segments of k steps; "steps": one state per step, each step
            recomputed (O(N) states, no extra forward run). See `checkpointed_scan`.

    Returns:
        A `Trajectory`: `final_state` (the `VehicleState` at t = N dt), `setup` (charges, static tyre forces) and
        `history`, a dict of outputs sampled at the start of each step, t = 0, dt, ..., (N - 1) dt, time last
        (W struts, B body coordinates: quarter car W = B = 1; roll plane W = B = 2, body coordinates (heave, roll),
        struts and wheels (left, right); accumulators (1, 2); valves (bypass 1, bypass 2, valve 3)):

        | name | shape | unit | what |
        |---|---|---|---|
        | `body_position` | (B, N) | m, rad | heave (up) and roll (left side up) from static rest |
        | `body_acceleration` | (B, N) | m/s^2, rad/s^2 | heave and roll acceleration |
        | `compression` | (W, N) | m | strut compression from the static position (bump positive) |
        | `compression_rate` | (W, N) | m/s | its rate |
        | `strut_force` | (W, N) | N | force of the strut on the body, end stops included |
        | `end_stop_force` | (W, N) | N | bump (+) and rebound (-) stop force |
        | `cylinder_pressure` | (W, N) | Pa | oil pressure in the cylinder |
        | `gas_pressure` | (W, 2, N) | Pa | gas pressure of accumulators 1 and 2 |
        | `gas_temperature` | (W, 2, N) | K | gas temperature |
        | `gas_volume` | (W, 2, N) | m^3 | gas volume |
        | `tyre_force` | (W, N) | N | vertical tyre force (>= 0; 0 is lift-off) |
        | `valves` | (W, 3, N) | fraction open | valve openings after the valve lag |
        | `commands` | (W, 3, N) | fraction open | the controller's valve commands (always kept) |
        | `road_power` | (N,) | W | power the road puts into the tyres |
        | `manoeuvre_power` | (N,) | W | power of the manoeuvre's inertial load |
        | `dissipated_power` | (N,) | W | hydraulic and tyre damping losses |
        | `heat_to_gas` | (N,) | W | heat flow from the accumulator walls into the gas |

        Under `vmap` the batch axes come first. `summary_metrics` reduces a trajectory to scalar metrics (units in
        `METRIC_UNITS`).

    Parameters are validated when they are concrete (before compilation); inside an outer `jit` or `vmap` they are
    not, and the caller is responsible for physical values.

    Examples:
        The default quarter car and strut over a 30 mm, 1 m half-cosine bump at 5 m/s, 1 s at dt = 1 ms:

        >>> import jax.numpy as jnp
        >>> import hpsjax
        >>> from hpsjax.road import HalfCosineBump, sample_road
        >>> dt, n_steps = 1e-3, 1000
        >>> height, rate = sample_road(HalfCosineBump(0.03, 1.0, start=1.0), 5.0, dt, n_steps)
        >>> excitation = hpsjax.Excitation(road_height=height[None], road_rate=rate[None],
        ...                                lateral_acceleration=jnp.zeros(2 * n_steps + 1))
        >>> trajectory = hpsjax.simulation.simulate(hpsjax.QuarterCar(), hpsjax.Strut(), excitation, dt)
        >>> trajectory.history["gas_pressure"].shape  # (struts, accumulators, steps)
        (1, 2, 1000)
        >>> metrics = hpsjax.summary_metrics(trajectory, dt)
        >>> round(float(metrics["max_compression"]) * 1e3, 1)  # mm
        30.6
    """
    if not isinstance(vehicle, (QuarterCar, RollPlane, FullVehicle)):
        raise TypeError(
            f"vehicle = {short_repr(vehicle)} is not a vehicle: expected an hpsjax QuarterCar, RollPlane or FullVehicle"
        )
    if not isinstance(strut, Strut):
        raise TypeError(f"strut = {short_repr(strut)} is not an hpsjax.Strut")
    full = isinstance(vehicle, FullVehicle)
    if not isinstance(excitation, FullExcitation if full else Excitation):
        raise TypeError(
            "excitation must be an hpsjax.full_vehicle.FullExcitation for a FullVehicle, "
            "an hpsjax.simulation.Excitation otherwise"
        )
    if full and vehicle.strut_rear is not None:
        full_vehicle.check_axle_struts(strut, vehicle.strut_rear)
    _check_excitation_shapes(excitation, vehicle.n_struts)
    units = ("m", "m/s", "rad" if full else "m/s^2")
    for name, unit in zip(type(excitation)._fields[:3], units, strict=True):
        check_range(f"excitation.{name}", getattr(excitation, name), unit)  # finite (when concrete)
    check_positive("dt", dt, "s", shape=())
    if outputs is not None:
        _check_outputs(outputs, type(vehicle))
    vehicle.validate()
    strut.validate()
    segment_length(checkpoint, excitation.n_steps)  # a ValueError for an unknown schedule, before compiling
    passive = controller is None
    if not passive:
        _check_controller_parameters(controller_params, vehicle, dt)
    if passive:
        controller, controller_params = (
            passive_controller,
            (full_vehicle.passive_commands(make_setup(vehicle, strut)) if full else strut.valve_commands()),
        )
    if is_concrete((vehicle, strut, dt)):
        # evaluated eagerly even when `simulate` is called inside an outer `jit` with concrete parameters;
        # a controller may open every valve, the passive strut keeps its own settings
        with jax.ensure_compile_time_eval():
            setup = make_setup(vehicle, strut)
            commands = full_vehicle.passive_commands(setup) if full else strut.valve_commands()
            worst_valves = jnp.broadcast_to(commands, (vehicle.n_struts, 3)) if passive else None
            tau = float(equalisation_time_constant(setup, worst_valves))
            for axle in full_vehicle.axle_setups(setup) if full else (setup,):
                check_static_position(axle.strut, axle.charge, axle.vehicle.strut_load(axle.vehicle.sprung_mass))
                _check_fast_modes(axle, dt, controlled=not passive)
        if not dt <= _STABILITY_FACTOR * tau:  # NaN-safe: an overflowing tau (tiny coefficients) is refused
            raise ValueError(
                f"dt = {dt:g} s is outside the allowed range (0, {_STABILITY_FACTOR * tau:.3g}] s: the pressure "
                f"equalisation between the accumulators (valve 3 and the damper branches) has a time constant "
                f"of {tau:.3g} s, and RK4 is unstable beyond about 2.8 times that. Reduce dt, or raise "
                f"valve3_coefficient or the damper/bypass coefficients"
            )
    trajectory = _simulate_jit(
        vehicle,
        strut,
        excitation,
        dt,
        controller,
        controller_params,
        controller_state,
        None if outputs is None else tuple(outputs),
        checkpoint=checkpoint,
    )
    if is_concrete(trajectory):  # run here, not traced into an outer jit, vmap or grad: its values can be read
        fault = first_fault(trajectory)
        if fault is not None:
            step, what = fault
            warnings.warn(
                f"simulate: {what} at t = {step * float(dt):.4g} s (step {step} of {excitation.n_steps}): the "
                "run is not physical from there on (a gas volume <= 0 is a charge used up: larger "
                "accumulator_volumes, a milder input; values that grow from step to step or a valve opening "
                "outside [0, 1]: a smaller dt)",
                SimulationWarning,
                stacklevel=2,
            )
        end = None if fault is None else fault[0]
        for message in _run_warnings(trajectory, float(dt), vehicle.n_struts, not passive, end):
            warnings.warn(message, SimulationWarning, stacklevel=2)
    return trajectory


#: The unit of every `summary_metrics` key (SI): the one vocabulary of metric names in hpsjax (the design studies,
#: the command line's JSON `metrics` and the reports use these names and this map).
METRIC_UNITS = {
    "max_compression": "m",
    "max_extension": "m",
    "peak_gas_pressure": "Pa",
    "peak_gas_temperature": "K",
    "min_gas_volume": "m^3",
    "rms_sprung_acceleration": "m/s^2",
    "wk_rms_sprung_acceleration": "m/s^2",
    "vdv_sprung_acceleration": "m/s^1.75",
    "min_tyre_force": "N",
    "dynamic_tyre_load_rms": "N",
    "peak_end_stop_force": "N",
    "rms_roll_angle": "rad",
    "peak_roll_angle": "rad",
}


def summary_metrics(trajectory: Trajectory, dt: float, *, window: tuple[float, float] | None = None) -> dict:
    """Standard ride and handling metrics of a trajectory (all differentiable; scalars or batch-shaped arrays).

    Keys: `max_compression`, `max_extension` (m, over the struts), `peak_gas_pressure` (Pa, over accumulators),
    `peak_gas_temperature` (K), `min_gas_volume` (m^3), `rms_sprung_acceleration` (m/s^2, unweighted heave at the
    centre of gravity), `wk_rms_sprung_acceleration` (ISO 2631-1 Wk), `vdv_sprung_acceleration` (m/s^1.75),
    `min_tyre_force` (N), `dynamic_tyre_load_rms` (N), `peak_end_stop_force` (N); for the roll plane also
    `rms_roll_angle` and `peak_roll_angle` (rad). `window` = (start, end) in s restricts the roll metrics.
    """
    h = trajectory.history
    acc = h["body_acceleration"][..., 0, :]
    comp = h["compression"]
    out = {
        "max_compression": jnp.max(comp, axis=(-2, -1)),
        "max_extension": jnp.max(-comp, axis=(-2, -1)),
        "peak_gas_pressure": jnp.max(h["gas_pressure"], axis=(-3, -2, -1)),
        "peak_gas_temperature": jnp.max(h["gas_temperature"], axis=(-3, -2, -1)),
        "min_gas_volume": jnp.min(h["gas_volume"], axis=(-3, -2, -1)),
        "rms_sprung_acceleration": metrics.rms(acc),
        "wk_rms_sprung_acceleration": metrics.wk_weighted_rms(acc, dt),
        "vdv_sprung_acceleration": metrics.vdv(acc, dt),
        "min_tyre_force": jnp.min(h["tyre_force"], axis=(-2, -1)),
        "dynamic_tyre_load_rms": jnp.max(
            metrics.rms(h["tyre_force"] - trajectory.setup.static_tyre_force[..., None]), axis=-1
        ),
        "peak_end_stop_force": jnp.max(jnp.abs(h["end_stop_force"]), axis=(-2, -1)),
    }
    if h["body_position"].shape[-2] > 1:
        roll = h["body_position"][..., 1, :]
        if window is not None:
            check_window(window, dt, roll.shape[-1])
            t = jnp.arange(roll.shape[-1]) * dt
            weight = ((t >= window[0]) & (t <= window[1])).astype(roll.dtype)
            out["rms_roll_angle"] = jnp.sqrt(jnp.sum(weight * roll**2, axis=-1) / jnp.sum(weight))
            out["peak_roll_angle"] = jnp.max(jnp.abs(roll) * weight, axis=-1)
        else:
            out["rms_roll_angle"] = metrics.rms(roll)
            out["peak_roll_angle"] = metrics.peak(roll)
    return out


__all__ = [
    "FAST_MODES",
    "METRIC_UNITS",
    "VALVE_TOLERANCE",
    "Excitation",
    "Measurements",
    "Setup",
    "SimulationWarning",
    "Trajectory",
    "VehicleState",
    "derivatives",
    "equalisation_time_constant",
    "first_fault",
    "initial_state",
    "make_setup",
    "mechanical_energy",
    "output_names",
    "passive_controller",
    "saturate_commands",
    "simulate",
    "summary_metrics",
    "time_step_limits",
]
