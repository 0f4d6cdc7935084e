"""Nitrogen: equations of state, heat capacity and the energy equation of a gas spring.

Everything is on a mass basis in SI units: temperature `T` in K, specific volume `v` in m^3/kg, pressure in Pa,
energies in J/kg.

The real-gas model is the Benedict-Webb-Rubin (BWR) equation (Els 2006, Eq. 2-5; van der Westhuizen & Els 2015):

    P = RT/v + (B0 R T - A0 - C0/T^2)/v^2 + (b R T - a)/v^3 + a alpha/v^6
        + c (1 + gamma/v^2) exp(-gamma/v^2) / (v^3 T^2)

It is derived here from one Helmholtz free energy a(T, v) = a_ideal(T, v) + a_residual(T, v), so that pressure,
(dP/dT)_v and c_v are thermodynamically consistent:

    P = -(da/dv)_T,    c_v = -T (d^2 a/dT^2)_v.

The hot paths use the closed forms of these derivatives (`bwr_pressure`, `bwr_dpdt`, `bwr_cv`); the tests check
them against JAX autodiff of `helmholtz_energy`.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from hpsjax import _pytree
from hpsjax import reference_nitrogen as _span
from hpsjax._checks import check_broadcast, check_choice, check_positive, check_range, is_concrete
from hpsjax._newton import newton_root

MOLAR_MASS = 28.0134  # kg/kmol, nitrogen (Span et al. 2000)
UNIVERSAL_GAS_CONSTANT = 8314.462618  # J/(kmol K), CODATA 2018
GAS_CONSTANT = UNIVERSAL_GAS_CONSTANT / MOLAR_MASS  # J/(kg K), 296.80 for nitrogen
STANDARD_ATMOSPHERE = 101325.0  # Pa


class BWRConstants(NamedTuple):
    """BWR constants on a molar basis, units kPa, m^3/kmol, K (the units of Cengel & Boles, Table 3-4)."""

    A0: float  # kPa (m^3/kmol)^2
    B0: float  # m^3/kmol
    C0: float  # kPa K^2 (m^3/kmol)^2
    a: float  # kPa (m^3/kmol)^3
    b: float  # (m^3/kmol)^2
    c: float  # kPa K^2 (m^3/kmol)^3
    alpha: float  # (m^3/kmol)^3
    gamma: float  # (m^3/kmol)^2
    source: str


_ATM = 101.325  # kPa per atm; L/mol equals m^3/kmol, so only the pressure unit changes

# Handbook set (Perry's Chemical Engineers' Handbook style tables; atm, L, mol, K), converted to kPa.
BWR_HANDBOOK = BWRConstants(
    A0=1.19250 * _ATM,
    B0=0.0458000,
    C0=5.88907e3 * _ATM,
    a=1.49e-2 * _ATM,
    b=1.98154e-3,
    c=5.48064e2 * _ATM,
    alpha=2.91545e-4,
    gamma=7.5e-3,
    source="handbook set (Perry-style BWR table), atm-L-mol-K converted to kPa-m^3-kmol-K",
)

# Cooper & Goldfrank (1967), Hydrocarbon Processing 46(12):141, as printed in Cengel & Boles, Table 3-4.
BWR_COOPER_GOLDFRANK = BWRConstants(
    A0=106.73,
    B0=0.04074,
    C0=8.164e5,
    a=2.54,
    b=0.002328,
    c=7.379e4,
    alpha=1.272e-4,
    gamma=0.0053,
    source="Cooper & Goldfrank (1967), via Cengel & Boles Table 3-4",
)

# The default set was chosen by measured accuracy against CoolProp's reference EOS (Span et al. 2000); see the
# README ("Choice of BWR constants") and tests/test_gas.py.
DEFAULT_BWR = BWR_HANDBOOK

# Ideal-gas isobaric heat capacity of nitrogen, Jacobsen & Stewart (1973) / NBS form:
#   c_p0/R = N1/T^3 + N2/T^2 + N3/T + N4 + N5 T + N6 T^2 + N7 T^3 + N8 u^2 e^u/(e^u - 1)^2,  u = N9/T.
_CP0 = (
    -735.210401157252,
    34.2239980411978,
    -0.557648284567620,
    3.50404228308756,
    -1.73390185081005e-5,
    1.74650849766463e-8,
    -3.56892033544348e-12,
    1.00538722808834,
    3353.4061,
)


#: The temperatures the gas functions accept, K: the range of the ideal-gas heat capacity every model's c_v starts
#: from (Jacobsen & Stewart 1973: 60-2000 K); below it the real-gas equations give negative pressures (BWR at
#: 10 K), above it c_v0 turns negative.
TEMPERATURE_RANGE = (60.0, 2000.0)


def _check_temperature(T) -> None:
    check_range("temperature", T, "K", lower=TEMPERATURE_RANGE[0], upper=TEMPERATURE_RANGE[1], lower_inclusive=True)


def _check_supercritical(T) -> None:
    """The real gases' states: above nitrogen's critical temperature 126.192 K. Below it the equations of state
    hold liquid and two-phase states too, where they give negative or absurd pressures (BWR -31 MPa at 65 K and
    0.002 m^3/kg, the reference equation 87 GPa at 100 K and 0.004 m^3/kg: inside the saturation dome), and the
    charge's Newton solve P(T, v) = P for v has more than one root; a gas spring's nitrogen is never that cold."""
    try:
        check_range("temperature", T, "K", lower=_span.CRITICAL_TEMPERATURE, upper=TEMPERATURE_RANGE[1])
    except ValueError as error:
        raise ValueError(
            f"{error} (the real-gas equations of state are used above nitrogen's critical temperature only: below "
            "it nitrogen can be liquid or two-phase)"
        ) from None


def _check_state(T, v, *, real_gas: bool = False) -> None:
    """A concrete state (T in K, v in m^3/kg): T in `TEMPERATURE_RANGE` (above the critical temperature for the
    real gases, `_check_supercritical`), v > 0, shapes that broadcast."""
    (_check_supercritical if real_gas else _check_temperature)(T)
    check_positive("specific_volume", v, "m^3/kg")
    check_broadcast(temperature=T, specific_volume=v)


# ---------------------------------------------------------------------------------------------------------------
# Ideal-gas part


def ideal_cv(T):
    """Ideal-gas isochoric heat capacity c_v0(T) = c_p0(T) - R of nitrogen, J/(kg K).

    Jacobsen & Stewart (1973), J. Phys. Chem. Ref. Data 2, 757 (the NBS correlation). Valid 60-2000 K.

    Args:
        T: temperature, K (any shape).

    Examples:
        >>> from hpsjax.gas import ideal_cv
        >>> round(float(ideal_cv(300.0)), 1)  # J/(kg K); CoolProp gives 742.9
        742.2
    """
    _check_temperature(T)
    return ideal_cv_unchecked(jnp.asarray(T))


def _ideal_helmholtz(T, v):
    """a_ideal(T, v) = R [F1(T) - T F2(T) - T ln v], with F1' = c_v0/R and F2' = c_v0/(R T); J/kg.

    The additive constant and the term linear in T are arbitrary (they fix the reference of u and s) and do not
    enter P or c_v.
    """
    n1, n2, n3, n4, n5, n6, n7, n8, n9 = _CP0
    u = n9 / T
    f1 = (
        -n1 / (2 * T**2)
        - n2 / T
        + n3 * jnp.log(T)
        + (n4 - 1.0) * T
        + n5 * T**2 / 2
        + n6 * T**3 / 3
        + n7 * T**4 / 4
        + n8 * n9 / jnp.expm1(u)
    )
    f2 = (
        -n1 / (3 * T**3)
        - n2 / (2 * T**2)
        - n3 / T
        + (n4 - 1.0) * jnp.log(T)
        + n5 * T
        + n6 * T**2 / 2
        + n7 * T**3 / 3
        + n8 * (u / jnp.expm1(u) - jnp.log(-jnp.expm1(-u)))
    )
    return GAS_CONSTANT * (f1 - T * f2 - T * jnp.log(v))


def ideal_pressure(T, v):
    """Ideal-gas pressure P = R T / v, Pa.

    Args:
        T: temperature, K.
        v: specific volume, m^3/kg (broadcasts with T).
    """
    _check_state(T, v)
    return GAS_CONSTANT * jnp.asarray(T) / jnp.asarray(v)


def ideal_gamma(T):
    """Ratio of specific heats c_p0/c_v0 of ideal-gas nitrogen at temperature T (1.40 at 293 K)."""
    cv0 = ideal_cv(T)
    return (cv0 + GAS_CONSTANT) / cv0


# ---------------------------------------------------------------------------------------------------------------
# BWR real gas: residual Helmholtz energy and its closed-form derivatives


def _molar(constants: BWRConstants):
    """BWR constants with the gas constant, in kPa-m^3-kmol-K units."""
    return constants, UNIVERSAL_GAS_CONSTANT / 1000.0  # kPa m^3/(kmol K)


def _residual_helmholtz(T, v, constants: BWRConstants):
    """a_res(T, v) = int_0^rho (P - rho R T)/rho^2 drho of the BWR equation, J/kg.

    With molar density rho = 1/(M v) (kmol/m^3):
        a_res = (B0 R T - A0 - C0/T^2) rho + (b R T - a) rho^2/2 + a alpha rho^5/5
                + c/(gamma T^2) [1 - (1 + gamma rho^2/2) exp(-gamma rho^2)]
    """
    k, ru = _molar(constants)
    rho = 1.0 / (MOLAR_MASS * v)  # kmol/m^3
    g = k.gamma * rho**2
    molar = (
        (k.B0 * ru * T - k.A0 - k.C0 / T**2) * rho
        + (k.b * ru * T - k.a) * rho**2 / 2
        + k.a * k.alpha * rho**5 / 5
        + k.c / (k.gamma * T**2) * (-jnp.expm1(-g) - g / 2 * jnp.exp(-g))
    )
    return molar * 1000.0 / MOLAR_MASS  # kJ/kmol -> J/kg


def helmholtz_energy(T, v, constants: BWRConstants = DEFAULT_BWR):
    """Specific Helmholtz free energy of BWR nitrogen, a = a_ideal + a_residual, J/kg (arbitrary reference).

    Args:
        T: temperature, K.
        v: specific volume, m^3/kg.
        constants: BWR constant set.
    """
    _check_state(T, v, real_gas=True)
    T, v = jnp.asarray(T), jnp.asarray(v)
    return _ideal_helmholtz(T, v) + _residual_helmholtz(T, v, constants)


def _bwr_pressure(T, v, k: BWRConstants):
    _, ru = _molar(k)
    rho = 1.0 / (MOLAR_MASS * v)
    e = jnp.exp(-k.gamma * rho**2)
    molar_residual = (
        (k.B0 * ru * T - k.A0 - k.C0 / T**2) * rho**2
        + (k.b * ru * T - k.a) * rho**3
        + k.a * k.alpha * rho**6
        + k.c * rho**3 / T**2 * (1 + k.gamma * rho**2) * e
    )
    return GAS_CONSTANT * T / v + 1000.0 * molar_residual


def _bwr_dpdt(T, v, k: BWRConstants):
    _, ru = _molar(k)
    rho = 1.0 / (MOLAR_MASS * v)
    e = jnp.exp(-k.gamma * rho**2)
    molar_residual = (
        (k.B0 * ru + 2 * k.C0 / T**3) * rho**2
        + k.b * ru * rho**3
        - 2 * k.c * rho**3 / T**3 * (1 + k.gamma * rho**2) * e
    )
    return GAS_CONSTANT / v + 1000.0 * molar_residual


def _bwr_cv_residual(T, v, k: BWRConstants):
    rho = 1.0 / (MOLAR_MASS * v)
    g = k.gamma * rho**2
    molar = 6 / T**3 * (k.C0 * rho - k.c / k.gamma * (-jnp.expm1(-g) - g / 2 * jnp.exp(-g)))
    return molar * 1000.0 / MOLAR_MASS


def _ideal_cv_fast(T, inv_T):
    """c_v0(T) of Jacobsen & Stewart (`ideal_cv`) with one exponential and one division (Horner form), J/(kg K).

    The Einstein term u^2 e^u/(e^u - 1)^2 is written w u^2/(1 - w)^2 with w = e^(-u): no overflow, and no
    cancellation in 1 - w for u = n9/T >= 1.7 (T <= 2000 K, the correlation's range).
    """
    n1, n2, n3, n4, n5, n6, n7, n8, n9 = _CP0
    u = n9 * inv_T
    w = jnp.exp(-u)
    x = u / (1.0 - w)
    cp0 = ((n1 * inv_T + n2) * inv_T + n3) * inv_T + n4 + ((n7 * T + n6) * T + n5) * T + n8 * w * x * x
    return GAS_CONSTANT * (cp0 - 1.0)


def _bwr_properties(T, inv_T, rho, k: BWRConstants):
    """P (Pa), (dP/dT)_v (Pa/K) and c_v (J/(kg K)) of BWR nitrogen in one pass, from T, 1/T and the molar density
    rho (kmol/m^3): the simulation's hot path. The same closed forms as `_bwr_pressure`, `_bwr_dpdt`,
    `_ideal_cv_fast` + `_bwr_cv_residual`, sharing the powers of rho and 1/T and exp(-gamma rho^2), so that
    one right-hand side costs two exponentials and two divisions (equal to the separate forms to rounding:
    tests/test_gas.py)."""
    _, ru = _molar(k)
    inv_T2 = inv_T * inv_T
    rho2 = rho * rho
    rho3 = rho2 * rho
    g = k.gamma * rho2
    e = jnp.exp(-g)
    c_term = k.c * rho3 * (1.0 + g) * e  # c rho^3 (1 + gamma rho^2) e^(-gamma rho^2)
    molar_pressure = (
        rho * ru * T
        + (k.B0 * ru * T - k.A0 - k.C0 * inv_T2) * rho2
        + (k.b * ru * T - k.a) * rho3
        + k.a * k.alpha * rho3 * rho3
        + c_term * inv_T2
    )
    molar_dpdt = (
        rho * ru + (k.B0 * ru + 2.0 * k.C0 * inv_T2 * inv_T) * rho2 + k.b * ru * rho3 - 2.0 * c_term * inv_T2 * inv_T
    )
    # residual c_v: 6/T^3 [C0 rho - (c/gamma)(1 - (1 + g/2) e^(-g))]; 1 - e^(-g) loses nothing for the
    # densities of a strut (g > 1e-3), and the term vanishes with rho anyway
    molar_cv = 6.0 * inv_T2 * inv_T * (k.C0 * rho - k.c / k.gamma * (1.0 - (1.0 + 0.5 * g) * e))
    cv = _ideal_cv_fast(T, inv_T) + molar_cv * (1000.0 / MOLAR_MASS)
    return 1000.0 * molar_pressure, 1000.0 * molar_dpdt, cv


def bwr_pressure(T, v, constants: BWRConstants = DEFAULT_BWR):
    """BWR pressure of nitrogen, Pa (closed form of P = -(da/dv)_T).

    Args:
        T: temperature, K.
        v: specific volume, m^3/kg (broadcasts with T).
        constants: BWR constant set (default `DEFAULT_BWR`).
    """
    _check_state(T, v, real_gas=True)
    return _bwr_pressure(jnp.asarray(T), jnp.asarray(v), constants)


def bwr_dpdt(T, v, constants: BWRConstants = DEFAULT_BWR):
    """(dP/dT)_v of BWR nitrogen, Pa/K (closed form).

    (dP/dT)_v = R/v + [(B0 R + 2 C0/T^3) rho^2 + b R rho^3 - 2 c rho^3 (1 + gamma rho^2) exp(-gamma rho^2)/T^3]
    """
    _check_state(T, v, real_gas=True)
    return _bwr_dpdt(jnp.asarray(T), jnp.asarray(v), constants)


def bwr_cv(T, v, constants: BWRConstants = DEFAULT_BWR):
    """Real-gas isochoric heat capacity of BWR nitrogen, J/(kg K) (closed form of -T d^2a/dT^2).

    c_v = c_v0(T) + (6/T^3) [C0 rho - (c/gamma)(1 - (1 + gamma rho^2/2) exp(-gamma rho^2))]   (molar, then /M)
    """
    _check_state(T, v, real_gas=True)
    T, v = jnp.asarray(T), jnp.asarray(v)
    return ideal_cv(T) + _bwr_cv_residual(T, v, constants)


def bwr_internal_energy(T, v, constants: BWRConstants = DEFAULT_BWR):
    """Specific internal energy u = a - T (da/dT)_v of BWR nitrogen, J/kg (arbitrary reference)."""
    _check_state(T, v, real_gas=True)
    T, v = jnp.asarray(T, dtype=float), jnp.asarray(v, dtype=float)

    def a(t):
        return _ideal_helmholtz(t, v) + _residual_helmholtz(t, v, constants)

    a_val, dadt = jax.jvp(a, (T,), (jnp.ones_like(T),))
    return a_val - T * dadt


def _ideal_internal_energy(T):
    """Specific internal energy of the thermally perfect ideal gas, u0(T) = a - T da/dT, J/kg."""
    v = jnp.ones_like(T)
    a_val, dadt = jax.jvp(lambda t: _ideal_helmholtz(t, v), (T,), (jnp.ones_like(T),))
    return a_val - T * dadt


def ideal_cv_unchecked(T):
    """`ideal_cv` without input validation, for use inside traced code."""
    T = jnp.asarray(T)
    return _ideal_cv_fast(T, 1.0 / T)


def _entropy_from_helmholtz(helmholtz, T, v):
    """s = -(da/dT)_v, J/(kg K), by forward-mode differentiation of a(T, v)."""
    T = jnp.asarray(T, dtype=float)
    _, dadt = jax.jvp(lambda t: helmholtz(t, v), (T,), (jnp.ones_like(T),))
    return -dadt


def _specific_volume_at(pressure, T, P):
    """Specific volume with pressure(T, v) = P, by Newton iteration in log v from the ideal-gas guess.

    Differentiable in T and P by the implicit-function theorem (`_newton_in_log`). The isotherms of nitrogen are
    monotone above the critical temperature (126.2 K), and ln P is nearly linear in ln v, so 40 Newton steps from
    v = R T/P converge to rounding.
    """
    log_v = newton_root(lambda log_v: jnp.log(pressure(T, jnp.exp(log_v)) / P), jnp.log(GAS_CONSTANT * T / P), 40)
    return jnp.exp(log_v)


def _solve_specific_volume(pressure, T, P):
    """`_specific_volume_at` elementwise over broadcast T (K) and P (Pa)."""
    T, P = jnp.broadcast_arrays(jnp.asarray(T, dtype=float), jnp.asarray(P, dtype=float))
    return jnp.vectorize(lambda t, p: _specific_volume_at(pressure, t, p))(T, P)


def bwr_specific_volume(T, P, constants: BWRConstants = DEFAULT_BWR):
    """Specific volume of BWR nitrogen at temperature T (K) and pressure P (Pa), m^3/kg.

    Solved by Newton's method; differentiable by the implicit-function theorem (`jax.lax.custom_root`).
    Nitrogen is supercritical above 126.2 K, where the BWR isotherm is monotone, so the root is unique; below it
    (a liquid or a two-phase state) the temperature is refused.
    """
    _check_supercritical(T)
    check_positive("pressure", P, "Pa")
    return _solve_specific_volume(lambda t, w: _bwr_pressure(t, w, constants), T, P)


# ---------------------------------------------------------------------------------------------------------------
# Reference nitrogen (Span et al. 2000): the public functions; the equation is in `hpsjax.reference_nitrogen`


def reference_pressure(T, v):
    """Pressure of nitrogen by the reference equation of Span et al. (2000), Pa: P = rho R T (1 + delta alphar_d).

    Args:
        T: temperature, K.
        v: specific volume, m^3/kg (broadcasts with T).
    """
    _check_state(T, v, real_gas=True)
    return _span._pressure(jnp.asarray(T, dtype=float), jnp.asarray(v, dtype=float))


def reference_dpdt(T, v):
    """(dP/dT)_v of reference nitrogen (Span et al. 2000), Pa/K: rho R (1 + delta alphar_d - delta tau alphar_dt)."""
    _check_state(T, v, real_gas=True)
    return _span._dpdt(jnp.asarray(T, dtype=float), jnp.asarray(v, dtype=float))


def reference_cv(T, v):
    """Isochoric heat capacity of reference nitrogen (Span et al. 2000), J/(kg K): -R tau^2 (alpha0_tt + alphar_tt)."""
    _check_state(T, v, real_gas=True)
    return _span._cv(jnp.asarray(T, dtype=float), jnp.asarray(v, dtype=float))


def reference_properties(T, v) -> dict:
    """Every property of reference nitrogen (Span et al. 2000) at (T, v) from one evaluation of the Helmholtz energy.

    Args:
        T: temperature, K.
        v: specific volume, m^3/kg (broadcasts with T).

    Returns:
        A dict of arrays: `pressure` (Pa), `dpdt` ((dP/dT)_v, Pa/K), `dpdv` ((dP/dv)_T, Pa kg/m^3), `cv` and `cp`
        (J/(kg K)), `speed_of_sound` (m/s), `internal_energy` (J/kg), `entropy` (J/(kg K)) and
        `helmholtz_energy` (J/kg); u, s and a on the reference state of Span et al. (2000), the same as
        CoolProp's default.
    """
    _check_state(T, v, real_gas=True)
    return _span._all(jnp.asarray(T, dtype=float), jnp.asarray(v, dtype=float))


def reference_cp(T, v):
    """Isobaric heat capacity of reference nitrogen (Span et al. 2000), J/(kg K)."""
    return reference_properties(T, v)["cp"]


def reference_speed_of_sound(T, v):
    """Speed of sound of reference nitrogen (Span et al. 2000), m/s: w^2 = (c_p/c_v) (dP/drho)_T."""
    return reference_properties(T, v)["speed_of_sound"]


def reference_entropy(T, v):
    """Specific entropy of reference nitrogen (Span et al. 2000), J/(kg K): s = R (tau alpha_t - alpha)."""
    _check_state(T, v, real_gas=True)
    return _span._entropy(jnp.asarray(T, dtype=float), jnp.asarray(v, dtype=float))


def reference_internal_energy(T, v):
    """Specific internal energy of reference nitrogen (Span et al. 2000), J/kg: u = R T tau alpha_t."""
    _check_state(T, v, real_gas=True)
    return _span._internal_energy(jnp.asarray(T, dtype=float), jnp.asarray(v, dtype=float))


def reference_helmholtz_energy(T, v):
    """Specific Helmholtz energy of reference nitrogen (Span et al. 2000), a = R T (alpha0 + alphar), J/kg."""
    _check_state(T, v, real_gas=True)
    return _span._helmholtz(jnp.asarray(T, dtype=float), jnp.asarray(v, dtype=float))


def reference_specific_volume(T, P):
    """Specific volume of reference nitrogen at temperature T (K) and pressure P (Pa), m^3/kg (Newton, implicit
    gradients, as `bwr_specific_volume`)."""
    _check_supercritical(T)
    check_positive("pressure", P, "Pa")
    return _solve_specific_volume(_span._pressure, T, P)


# ---------------------------------------------------------------------------------------------------------------
# Equations of state behind one interface (mass basis, unchecked: for traced code)


class _IdealGas:
    """The thermally perfect ideal gas: P = R T/v, c_v = c_v0(T) (Jacobsen & Stewart 1973)."""

    name = "ideal"
    is_real_gas = False

    def pressure(self, gas, T, v):
        return GAS_CONSTANT * T / v

    def properties(self, gas, T, inv_T, density):
        """P (Pa), (dP/dT)_v (Pa/K) and c_v (J/(kg K)) from T, 1/T and the density m/V (kg/m^3)."""
        rho_r = GAS_CONSTANT * density
        return rho_r * T, rho_r, _ideal_cv_fast(T, inv_T)

    def cv(self, gas, T, v):
        return ideal_cv_unchecked(T)

    def dpdt(self, gas, T, v):
        return GAS_CONSTANT / v

    def isothermal_free_energy(self, gas, T, v):
        """a(T, v) less a function of T alone, J/kg: the energy of a charge held at T."""
        return -GAS_CONSTANT * T * jnp.log(v)

    def internal_energy(self, gas, T, v):
        return _ideal_internal_energy(jnp.asarray(T, dtype=float))

    def entropy(self, gas, T, v):
        return _entropy_from_helmholtz(_ideal_helmholtz, T, v)

    def specific_volume(self, gas, T, P):
        return GAS_CONSTANT * T / P


class _BWRGas:
    """The Benedict-Webb-Rubin real gas with the model's constant set (module docstring)."""

    name = "bwr"
    is_real_gas = True

    def pressure(self, gas, T, v):
        return _bwr_pressure(T, v, gas.constants)

    def properties(self, gas, T, inv_T, density):
        return _bwr_properties(T, inv_T, density * (1.0 / MOLAR_MASS), gas.constants)

    def cv(self, gas, T, v):
        return ideal_cv_unchecked(T) + _bwr_cv_residual(T, v, gas.constants)

    def dpdt(self, gas, T, v):
        return _bwr_dpdt(T, v, gas.constants)

    def isothermal_free_energy(self, gas, T, v):
        return _residual_helmholtz(T, v, gas.constants) - GAS_CONSTANT * T * jnp.log(v)

    def internal_energy(self, gas, T, v):
        return bwr_internal_energy(T, v, gas.constants)

    def entropy(self, gas, T, v):
        return _entropy_from_helmholtz(lambda t, w: helmholtz_energy(t, w, gas.constants), T, v)

    def specific_volume(self, gas, T, P):
        return _solve_specific_volume(lambda t, w: _bwr_pressure(t, w, gas.constants), T, P)


class _ReferenceGas:
    """Reference nitrogen, Span et al. (2000) (`hpsjax.reference_nitrogen`)."""

    name = "reference"
    is_real_gas = True

    def pressure(self, gas, T, v):
        return _span._pressure(T, v)

    def properties(self, gas, T, inv_T, density):
        return _span._properties(T, inv_T, density)

    def cv(self, gas, T, v):
        return _span._cv(T, v)

    def dpdt(self, gas, T, v):
        return _span._dpdt(T, v)

    def isothermal_free_energy(self, gas, T, v):
        # R T ln(delta) is the only part of alpha0 that depends on v
        return _span._residual_helmholtz(T, v) - _span.GAS_CONSTANT * T * jnp.log(v)

    def internal_energy(self, gas, T, v):
        return _span._internal_energy(T, v)

    def entropy(self, gas, T, v):
        return _span._entropy(T, v)

    def specific_volume(self, gas, T, P):
        return _solve_specific_volume(_span._pressure, T, P)


# ---------------------------------------------------------------------------------------------------------------
# Thermal processes behind one interface: how the gas temperature evolves and what energy the charge stores


class _Isothermal:
    """T stays at the ambient temperature T_a (instant heat exchange); the charge stores its free energy."""

    name = "isothermal"

    def pressure(self, gas, eos, mass, volume, temperature):
        return eos.pressure(gas, gas.ambient_temperature, volume / mass)

    def pressure_and_heating(self, gas, eos, mass, volume, temperature):
        return (self.pressure(gas, eos, mass, volume, temperature), jnp.zeros_like(jnp.asarray(volume * temperature)))

    def heating_rate(self, gas, temperature):
        return jnp.zeros_like(jnp.asarray(temperature, dtype=float))

    def heat_flow(self, gas, eos, mass, volume, temperature):
        return jnp.zeros_like(jnp.asarray(volume * temperature))

    def stored_energy(self, gas, eos, mass, volume, temperature):
        return mass * eos.isothermal_free_energy(gas, gas.ambient_temperature, volume / mass)


class _Polytropic:
    """P V^n constant: dT/dt = -(n - 1) T (dV/dt)/V with the ideal gas; the charge stores m R T/(n - 1)."""

    name = "polytropic"

    def pressure(self, gas, eos, mass, volume, temperature):
        return eos.pressure(gas, temperature, volume / mass)

    def pressure_and_heating(self, gas, eos, mass, volume, temperature):
        inv_volume = 1.0 / volume
        return (GAS_CONSTANT * temperature * mass * inv_volume, -(gas.exponent() - 1.0) * temperature * inv_volume)

    def heating_rate(self, gas, temperature):
        return jnp.zeros_like(jnp.asarray(temperature, dtype=float))

    def heat_flow(self, gas, eos, mass, volume, temperature):
        return jnp.zeros_like(jnp.asarray(volume * temperature))

    def stored_energy(self, gas, eos, mass, volume, temperature):
        return mass * GAS_CONSTANT * temperature / (gas.exponent() - 1.0)


class _EnergyEquation:
    """The energy equation with Newtonian heat transfer to the wall (Els 2006, Eq. 2-6); the charge stores m u."""

    name = "energy equation"

    def pressure(self, gas, eos, mass, volume, temperature):
        return eos.pressure(gas, temperature, volume / mass)

    def pressure_and_heating(self, gas, eos, mass, volume, temperature):
        inv_volume = 1.0 / volume
        pressure, dpdt, cv = eos.properties(gas, temperature, 1.0 / temperature, mass * inv_volume)
        return pressure, -temperature * dpdt / (mass * cv)

    def heating_rate(self, gas, temperature):
        return (gas.ambient_temperature - temperature) * (1.0 / gas.thermal_time_constant)

    def heat_flow(self, gas, eos, mass, volume, temperature):
        cv = eos.cv(gas, temperature, volume / mass)
        return mass * cv * (gas.ambient_temperature - temperature) / gas.thermal_time_constant

    def stored_energy(self, gas, eos, mass, volume, temperature):
        return mass * eos.internal_energy(gas, temperature, volume / mass)


class _GasLaw(NamedTuple):
    """One gas-spring model: an equation of state and a thermal process."""

    eos: object
    process: object


_IDEAL, _BWR, _REFERENCE = _IdealGas(), _BWRGas(), _ReferenceGas()
_ISOTHERMAL, _POLYTROPIC, _ENERGY = _Isothermal(), _Polytropic(), _EnergyEquation()

# The seven models: the five of van der Westhuizen & Els (2015) and the reference equation with either process.
_MODELS = {
    "ideal-isothermal": _GasLaw(_IDEAL, _ISOTHERMAL),
    "ideal-adiabatic": _GasLaw(_IDEAL, _POLYTROPIC),
    "ideal-ee": _GasLaw(_IDEAL, _ENERGY),
    "bwr": _GasLaw(_BWR, _ISOTHERMAL),
    "bwr-ee": _GasLaw(_BWR, _ENERGY),
    "reference": _GasLaw(_REFERENCE, _ISOTHERMAL),
    "reference-ee": _GasLaw(_REFERENCE, _ENERGY),
}
GAS_MODELS = tuple(_MODELS)


@_pytree.parameters
@dataclasses.dataclass(frozen=True)
class GasModel:
    """A gas-spring model selected by name, with its thermal parameters.

    The gas state is (mass m in kg, volume V in m^3, temperature T in K). Each model is an equation of state
    (ideal gas, BWR, or the reference equation of Span et al. 2000) with a thermal process. All models give
    P(m, V, T); the temperature rate is zero for the isothermal models (`ideal-isothermal`, `bwr`, `reference`:
    T stays at the ambient temperature), the polytropic law for `ideal-adiabatic`,
    dT/dt = -(n - 1) T (dV/dt)/V, i.e. P V^n constant from the initial state, and the energy equation for the
    `-ee` models (Els 2006, Eq. 2-6):

        dT/dt = (T_a - T)/tau - (T/c_v) (dP/dT)_v dv/dt,      v = V/m,

    with c_v = c_v0(T) and (dP/dT)_v = R/v for `ideal-ee`, and the real-gas forms for `bwr-ee` and
    `reference-ee`. The first term is Newtonian heat transfer to the accumulator wall at T_a with thermal time
    constant tau = m c_v/(h A).

    Construction by name checks the parameters; the pytrees JAX builds (gradients, tangents, `vmap` batches) are
    not checked (`hpsjax._pytree`).

    Attributes:
        name: one of `GAS_MODELS` (static).
        thermal_time_constant: tau, s (Els 1993: about 6 s for the 4S4 accumulators).
        ambient_temperature: wall and charging temperature T_a, K.
        polytropic_exponent: n for `ideal-adiabatic`; `None` takes c_p0/c_v0 at T_a (1.40).
        constants: BWR constant set (static).

    Examples:
        Charge 0.4 L of nitrogen to 3.1 MPa at T_a, then compress it to 0.2 L at the same temperature:

        >>> from hpsjax.gas import GasModel
        >>> gas = GasModel("bwr-ee")
        >>> mass = gas.charge_mass(3.1e6, 0.4e-3)  # kg
        >>> round(float(mass) * 1e3, 2)  # g
        14.33
        >>> round(float(gas.pressure(mass, 0.2e-3, 293.15)) / 1e6, 2)  # MPa: a little more than twice
        6.2
    """

    name: str = dataclasses.field(default="bwr-ee", metadata={"static": True})
    thermal_time_constant: float = 6.0  # s
    ambient_temperature: float = 293.15  # K
    polytropic_exponent: float | None = None  # (dimensionless)
    constants: BWRConstants = dataclasses.field(default=DEFAULT_BWR, metadata={"static": True})

    def __post_init__(self):
        check_choice("gas_model", self.name, GAS_MODELS)
        check_positive("thermal_time_constant", self.thermal_time_constant, "s")
        check_range("ambient_temperature", self.ambient_temperature, "K", lower=150.0, upper=600.0)
        if self.polytropic_exponent is not None:
            check_range(
                "polytropic_exponent",
                self.polytropic_exponent,
                "(dimensionless)",
                lower=1.0,
                upper=2.0,
                lower_inclusive=True,
            )

    @property
    def _law(self) -> _GasLaw:
        return _MODELS[self.name]

    def _check_charge(self, mass, volume, temperature, **others) -> None:
        """Refuse a concrete gas state outside the model's domain, before any computation: mass m (kg) and volume
        V (m^3) > 0, T (K) in `TEMPERATURE_RANGE`, above the critical temperature for the real gases (not for the
        isothermal models, which hold T at T_a), and arguments that broadcast together (`others`: more arrays by
        name)."""
        check_positive("mass", mass, "kg")
        check_positive("volume", volume, "m^3")
        if not self.is_isothermal:
            (_check_supercritical if self.is_real_gas else _check_temperature)(temperature)
        check_broadcast(mass=mass, volume=volume, temperature=temperature, **others)

    @property
    def equation_of_state(self) -> str:
        """The equation of state: "ideal", "bwr" or "reference"."""
        return self._law.eos.name

    @property
    def is_real_gas(self) -> bool:
        return self._law.eos.is_real_gas

    @property
    def has_energy_equation(self) -> bool:
        return self._law.process is _ENERGY

    @property
    def is_isothermal(self) -> bool:
        return self._law.process is _ISOTHERMAL

    def exponent(self):
        """Polytropic exponent n of `ideal-adiabatic` (defaults to the ratio of specific heats at T_a)."""
        if self.polytropic_exponent is not None:
            return self.polytropic_exponent
        return ideal_gamma(self.ambient_temperature)

    def pressure(self, mass, volume, temperature):
        """Gas pressure P(m, V, T), Pa. The isothermal models ignore T and use the ambient temperature.

        Concrete arguments are checked: m > 0 kg, V > 0 m^3, T in `TEMPERATURE_RANGE` K (models that use it),
        shapes that broadcast (`ValueError` naming the parameter).
        """
        self._check_charge(mass, volume, temperature)
        return self._law.process.pressure(self, self._law.eos, mass, volume, temperature)

    def temperature_rate(self, mass, volume, temperature, volume_rate):
        """dT/dt of the gas, K/s, for a volume rate dV/dt (m^3/s): (T_a - T)/tau - T (dP/dT)_v/(m c_v) dV/dt for
        the `-ee` models, -(n - 1) T/V dV/dt for `ideal-adiabatic`, 0 for the isothermal ones."""
        check_range("volume_rate", volume_rate, "m^3/s")
        self._check_charge(mass, volume, temperature, volume_rate=volume_rate)
        return self.heating_rate(temperature) + self.pressure_and_heating(mass, volume, temperature)[1] * volume_rate

    def pressure_and_heating(self, mass, volume, temperature):
        """The gas pressure P (Pa) and the adiabatic heating coefficient h (K/m^3) in one pass, for the
        right-hand side: dT/dt = (T_a - T)/tau + h dV/dt for the `-ee` models, h dV/dt for `ideal-adiabatic`,
        0 for the isothermal ones (`temperature_rate` is the same equation written out).

        h = -T (dP/dT)_v/(m c_v) (energy equation), -(n - 1) T/V (polytropic), 0 (isothermal).
        """
        self._check_charge(mass, volume, temperature)
        return self._law.process.pressure_and_heating(self, self._law.eos, mass, volume, temperature)

    def heating_rate(self, temperature):
        """The wall heat term of the energy equation, (T_a - T)/tau, K/s (0 without the energy equation)."""
        if not self.is_isothermal:
            (_check_supercritical if self.is_real_gas else _check_temperature)(temperature)
        return self._law.process.heating_rate(self, temperature)

    def heat_flow(self, mass, volume, temperature):
        """Heat flow from the wall into the gas, W: m c_v (T_a - T)/tau for the `-ee` models, else 0.

        For the isothermal and polytropic models the heat exchanged is implicit in the process; see
        `stored_energy`.
        """
        self._check_charge(mass, volume, temperature)
        return self._law.process.heat_flow(self, self._law.eos, mass, volume, temperature)

    def stored_energy(self, mass, volume, temperature):
        """Energy function E of the gas charge, J, with dE/dt = -P dV/dt + heat_flow (arbitrary reference).

        Internal energy m u for the `-ee` models; m R T/(n - 1) for the polytropic model; the Helmholtz free energy
        m a(T_a, v) for the isothermal models (work at constant temperature changes a, not u).
        """
        self._check_charge(mass, volume, temperature)
        return self._law.process.stored_energy(self, self._law.eos, mass, volume, temperature)

    def specific_volume(self, pressure, temperature=None):
        """Specific volume at pressure P (Pa) and temperature T (K; default ambient), m^3/kg, of the model's
        equation of state (Newton with implicit gradients for the real gases)."""
        T = self.ambient_temperature if temperature is None else temperature
        check_positive("pressure", pressure, "Pa")
        # the real gases' Newton solve has one root only above the critical temperature
        (_check_supercritical if self.is_real_gas else _check_temperature)(T)
        check_broadcast(pressure=pressure, temperature=T)
        return self._law.eos.specific_volume(self, T, pressure)

    def charge_mass(self, static_pressure, static_volume):
        """Gas mass m = V_s / v(T_a, P_s) of a charge with gas volume V_s (m^3) at pressure P_s (Pa), kg.

        Differentiable with respect to both arguments (implicit-function gradient through the Newton solve).
        """
        check_positive("static_pressure", static_pressure, "Pa")
        check_positive("static_volume", static_volume, "m^3")
        check_broadcast(static_pressure=static_pressure, static_volume=static_volume)
        return static_volume / self.specific_volume(static_pressure)

    def eos_pressure(self, temperature, specific_volume):
        """Pressure of the model's equation of state at (T, v), Pa, whatever its thermal process (the isothermal
        models' `pressure` holds T at T_a; this does not)."""
        _check_state(temperature, specific_volume, real_gas=self.is_real_gas)
        return self._law.eos.pressure(
            self, jnp.asarray(temperature, dtype=float), jnp.asarray(specific_volume, dtype=float)
        )

    def specific_entropy(self, temperature, specific_volume):
        """Specific entropy s(T, v) = -(da/dT)_v of the model's equation of state, J/(kg K) (arbitrary reference)."""
        _check_state(temperature, specific_volume, real_gas=self.is_real_gas)
        return self._law.eos.entropy(
            self, jnp.asarray(temperature, dtype=float), jnp.asarray(specific_volume, dtype=float)
        )

    def isentropic_temperature(self, temperature, specific_volume, new_specific_volume, iterations: int = 12):
        """Temperature after a reversible adiabatic change of specific volume from (T_1, v_1) to v, K, of the
        model's equation of state: s(T, v) = s(T_1, v_1) by Newton's method on (ds/dT)_v = c_v/T from the
        ideal-gas guess T_1 (v_1/v)^0.4 (the tau -> infinity limit of the `-ee` models).

        Args:
            temperature: T_1, K.
            specific_volume: v_1, m^3/kg.
            new_specific_volume: v, m^3/kg (broadcasts).
            iterations: Newton steps (12 converge to rounding over the strut's envelope).
        """
        _check_state(temperature, specific_volume, real_gas=self.is_real_gas)
        check_positive("new_specific_volume", new_specific_volume, "m^3/kg")
        check_broadcast(
            temperature=temperature, specific_volume=specific_volume, new_specific_volume=new_specific_volume
        )
        eos = self._law.eos
        T1, v1, v = jnp.broadcast_arrays(
            *(jnp.asarray(a, dtype=float) for a in (temperature, specific_volume, new_specific_volume))
        )
        s1 = eos.entropy(self, T1, v1)

        def newton(_, T):
            return T - (eos.entropy(self, T, v) - s1) * T / eos.cv(self, T, v)

        return jax.lax.fori_loop(0, iterations, newton, T1 * (v1 / v) ** 0.4)

    def heat_capacity_ratio(self, temperature, specific_volume):
        """gamma = c_p/c_v of the model's equation of state at (T, v): c_p = c_v + T (dP/dT)_v^2/(-(dP/dv)_T),
        with (dP/dv)_T by forward-mode differentiation of the pressure (c_p0/c_v0 for the ideal gas)."""
        _check_state(temperature, specific_volume, real_gas=self.is_real_gas)
        eos = self._law.eos
        T = jnp.asarray(temperature, dtype=float)
        v = jnp.broadcast_to(jnp.asarray(specific_volume, dtype=float), jnp.shape(T + specific_volume))
        T = jnp.broadcast_to(T, v.shape)
        cv = eos.cv(self, T, v)
        dpdt = eos.dpdt(self, T, v)
        _, dpdv = jax.jvp(lambda w: eos.pressure(self, T, w), (v,), (jnp.ones_like(v),))
        return (cv + T * dpdt**2 / (-dpdv)) / cv


def gas_model(name: str, **parameters) -> GasModel:
    """Build a `GasModel` by name (one of `GAS_MODELS`)."""
    return GasModel(name=name, **parameters)


def polytropic_spring_rate(exponent, pressure, volume, piston_area):
    """Linearised rate of a gas spring under a piston, k = n p A^2 / V, N/m.

    From p V^n = const: dp/dx = n p A / V for a compression x that sweeps A x out of the gas volume V, and the
    force p A gives k = n p A^2/V (Meller 1987; Els 2006, Eq. 2-2). n = 1 isothermal, c_p/c_v (1.40) adiabatic
    ideal gas; the real gas's isentropic rate is `isentrope`'s slope instead.

    Args:
        exponent: polytropic exponent n (-).
        pressure: absolute gas pressure p, Pa.
        volume: gas volume V, m^3.
        piston_area: piston area A, m^2.
    """
    check_range("exponent", exponent, "(-)", lower=0.0, upper=10.0)
    check_positive("pressure", pressure, "Pa")
    check_positive("volume", volume, "m^3")
    check_positive("piston_area", piston_area, "m^2")
    return exponent * pressure * piston_area**2 / volume


def isentrope(model: GasModel, pressure, temperature, volume_ratio):
    """End state of a fast compression of a gas charge by the volume ratio V1/V2, in the model's own law.

    A full stroke takes a fraction of a second, far below the thermal time constant (seconds), so the models
    with an energy equation (`ideal-ee`, `bwr-ee`, `reference-ee`) follow their isentrope: the specific entropy
    s = -(da/dT)_v of the model's Helmholtz energy (its equation of state's: ideal gas, BWR or Span et al. 2000)
    is the same at the end state (T2, v2 = v1 V2/V1) as at the start (T1, v1), solved for T2 by
    Newton's method (ds/dT = c_v/T > 0) with implicit-function gradients (`jax.lax.custom_root`); then
    P2 = P(T2, v2). `ideal-adiabatic` has its polytropic law, P2 = P1 (V1/V2)^n, T2 = T1 (V1/V2)^(n - 1); the
    isothermal models (`ideal-isothermal`, `bwr`, `reference`) stay at the ambient temperature, P2 = P(T_a, v2).

    Args:
        model: the gas model (its constants, exponent and ambient temperature are used).
        pressure: P1, Pa (any shape; broadcasts with the other arguments).
        temperature: T1, K (ignored by the isothermal models, which sit at the ambient temperature).
        volume_ratio: V1/V2 (> 1 for a compression), dimensionless.

    Returns:
        (P2 in Pa, T2 in K). Differentiable in every argument.

    Raises:
        ValueError: for concrete arguments, naming `volume_ratio`, when the end state leaves the gas model's range:
            T2 outside `TEMPERATURE_RANGE` for the models with an energy equation (above 2000 K the ideal-gas heat
            capacity correlation of every model turns negative, the entropy is no longer monotone in T, and a
            strong compression has no end state: Newton's method gives NaN), P2 above the reference equation's
            2200 MPa for the real gases, or an end state that is not finite. Under `jit` these are not checked.
    """
    return _isentrope(model, pressure, temperature, volume_ratio)


def _isentrope(model: GasModel, pressure, temperature, volume_ratio, *, check_end: bool = True):
    """`isentrope`; with `check_end=False` an end state beyond the model's range is returned, not refused (for a
    penalty that must stay finite, e.g. `hpsjax.design.full_stroke_pressure` near a used-up charge, whose
    warnings say so)."""
    if not isinstance(model, GasModel):
        raise TypeError(f'model = {model!r:.60} is not an hpsjax.gas.GasModel: expected e.g. GasModel("bwr-ee")')
    check_positive("pressure", pressure, "Pa")
    check_positive("volume_ratio", volume_ratio, "(dimensionless)")
    check_broadcast(pressure=pressure, temperature=temperature, volume_ratio=volume_ratio)
    p1, t1, ratio = jnp.broadcast_arrays(*(jnp.asarray(x, dtype=float) for x in (pressure, temperature, volume_ratio)))
    if model.is_isothermal:
        t_a = jnp.broadcast_to(jnp.asarray(model.ambient_temperature, dtype=float), p1.shape)
        v2 = model.specific_volume(p1, t_a) / ratio
        end = model._law.eos.pressure(model, t_a, v2), t_a
        if check_end:
            _check_end_state(model, (p1, t_a, ratio), end)
        return end
    if not model.has_energy_equation:
        n = model.exponent()
        end = p1 * ratio**n, t1 * ratio ** (n - 1.0)
        if check_end:
            _check_end_state(model, (p1, t1, ratio), end)
        return end
    check_positive("temperature", temperature, "K")
    eos = model._law.eos

    def end_temperature(t_start, v_start, r):
        v_end = v_start / r
        s_start = eos.entropy(model, t_start, v_start)
        # start from the ideal gas with constant gamma at T1; ds/dT = c_v/T > 0 makes the root unique
        log_t0 = jnp.log(t_start) + (ideal_gamma(t_start) - 1.0) * jnp.log(r)
        log_t = newton_root(lambda log_t: eos.entropy(model, jnp.exp(log_t), v_end) - s_start, log_t0, 30)
        t_end = jnp.exp(log_t)
        return eos.pressure(model, t_end, v_end), t_end

    v1 = model.specific_volume(p1, t1)
    if check_end:
        _check_end_temperature(model, (p1, t1, ratio), v1)
    end = jnp.vectorize(end_temperature)(t1, v1, ratio)
    if check_end:
        _check_end_state(model, (p1, t1, ratio), end)
    return end


def _model_range(model: GasModel) -> str:
    """The end states `isentrope` accepts for the model, in words."""
    limits = []
    if model.has_energy_equation:
        low, high = _temperature_range(model)
        limits.append(f"T in [{low:g}, {high:g}] K")
    if model.is_real_gas:
        limits.append(f"P up to {_span.MAXIMUM_PRESSURE:g} Pa (the reference equation's range)")
    return " and ".join(limits) if limits else "finite"


def _temperature_range(model: GasModel) -> tuple[float, float]:
    """The temperatures of the model's states, K: `TEMPERATURE_RANGE`, from the critical temperature up for the
    real gases (`_check_supercritical`)."""
    return (_span.CRITICAL_TEMPERATURE if model.is_real_gas else TEMPERATURE_RANGE[0]), TEMPERATURE_RANGE[1]


def _refuse_volume_ratio(model: GasModel, start, bad, ends) -> None:
    """Raise `ValueError` naming `volume_ratio` at the first offending entry (`bad`) of `start` = (P1, T1, ratio);
    `ends(i)` says where that compression ends."""
    if not np.any(bad):
        return
    p1, t1, ratio = start
    i = np.flatnonzero(bad)[0]
    raise ValueError(
        f"volume_ratio = {float(ratio.flat[i])!r} (dimensionless) is outside the allowed range of the {model.name!r} "
        f"compression from P1 = {float(p1.flat[i]):g} Pa, T1 = {float(t1.flat[i]):g} K: it ends {ends(i)}, and the end "
        f"state must stay in the gas model's range ({_model_range(model)}); a ratio nearer 1 keeps it there"
    )


@jax.jit
def _entropy_bracket(model: GasModel, t1, v1, ratio):
    """s(T1, v1), and s(T_min, v2), s(T_max, v2) at the end volume v2 = v1/ratio, J/(kg K) (jitted: one compilation
    instead of dozens of eager ones)."""
    eos = model._law.eos
    v2 = v1 / ratio
    low, high = (eos.entropy(model, jnp.full_like(t1, t), v2) for t in _temperature_range(model))
    return eos.entropy(model, t1, v1), low, high


def _check_end_temperature(model: GasModel, start, v1) -> None:
    """Refuse a concrete compression of a model with an energy equation whose end temperature leaves its
    temperature range (`_temperature_range`), before the Newton solve: s(T, v2) increases with T (ds/dT = c_v/T > 0
    inside the range), so the root T2 of s(T2, v2) = s(T1, v1) lies in [T_min, T_max] exactly when
    s(T_min, v2) <= s1 <= s(T_max, v2). Above T_max the ideal-gas heat capacity correlation turns negative,
    s(T, v2) stops increasing, a strong compression has no root, and Newton's method gives NaN."""
    if not is_concrete((start, v1)):
        return
    p1, t1, ratio, v1 = jnp.broadcast_arrays(*(jnp.asarray(x, dtype=float) for x in (*start, v1)))
    s1, low, high = (np.asarray(s) for s in _entropy_bracket(model, t1, v1, ratio))
    above, below = ~(high >= s1), ~(low <= s1)  # NaN counts as outside
    _refuse_volume_ratio(
        model,
        tuple(np.asarray(x) for x in (p1, t1, ratio)),
        above | below,
        lambda i: f"{'above' if above.flat[i] else 'below'} {_temperature_range(model)[1 if above.flat[i] else 0]:g} K",
    )


def _check_end_state(model: GasModel, start, end) -> None:
    """Raise `ValueError` naming `volume_ratio` when a concrete `isentrope` ends outside the model's range."""
    if not is_concrete((start, end)):
        return
    p1, t1, ratio, p2, t2 = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (*start, *end)))
    bad = ~(np.isfinite(p2) & np.isfinite(t2))
    if model.has_energy_equation:
        low, high = _temperature_range(model)
        bad |= (t2 < low) | (t2 > high)
    if model.is_real_gas:
        bad |= p2 > _span.MAXIMUM_PRESSURE
    _refuse_volume_ratio(
        model,
        (p1, t1, ratio),
        bad,
        lambda i: f"at T2 = {float(t2.flat[i]):.6g} K, P2 = {float(p2.flat[i]):.6g} Pa",
    )


__all__ = [
    "BWR_COOPER_GOLDFRANK",
    "BWR_HANDBOOK",
    "DEFAULT_BWR",
    "GAS_CONSTANT",
    "GAS_MODELS",
    "TEMPERATURE_RANGE",
    "MOLAR_MASS",
    "STANDARD_ATMOSPHERE",
    "BWRConstants",
    "GasModel",
    "bwr_cv",
    "bwr_dpdt",
    "bwr_internal_energy",
    "bwr_pressure",
    "bwr_specific_volume",
    "gas_model",
    "helmholtz_energy",
    "ideal_cv",
    "ideal_gamma",
    "ideal_pressure",
    "isentrope",
    "polytropic_spring_rate",
    "reference_cp",
    "reference_cv",
    "reference_dpdt",
    "reference_entropy",
    "reference_helmholtz_energy",
    "reference_internal_energy",
    "reference_pressure",
    "reference_properties",
    "reference_specific_volume",
    "reference_speed_of_sound",
]
