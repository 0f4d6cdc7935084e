"""A single-accumulator gas spring under prescribed displacement: characteristics, static rate and loop energy.

A piston of area A compresses (x > 0) a closed nitrogen charge of mass m from its static state (gas volume V_s at
pressure P_s and the ambient temperature T_a); the rod side is at atmospheric pressure, so

    V(x) = V_s - A x,        F = (P - p_atm) A.

The quasi-static characteristics (Els 2006, section 2.4.2 and Fig. 2-7) are the isothermal one (T = T_a, the
spring's equation of state) and the reversible adiabatic one (ideal gas: the polytrope P V^n = P_s V_s^n with
n = c_p0/c_v0 at T_a; BWR: constant entropy s(T, v) = s(T_a, v_s), s = -(da/dT)_v from `hpsjax.gas`' Helmholtz
energy). Meller's (1987) static rate c = n p A^2/V (Els 2006, Eq. 2-2) is the tangent of the polytrope at x = 0
with p the absolute static pressure.

Under a prescribed displacement history the gas temperature follows the spring's `GasModel` (the energy equation
for the `-ee` models, Els 2006, Eq. 2-6). Over a settled cycle the first law of the closed charge gives

    E = oint F dx = -oint P dV = -oint Qdot dt,

the loop area (work done on the spring per cycle, J) equals the heat the gas rejects to the wall per cycle
(`Qdot` = `GasModel.heat_flow`, positive into the gas). For small amplitude the thermal-time-constant model is
the linear anelastic solid (Pourmovahed & Otis 1984), with complex stiffness

    K(omega) = K_T (1 + i omega tau gamma)/(1 + i omega tau),
    tan(delta) = (gamma - 1) omega tau/(1 + gamma omega^2 tau^2),

K_T = -A^2 (dP/dV)_T the isothermal rate and gamma = c_p/c_v at the static state (the derivation holds for any
equation of state: linearise dP = P_T dT + P_v dv and the energy equation, and use c_p - c_v = -T P_T^2/P_v).
The loss per cycle at amplitude X is then E = pi Im(K) X^2.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from hpsjax import gas as _gas
from hpsjax._checks import check_positive, check_range, is_concrete
from hpsjax.gas import STANDARD_ATMOSPHERE, GasModel
from hpsjax.integrate import rk4_step


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class GasSpring:
    """One accumulator and a piston, charged so that it carries its static load at rest at T_a.

    Attributes:
        piston_area: A, m^2.
        static_volume: gas volume V_s at rest, at the ambient temperature, m^3.
        static_pressure: absolute gas pressure P_s at rest, Pa.
        atmospheric_pressure: rod-side pressure, Pa.
        gas: the gas-spring model (equation of state, energy equation, thermal time constant).
    """

    piston_area: float = 1.9635e-3  # m^2 (50 mm bore, as `hpsjax.strut.Strut`)
    static_volume: float = 4.0e-4  # m^3
    static_pressure: float = 3.1e6  # Pa
    atmospheric_pressure: float = STANDARD_ATMOSPHERE  # Pa
    gas: GasModel = GasModel()  # noqa: RUF009 (frozen, so a shared default is safe)

    def validate(self) -> None:
        """Raise `ValueError` naming the parameter for any value outside its physical range."""
        check_positive("piston_area", self.piston_area, "m^2")
        check_positive("static_volume", self.static_volume, "m^3")
        check_range("atmospheric_pressure", self.atmospheric_pressure, "Pa", lower=0.0, upper=1e6, lower_inclusive=True)
        check_range("static_pressure", self.static_pressure, "Pa", lower=0.0, upper=1e8)

    def replace(self, **changes) -> GasSpring:
        return dataclasses.replace(self, **changes)

    def charge_mass(self):
        """Nitrogen mass m = V_s / v(T_a, P_s) of the charge (the spring's own equation of state), kg."""
        return self.gas.charge_mass(self.static_pressure, self.static_volume)

    def check_stroke(self, displacement) -> None:
        """Raise `ValueError` for a concrete compression x (m) at or beyond the whole gas volume, A x >= V_s: the
        gas would be used up (zero or negative volume), no state of the spring."""
        if not is_concrete((self, displacement)):
            return
        x = np.asarray(displacement, dtype=float)
        limit = float(self.static_volume) / float(self.piston_area)
        if x.size and np.nanmax(x) >= limit:
            raise ValueError(
                f"displacement = {float(np.nanmax(x))!r} m is outside the allowed range (-inf, V_s/A = {limit:.4g}) m:"
                " the piston would sweep the whole gas volume"
            )

    def gas_volume(self, displacement):
        """V = V_s - A x, m^3, for compression x (m)."""
        return self.static_volume - self.piston_area * displacement

    @property
    def static_load(self):
        """The load carried at rest, (P_s - p_atm) A, N."""
        return (self.static_pressure - self.atmospheric_pressure) * self.piston_area


def gas_spring_for_load(
    load,
    *,
    piston_area: float = 1.9635e-3,
    static_volume: float = 4.0e-4,
    gas: GasModel | None = None,
    atmospheric_pressure: float = STANDARD_ATMOSPHERE,
) -> GasSpring:
    """The `GasSpring` that carries `load` (N) at rest: P_s = p_atm + load/A."""
    check_positive("load", load, "N")
    check_positive("piston_area", piston_area, "m^2")
    spring = GasSpring(
        piston_area=piston_area,
        static_volume=static_volume,
        static_pressure=atmospheric_pressure + load / piston_area,
        atmospheric_pressure=atmospheric_pressure,
        gas=GasModel() if gas is None else gas,
    )
    spring.validate()
    return spring


# ---------------------------------------------------------------------------------------------------------------
# Quasi-static characteristics

ForceFunction = Callable[[GasSpring, jax.Array], jax.Array]


def _force(spring: GasSpring, pressure):
    return (pressure - spring.atmospheric_pressure) * spring.piston_area


def _checked(core):
    """A characteristic F(spring, x, ...): the jitted `core` behind a Python wrapper that first checks concrete
    input (the spring's type, and a compression within the gas volume, `GasSpring.check_stroke`), which the
    jitted function cannot (its arguments are tracers there). Under an outer `jit`, `grad` or `vmap` the check is
    skipped and the core runs as before."""

    @functools.wraps(core)
    def characteristic(spring, displacement, *args, **kwargs):
        if not isinstance(spring, GasSpring):
            raise TypeError(f"spring = {spring!r:.60} is not an hpsjax.spring.GasSpring")
        spring.check_stroke(displacement)
        return jitted(spring, displacement, *args, **kwargs)

    jitted = jax.jit(core)
    return characteristic


@_checked
def isothermal_force(spring: GasSpring, displacement):
    """Strut force at T = T_a with the spring's equation of state (ideal gas or BWR), N.

    Ideal gas: F = A (P_s V_s/(V_s - A x) - p_atm).

    Args:
        spring: the gas spring.
        displacement: compression x from the static position, m (any shape); a concrete x at or beyond the whole
            gas volume, A x >= V_s, is refused (`GasSpring.check_stroke`).
    """
    x = jnp.asarray(displacement, dtype=float)
    T = spring.gas.ambient_temperature
    return _force(spring, spring.gas.pressure(spring.charge_mass(), spring.gas_volume(x), T))


@_checked
def polytropic_force(spring: GasSpring, displacement, exponent):
    """Force of the ideal-gas polytrope P V^n = P_s V_s^n from the static state, N.

    Args:
        spring: the gas spring (its equation of state is not used).
        displacement: compression x, m.
        exponent: polytropic exponent n (1 isothermal, c_p/c_v adiabatic; Meller 1987: 1.35).
    """
    x = jnp.asarray(displacement, dtype=float)
    return _force(spring, spring.static_pressure * (spring.static_volume / spring.gas_volume(x)) ** exponent)


def _entropy(T, v, constants):
    """Specific entropy s = -(da/dT)_v of BWR nitrogen, J/(kg K) (arbitrary reference), elementwise."""
    _, dadt = jax.jvp(lambda t: _gas.helmholtz_energy(t, v, constants), (T,), (jnp.ones_like(T),))
    return -dadt


def isentropic_temperature(
    temperature,
    specific_volume,
    new_specific_volume,
    constants: _gas.BWRConstants = _gas.DEFAULT_BWR,
    iterations: int = 12,
):
    """Temperature of BWR nitrogen after a reversible adiabatic change of specific volume, K.

    Solves s(T, v_new) = s(T_1, v_1) by Newton's method, (ds/dT)_v = c_v/T, from the ideal-gas guess
    T_1 (v_1/v_new)^0.4.

    Args:
        temperature: initial temperature T_1, K.
        specific_volume: initial specific volume v_1, m^3/kg.
        new_specific_volume: final specific volume, m^3/kg (broadcasts).
    """
    T1, v1, v = jnp.broadcast_arrays(
        *(jnp.asarray(a, dtype=float) for a in (temperature, specific_volume, new_specific_volume))
    )
    s1 = _entropy(T1, v1, constants)

    def newton(_, T):
        return T - (_entropy(T, v, constants) - s1) * T / _gas.bwr_cv(T, v, constants)

    return jax.lax.fori_loop(0, iterations, newton, T1 * (v1 / v) ** 0.4)


@_checked
def adiabatic_force(spring: GasSpring, displacement):
    """Reversible adiabatic strut force from the static state at T_a, N.

    Ideal gas (`ideal-*` models): the polytrope with n = `spring.gas.exponent()` (c_p0/c_v0 at T_a unless the
    model sets `polytropic_exponent`). Real gas (`bwr*`, `reference*` models): constant entropy of the model's
    equation of state (`GasModel.isentropic_temperature`), the tau -> infinity limit of its `-ee` model.
    """
    if not spring.gas.is_real_gas:
        return polytropic_force(spring, displacement, spring.gas.exponent())
    x = jnp.asarray(displacement, dtype=float)
    m = spring.charge_mass()
    v_s = spring.static_volume / m
    v = spring.gas_volume(x) / m
    T = spring.gas.isentropic_temperature(spring.gas.ambient_temperature, v_s, v)
    return _force(spring, spring.gas.eos_pressure(T, v))


@functools.partial(jax.jit, static_argnums=0)
def tangent_stiffness(force: ForceFunction, spring: GasSpring, displacement=0.0):
    """Local (tangent) stiffness dF/dx of a characteristic at compression x (default the static position), N/m."""
    x = jnp.asarray(displacement, dtype=float)
    _, k = jax.jvp(lambda y: force(spring, y), (x,), (jnp.ones_like(x),))
    return k


@functools.partial(jax.jit, static_argnums=0)
def secant_stiffness(force: ForceFunction, spring: GasSpring, displacement, offset):
    """Secant stiffness K(z) = (F(x + z) - F(x))/z about compression x (m) for an offset z (m, != 0), N/m.

    Saravanakumar et al. (2018), Eq. 13; z > 0 is further compression.
    """
    x = jnp.asarray(displacement, dtype=float)
    return (force(spring, x + offset) - force(spring, x)) / offset


def meller_rate(spring: GasSpring, exponent=1.35):
    """Meller's (1987) static gas-spring rate c = n p A^2 / V (Els 2006, Eq. 2-2), N/m, p the absolute P_s."""
    return _gas.polytropic_spring_rate(exponent, spring.static_pressure, spring.static_volume, spring.piston_area)


@jax.jit
def isothermal_equilibrium(spring: GasSpring, load):
    """Compression x (m) at which the isothermal spring carries `load` (N): V = m v(T_a, p_atm + load/A)."""
    pressure = spring.atmospheric_pressure + jnp.asarray(load, dtype=float) / spring.piston_area
    volume = spring.charge_mass() * spring.gas.specific_volume(pressure)
    return (spring.static_volume - volume) / spring.piston_area


# ---------------------------------------------------------------------------------------------------------------
# Small-amplitude (anelastic) closed forms


def heat_capacity_ratio(gas: GasModel, temperature, specific_volume):
    """gamma = c_p/c_v of the gas model's equation of state at (T, v).

    Ideal gas: c_p0/c_v0. Real gas: c_p = c_v + T (dP/dT)_v^2 / (-(dP/dv)_T) of the model's equation of state
    (`GasModel.heat_capacity_ratio`).
    """
    T = jnp.asarray(temperature, dtype=float)
    if not gas.is_real_gas:
        return _gas.ideal_gamma(T)
    return gas.heat_capacity_ratio(T, specific_volume)


def static_heat_capacity_ratio(spring: GasSpring):
    """gamma = c_p/c_v at the static state (T_a, v_s) of the spring's gas."""
    m = spring.charge_mass()
    return heat_capacity_ratio(spring.gas, spring.gas.ambient_temperature, spring.static_volume / m)


def isothermal_rate(spring: GasSpring):
    """K_T = -A^2 (dP/dV)_T at the static state, N/m (P_s A^2/V_s for the ideal gas)."""
    return tangent_stiffness(isothermal_force, spring, 0.0)


def anelastic_stiffness(isothermal_stiffness, gamma, omega_tau):
    """Complex stiffness of the linear anelastic model, K = K_T (1 + i omega tau gamma)/(1 + i omega tau), N/m.

    Pourmovahed & Otis (1984); the small-amplitude limit of the thermal time constant model (module docstring).
    """
    a = jnp.asarray(omega_tau, dtype=float)
    return isothermal_stiffness * (1 + 1j * a * gamma) / (1 + 1j * a)


def anelastic_loss_factor(gamma, omega_tau):
    """tan(delta) = (gamma - 1) omega tau / (1 + gamma omega^2 tau^2); peak (gamma - 1)/(2 sqrt(gamma)) at
    omega tau = 1/sqrt(gamma)."""
    a = jnp.asarray(omega_tau, dtype=float)
    return (gamma - 1) * a / (1 + gamma * a**2)


# ---------------------------------------------------------------------------------------------------------------
# Response to a prescribed displacement


class SpringResponse(NamedTuple):
    """Samples of a prescribed-displacement response, time along the last axis.

    time (s), displacement (m), displacement_rate (m/s), force (N), gas_pressure (Pa), gas_temperature (K),
    gas_volume (m^3), heat_flow (W, wall to gas).
    """

    time: jax.Array
    displacement: jax.Array
    displacement_rate: jax.Array
    force: jax.Array
    gas_pressure: jax.Array
    gas_temperature: jax.Array
    gas_volume: jax.Array
    heat_flow: jax.Array


def _integrate(spring: GasSpring, mass, displacement, displacement_rate, dt, initial_temperature):
    """Classical RK4 for the gas temperature; inputs at half steps (2N + 1), outputs at the N + 1 full steps."""
    g, area = spring.gas, spring.piston_area

    def rate(x, xdot, T):
        return g.temperature_rate(mass, spring.gas_volume(x), T, -area * xdot)

    def outputs(x, xdot, T):
        V = spring.gas_volume(x)
        P = g.pressure(mass, V, T)
        return (x, xdot, _force(spring, P), P, T, V, g.heat_flow(mass, V, T))

    x_full, xdot_full = displacement[0::2], displacement_rate[0::2]
    x_half, xdot_half = displacement[1::2], displacement_rate[1::2]

    def step(T, k):
        return rk4_step(
            lambda T, u: rate(*u, T),
            T,
            dt,
            (x_full[k], xdot_full[k]),
            (x_half[k], xdot_half[k]),
            (x_full[k + 1], xdot_full[k + 1]),
        ), T

    T_end, temperatures = jax.lax.scan(step, initial_temperature, jnp.arange(x_half.shape[0]))
    temperatures = jnp.append(temperatures, T_end)
    return T_end, outputs(x_full, xdot_full, temperatures)


def displacement_response(spring: GasSpring, displacement, displacement_rate, dt, initial_temperature=None):
    """Response to a prescribed compression history, from the static charge, fixed-step RK4 on T.

    Args:
        spring: the gas spring.
        displacement: compression x at half steps t_k = k dt/2, k = 0..2N, m, shape (2N + 1,).
        displacement_rate: dx/dt at the same instants, m/s.
        dt: step, s.
        initial_temperature: gas temperature at t = 0, K (default T_a).

    Returns:
        `SpringResponse` at the full steps t = 0, dt, ..., N dt (N + 1 samples).
    """
    if not isinstance(spring, GasSpring):
        raise TypeError(f"spring = {spring!r:.60} is not an hpsjax.spring.GasSpring")
    spring.validate()
    check_positive("dt", dt, "s", shape=())
    spring.check_stroke(displacement)
    x, xr = np.shape(displacement), np.shape(displacement_rate)
    if len(x) != 1 or x[0] < 3 or x[0] % 2 == 0 or xr != x:
        raise ValueError(
            f"displacement of shape {x} and displacement_rate of shape {xr}: expected both (2N + 1,), N >= 1 steps"
        )
    T0 = spring.gas.ambient_temperature if initial_temperature is None else initial_temperature
    check_positive("initial_temperature", T0, "K")
    return _displacement_response(
        spring,
        jnp.asarray(displacement, dtype=float),
        jnp.asarray(displacement_rate, dtype=float),
        dt,
        jnp.asarray(T0, dtype=float),
    )


@jax.jit
def _displacement_response(spring, displacement, displacement_rate, dt, initial_temperature):
    _, out = _integrate(spring, spring.charge_mass(), displacement, displacement_rate, dt, initial_temperature)
    time = dt * jnp.arange(out[0].shape[-1])
    return SpringResponse(time, *out)


def sinusoid(amplitude, frequency, dt, n_steps):
    """x = X sin(2 pi f t) and its rate at half steps t_k = k dt/2, k = 0..2 n_steps (m, m/s)."""
    omega = 2 * jnp.pi * frequency
    t = 0.5 * dt * jnp.arange(2 * n_steps + 1)
    return amplitude * jnp.sin(omega * t), amplitude * omega * jnp.cos(omega * t)


def steps_per_cycle(frequency, thermal_time_constant, minimum: int = 256) -> int:
    """A power-of-two number of RK4 steps per cycle with the heat-transfer rate resolved: dt / tau <= 1/4.

    At low frequency the Newtonian heat-transfer term is stiff (tau much shorter than a period); RK4 is then
    accurate to about (dt/tau)^4/120 per step.
    """
    check_positive("frequency", frequency, "Hz")
    check_positive("thermal_time_constant", thermal_time_constant, "s")
    needed = max(minimum, 4.0 / (float(frequency) * float(thermal_time_constant)))
    return 1 << (int(needed) - 1).bit_length()


def _periodic_response(spring, amplitude, frequency, n_steps, newton_iterations):
    mass = spring.charge_mass()
    dt = 1.0 / (frequency * n_steps)
    x, xdot = sinusoid(amplitude, frequency, dt, n_steps)

    def cycle_end(T0):
        return _integrate(spring, mass, x, xdot, dt, T0)[0]

    def newton(_, T0):
        r, dr = jax.jvp(lambda T: cycle_end(T) - T, (T0,), (jnp.ones_like(T0),))
        return T0 - r / dr

    T0 = jnp.asarray(spring.gas.ambient_temperature, dtype=float) * jnp.ones_like(jnp.asarray(frequency * 1.0))
    if spring.gas.has_energy_equation:
        T0 = jax.lax.fori_loop(0, newton_iterations, newton, T0)
    _, out = _integrate(spring, mass, x, xdot, dt, T0)
    out = tuple(o[:-1] for o in out)
    return SpringResponse(dt * jnp.arange(n_steps), *out)


_periodic_response_jit = jax.jit(_periodic_response, static_argnames=("n_steps", "newton_iterations"))


def periodic_response(spring: GasSpring, amplitude, frequency, n_steps: int = 1024, newton_iterations: int = 4):
    """The settled (periodic) response to x = X sin(2 pi f t), one cycle sampled at t_k = k/(f n_steps).

    The periodic orbit is found by shooting: Newton's method on the gas temperature at the start of the cycle,
    T(0) = T(1/f), with the derivative of the one-cycle map from forward-mode differentiation. The map is close
    to affine (slope exp(-1/(f tau)) for the linear model), so a few iterations settle the cycle to round-off,
    however long tau is compared to the period; brute-force settling would need many times f tau cycles.

    Args:
        spring: the gas spring.
        amplitude: X, m.
        frequency: f, Hz (vmappable).
        n_steps: RK4 steps per cycle (static); see `steps_per_cycle`.
        newton_iterations: shooting iterations (static).

    Returns:
        `SpringResponse` over one settled cycle (n_steps samples, the endpoint excluded).
    """
    if not isinstance(spring, GasSpring):
        raise TypeError(f"spring = {spring!r:.60} is not an hpsjax.spring.GasSpring")
    spring.validate()
    check_positive("amplitude", amplitude, "m")
    check_positive("frequency", frequency, "Hz", shape=())
    spring.check_stroke(amplitude)
    for name, count in (("n_steps", n_steps), ("newton_iterations", newton_iterations)):
        if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 1:
            raise ValueError(f"{name} = {count!r} is outside the allowed range: an integer >= 1")
    return _periodic_response_jit(spring, amplitude, frequency, int(n_steps), int(newton_iterations))


def _period_step(response: SpringResponse):
    return response.time[..., 1] - response.time[..., 0]


def loop_energy(response: SpringResponse):
    """Energy absorbed per cycle, E = oint F dx = oint F xdot dt, J (the hysteresis loop area).

    For a `periodic_response` (uniform samples over one period without the endpoint, where the rectangle rule
    is spectrally accurate).
    """
    return jnp.sum(response.force * response.displacement_rate, axis=-1) * _period_step(response)


def cycle_heat(response: SpringResponse):
    """Heat flow into the gas integrated over one cycle, oint Qdot dt, J (-E for a settled cycle)."""
    return jnp.sum(response.heat_flow, axis=-1) * _period_step(response)


def fundamental(signal):
    """Complex amplitude c of the fundamental over one uniformly sampled period: s ~ Re(c e^{i theta})."""
    s = jnp.asarray(signal)
    n = s.shape[-1]
    theta = 2 * jnp.pi * jnp.arange(n) / n
    return 2.0 / n * jnp.sum(s * jnp.exp(-1j * theta), axis=-1)


def loss_factor(response: SpringResponse):
    """tan(delta), delta the phase lag of the force's fundamental behind the displacement's."""
    ratio = fundamental(response.force) / fundamental(response.displacement)
    return ratio.imag / ratio.real


def dynamic_stiffness(response: SpringResponse):
    """Complex stiffness of the fundamental harmonic, K = F_1 / x_1, N/m."""
    return fundamental(response.force) / fundamental(response.displacement)


__all__ = [
    "GasSpring",
    "SpringResponse",
    "adiabatic_force",
    "anelastic_loss_factor",
    "anelastic_stiffness",
    "cycle_heat",
    "displacement_response",
    "dynamic_stiffness",
    "fundamental",
    "gas_spring_for_load",
    "heat_capacity_ratio",
    "isentropic_temperature",
    "isothermal_equilibrium",
    "isothermal_force",
    "isothermal_rate",
    "loop_energy",
    "loss_factor",
    "meller_rate",
    "periodic_response",
    "polytropic_force",
    "secant_stiffness",
    "sinusoid",
    "static_heat_capacity_ratio",
    "steps_per_cycle",
    "tangent_stiffness",
]
