"""Reference nitrogen: the Span, Lemmon, Jacobsen, Wagner & Yokozeki (2000) equation of state, in JAX.

Span, R., Lemmon, E. W., Jacobsen, R. T., Wagner, W. & Yokozeki, A. (2000), "A reference equation of state for the
thermodynamic properties of nitrogen for temperatures from 63.151 to 1000 K and pressures to 2200 MPa",
J. Phys. Chem. Ref. Data 29(6), 1361-1433. The same equation is CoolProp's `Nitrogen` (HEOS backend); the
coefficients below are transcribed from CoolProp's fluid file `dev/fluids/Nitrogen.json` (identical to those in
the CoolProp 8.1 package, which the tests use as the oracle), reducing density 11.1839 mol/dm^3 as published.

The reduced Helmholtz energy alpha = a/(R T) of delta = rho/rho_c and tau = T_c/T is

    alpha = alpha0 + alphar,
    alpha0 = ln(delta) + a1 + a2 tau + 2.5 ln(tau) + a4/tau + a5/tau^2 + a6/tau^3 + a7 ln(1 - exp(-a8 tau)),
    alphar = sum_{i=1..6}   n_i delta^d_i tau^t_i
           + sum_{i=7..32}  n_i delta^d_i tau^t_i exp(-delta^l_i)
           + sum_{i=33..36} n_i delta^d_i tau^t_i exp(-eta_i (delta - 1)^2 - beta_i (tau - gamma_i)^2),

and every property follows from it (mass basis, R = 8.31451 J/(mol K) / 28.01348 g/mol, Span et al. 2000):

    P = rho R T (1 + delta alphar_d)
    (dP/dT)_rho = rho R (1 + delta alphar_d - delta tau alphar_dt)
    (dP/drho)_T = R T (1 + 2 delta alphar_d + delta^2 alphar_dd)
    c_v = -R tau^2 (alpha0_tt + alphar_tt),    c_p = c_v + T (dP/dT)_rho^2 / (rho^2 (dP/drho)_T)
    w^2 = (c_p/c_v) (dP/drho)_T,    u = R T tau (alpha0_t + alphar_t),    s = R (tau alpha_t - alpha).

The derivatives are written in closed form, term by term (each term's derivative is the term times a polynomial
in delta^l, tau and delta); the tests check them against JAX autodiff of `reference_helmholtz_energy` and the
whole against CoolProp. The powers tau^t use t = k/8 only, so they are built from tau^(1/8) = sqrt(sqrt(sqrt(tau)))
by multiplication: no logarithm, and finite gradients for every tau > 0. The equation is valid 63.151-1000 K to
2200 MPa (Span et al. 2000); the strut's envelope is 200-500 K and 0.05-80 MPa.

Inside the equation's range the uncertainty in density is 0.02 % up to 523 K and 12 MPa, in the heat capacities
0.3-0.8 % (Span et al. 2000): "reference" here means the best-known equation, not exact nitrogen.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

MOLAR_GAS_CONSTANT = 8.31451  # J/(mol K), the value Span et al. (2000) fitted with
MOLAR_MASS = 28.01348e-3  # kg/mol
GAS_CONSTANT = MOLAR_GAS_CONSTANT / MOLAR_MASS  # J/(kg K), 296.8039
CRITICAL_TEMPERATURE = 126.192  # K (the reducing temperature)
CRITICAL_DENSITY = 11183.9 * MOLAR_MASS  # kg/m^3 (11.1839 mol/dm^3, the reducing density)
MAXIMUM_PRESSURE = 2200e6  # Pa, the top of the equation's range (Span et al. 2000)

# Ideal-gas part: alpha0 = ln(delta) + a1 + a2 tau + 2.5 ln(tau) + sum n tau^t + a7 ln(1 - exp(-theta tau))
_LEAD = (-12.76952708, -0.00784163)  # a1, a2
_LOG_TAU = 2.5
_IDEAL_POWERS = ((-0.0001934819, -1), (-1.247742e-05, -2), (6.678326e-08, -3))  # (n, t)
_PLANCK_EINSTEIN = (1.012941, 3364.011 / CRITICAL_TEMPERATURE)  # (a7, a8 = theta/T_c)

# Residual part, terms 1-32: (n, d, t, l); l = 0 is a polynomial term, l > 0 carries exp(-delta^l) (`c` in code)
_POWER_TERMS = (
    (0.924803575275, 1, 0.25, 0),
    (-0.492448489428, 1, 0.875, 0),
    (0.661883336938, 2, 0.5, 0),
    (-1.92902649201, 2, 0.875, 0),
    (-0.0622469309629, 3, 0.375, 0),
    (0.349943957581, 3, 0.75, 0),
    (0.564857472498, 1, 0.5, 1),
    (-1.61720005987, 1, 0.75, 1),
    (-0.481395031883, 1, 2.0, 1),
    (0.421150636384, 3, 1.25, 1),
    (-0.0161962230825, 3, 3.5, 1),
    (0.172100994165, 4, 1.0, 1),
    (0.00735448924933, 6, 0.5, 1),
    (0.0168077305479, 6, 3.0, 1),
    (-0.00107626664179, 7, 0.0, 1),
    (-0.0137318088513, 7, 2.75, 1),
    (0.000635466899859, 8, 0.75, 1),
    (0.00304432279419, 8, 2.5, 1),
    (-0.0435762336045, 1, 4.0, 2),
    (-0.0723174889316, 2, 6.0, 2),
    (0.0389644315272, 3, 6.0, 2),
    (-0.021220136391, 4, 3.0, 2),
    (0.00408822981509, 5, 3.0, 2),
    (-5.51990017984e-05, 8, 6.0, 2),
    (-0.0462016716479, 4, 16.0, 3),
    (-0.00300311716011, 5, 11.0, 3),
    (0.0368825891208, 5, 15.0, 3),
    (-0.0025585684622, 8, 12.0, 3),
    (0.00896915264558, 3, 12.0, 4),
    (-0.0044151337035, 5, 7.0, 4),
    (0.00133722924858, 6, 4.0, 4),
    (0.000264832491957, 9, 16.0, 4),
)

# Residual part, terms 33-36 (Gaussian bell-shaped, epsilon = 1): (n, d, t, eta, beta, gamma)
_GAUSSIAN_TERMS = (
    (19.6688194015, 1, 0.0, 20.0, 325.0, 1.16),
    (-20.911560073, 1, 1.0, 20.0, 325.0, 1.16),
    (0.0167788306989, 3, 2.0, 15.0, 300.0, 1.13),
    (2627.67566274, 2, 3.0, 25.0, 275.0, 1.25),
)


class _Powers:
    """Integer powers x^n built by multiplication and cached, so that each term reuses the shared ones."""

    def __init__(self, x):
        self._cache = {0: jnp.ones_like(x), 1: x}

    def __call__(self, n: int):
        if n not in self._cache:
            self._cache[n] = self(n - 1) * self._cache[1]
        return self._cache[n]


def _tau_power(tau_int: _Powers, eighths: tuple, t: float):
    """tau^t for t = k/8 (every exponent of the equation): tau^(k // 8) times tau^((k % 8)/8)."""
    k = round(8 * t)
    whole, part = divmod(k, 8)
    value = tau_int(whole)
    return value if part == 0 else value * eighths[part]


def _residual(delta, tau):
    """alphar and its reduced derivatives (alphar, delta ar_d, tau ar_t, delta^2 ar_dd, tau^2 ar_tt,
    delta tau ar_dt), in closed form term by term (module docstring). Unused outputs cost nothing under `jit`."""
    d_pow, tau_int = _Powers(delta), _Powers(tau)
    r2 = jnp.sqrt(tau)
    r4 = jnp.sqrt(r2)
    r8 = jnp.sqrt(r4)
    eighths = (None, r8, r4, r4 * r8, r2, r2 * r8, r2 * r4, r2 * r4 * r8)
    decay = {c: jnp.exp(-d_pow(c)) for c in (1, 2, 3, 4)}
    a = da = ta = dda = tta = dta = 0.0
    for n, d, t, c in _POWER_TERMS:
        f = n * d_pow(d) * _tau_power(tau_int, eighths, t)
        if c:
            f = f * decay[c]
            b = d - c * d_pow(c)
            bb = b * b - d - c * (c - 1) * d_pow(c)
        else:
            b, bb = d, d * (d - 1)
        a, da, ta = a + f, da + f * b, ta + f * t
        dda, tta, dta = dda + f * bb, tta + f * (t * (t - 1)), dta + f * (b * t)
    bells = {}
    for n, d, t, eta, beta, gamma in _GAUSSIAN_TERMS:
        key = (eta, beta, gamma)
        if key not in bells:  # terms 33 and 34 share their bell
            bells[key] = jnp.exp(-eta * (delta - 1.0) ** 2 - beta * (tau - gamma) ** 2)
        f = n * d_pow(d) * _tau_power(tau_int, eighths, t) * bells[key]
        b = d - 2.0 * eta * delta * (delta - 1.0)
        c = t - 2.0 * beta * tau * (tau - gamma)
        a, da, ta = a + f, da + f * b, ta + f * c
        dda = dda + f * (b * b - d - 2.0 * eta * delta * delta)
        tta = tta + f * (c * c - t - 2.0 * beta * tau * tau)
        dta = dta + f * (b * c)
    return a, da, ta, dda, tta, dta


def _ideal(delta, tau):
    """alpha0, tau alpha0_t and tau^2 alpha0_tt (the delta derivatives of alpha0 are ln(delta)'s: 1 and -1).

    ln(1 - e^(-a8 tau)) is written log1p(-e^(-a8 tau)), exact for a8 tau >= 5 (T <= 670 K) and beyond.
    """
    a7, a8 = _PLANCK_EINSTEIN
    x = a8 * tau
    e = jnp.exp(-x)
    q = e / (1.0 - e)
    a = jnp.log(delta) + _LEAD[0] + _LEAD[1] * tau + _LOG_TAU * jnp.log(tau) + a7 * jnp.log1p(-e)
    ta = _LEAD[1] * tau + _LOG_TAU + a7 * x * q
    tta = -_LOG_TAU - a7 * x * x * q * (1.0 + q)  # e/(1 - e)^2 = q (1 + q)
    for n, t in _IDEAL_POWERS:
        f = n * tau**t
        a, ta, tta = a + f, ta + t * f, tta + t * (t - 1) * f
    return a, ta, tta


def _reduced(T, rho):
    return rho * (1.0 / CRITICAL_DENSITY), CRITICAL_TEMPERATURE / T


def _group_power_terms():
    """Terms 1-32 grouped by (l, d): within a group the delta factor delta^d exp(-delta^l) is common, so
    alphar's group is delta^d exp(-delta^l) P(tau) with P(tau) = sum n tau^t, and the delta derivative is the group
    times (d - l delta^l)."""
    groups = {}
    for n, d, t, c in _POWER_TERMS:
        groups.setdefault((c, d), []).append((n, t))
    return tuple((c, d, tuple(terms)) for (c, d), terms in groups.items())


_POWER_GROUPS = _group_power_terms()


def _properties(T, inv_T, rho):
    """P (Pa), (dP/dT)_v (Pa/K) and c_v (J/(kg K)) from T (K), 1/T and the mass density rho (kg/m^3), in one
    pass over the equation: the simulation's right-hand side (`hpsjax.gas.GasModel.pressure_and_heating`).

    The same sums as `_residual`, with terms 1-32 grouped by their delta factor (`_POWER_GROUPS`: 22 groups for
    32 terms), which saves about a tenth of the arithmetic (equal to `_residual` to rounding: tests/test_gas.py);
    the three results leave as one array behind an optimisation barrier (below).
    """
    delta, tau = rho * (1.0 / CRITICAL_DENSITY), CRITICAL_TEMPERATURE * inv_T
    d_pow, tau_int = _Powers(delta), _Powers(tau)
    r2 = jnp.sqrt(tau)
    r4 = jnp.sqrt(r2)
    r8 = jnp.sqrt(r4)
    eighths = (None, r8, r4, r4 * r8, r2, r2 * r8, r2 * r4, r2 * r4 * r8)
    decay = {c: jnp.exp(-d_pow(c)) for c in (1, 2, 3, 4)}
    da = dta = tta = 0.0
    for c, d, terms in _POWER_GROUPS:
        p = tp = ttp = 0.0  # P, tau P' and tau^2 P'' of the group
        for n, t in terms:
            x = _tau_power(tau_int, eighths, t)
            p, tp, ttp = p + n * x, tp + (n * t) * x, ttp + (n * t * (t - 1)) * x
        g = d_pow(d) * decay[c] if c else d_pow(d)
        gb = g * (d - c * d_pow(c)) if c else g * d
        da, dta, tta = da + gb * p, dta + gb * tp, tta + g * ttp
    for n, d, t, eta, beta, gamma in _GAUSSIAN_TERMS:
        f = (
            n
            * d_pow(d)
            * _tau_power(tau_int, eighths, t)
            * jnp.exp(-eta * (delta - 1.0) ** 2 - beta * (tau - gamma) ** 2)
        )
        b = d - 2.0 * eta * delta * (delta - 1.0)
        c = t - 2.0 * beta * tau * (tau - gamma)
        da, dta = da + f * b, dta + f * (b * c)
        tta = tta + f * (c * c - t - 2.0 * beta * tau * tau)
    _, _, tta0 = _ideal(delta, tau)
    rho_r = rho * GAS_CONSTANT
    # One array behind a barrier: XLA then evaluates the shared terms once, in one fusion, instead of once per
    # output fused into each consumer (measured: 2,461 against 6,296 flops per RK4 step of the benchmark's quarter
    # car, BWR's 1,567; the same numbers to the last bit).
    out = jax.lax.optimization_barrier(
        jnp.stack(jnp.broadcast_arrays(rho_r * T * (1.0 + da), rho_r * (1.0 + da - dta), -GAS_CONSTANT * (tta0 + tta)))
    )
    return out[0], out[1], out[2]


def _pressure(T, v):
    delta, tau = _reduced(T, 1.0 / v)
    return GAS_CONSTANT * T / v * (1.0 + _residual(delta, tau)[1])


def _dpdt(T, v):
    delta, tau = _reduced(T, 1.0 / v)
    _, da, _, _, _, dta = _residual(delta, tau)
    return GAS_CONSTANT / v * (1.0 + da - dta)


def _cv(T, v):
    delta, tau = _reduced(T, 1.0 / v)
    return -GAS_CONSTANT * (_ideal(delta, tau)[2] + _residual(delta, tau)[4])


def _all(T, v):
    """Every property at (T, v) from one evaluation of alpha and its derivatives."""
    delta, tau = _reduced(T, 1.0 / v)
    a, da, ta, dda, tta, dta = _residual(delta, tau)
    a0, ta0, tta0 = _ideal(delta, tau)
    cv = -GAS_CONSTANT * (tta0 + tta)
    dpdt_reduced = 1.0 + da - dta  # (dP/dT)_rho / (rho R)
    dpdrho_reduced = 1.0 + 2.0 * da + dda  # (dP/drho)_T / (R T)
    cp = cv + GAS_CONSTANT * dpdt_reduced**2 / dpdrho_reduced
    return {
        "pressure": GAS_CONSTANT * T / v * (1.0 + da),
        "dpdt": GAS_CONSTANT / v * dpdt_reduced,
        "dpdv": -GAS_CONSTANT * T / v**2 * dpdrho_reduced,
        "cv": cv,
        "cp": cp,
        "speed_of_sound": jnp.sqrt(cp / cv * GAS_CONSTANT * T * dpdrho_reduced),
        "internal_energy": GAS_CONSTANT * T * (ta0 + ta),
        "entropy": GAS_CONSTANT * (ta0 + ta - a0 - a),
        "helmholtz_energy": GAS_CONSTANT * T * (a0 + a),
    }


def _helmholtz(T, v):
    delta, tau = _reduced(T, 1.0 / v)
    return GAS_CONSTANT * T * (_ideal(delta, tau)[0] + _residual(delta, tau)[0])


def _residual_helmholtz(T, v):
    """The residual part a_res = R T alphar, J/kg."""
    delta, tau = _reduced(T, 1.0 / v)
    return GAS_CONSTANT * T * _residual(delta, tau)[0]


def _internal_energy(T, v):
    delta, tau = _reduced(T, 1.0 / v)
    return GAS_CONSTANT * T * (_ideal(delta, tau)[1] + _residual(delta, tau)[2])


def _entropy(T, v):
    delta, tau = _reduced(T, 1.0 / v)
    a, _, ta, _, _, _ = _residual(delta, tau)
    a0, ta0, _ = _ideal(delta, tau)
    return GAS_CONSTANT * (ta0 + ta - a0 - a)


def _isentropic_temperature(T1, v1, v, iterations: int = 30):
    """Temperature T with s(T, v) = s(T1, v1), by Newton's method on (ds/dT)_v = c_v/T from the ideal-gas guess."""
    s1 = _entropy(T1, v1)

    def newton(_, T):
        return T - (_entropy(T, v) - s1) * T / _cv(T, v)

    return jax.lax.fori_loop(0, iterations, newton, T1 * (v1 / v) ** 0.4)


__all__ = ["CRITICAL_DENSITY", "CRITICAL_TEMPERATURE", "GAS_CONSTANT", "MOLAR_GAS_CONSTANT", "MOLAR_MASS"]
