"""Nitrogen gas models against CoolProp's reference EOS (Span et al. 2000), closed forms and limits."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.test_util import check_grads
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from hpsjax import gas

try:  # CoolProp is a test extra: without it only the tests that compare with it are skipped
    import CoolProp.CoolProp as CP
except ImportError:
    CP = None

needs_coolprop = pytest.mark.skipif(CP is None, reason="CoolProp (the test extra) is not installed")

RNG = np.random.default_rng(20261213)


def coolprop_state(T, P):
    rho = CP.PropsSI("Dmass", "T", T, "P", P, "Nitrogen")
    cv = CP.PropsSI("Cvmass", "T", T, "P", P, "Nitrogen")
    return 1.0 / rho, cv


@needs_coolprop
@pytest.mark.parametrize("seed", [0, 1])
def test_bwr_pressure_and_cv_against_coolprop(seed):
    rng = np.random.default_rng(seed)
    T = rng.uniform(250.0, 450.0, 150)
    P = np.exp(rng.uniform(np.log(1e6), np.log(40e6), 150))
    # the envelope's corners, where the BWR fit is worst
    T = np.concatenate([T, [250.0, 250.0, 450.0, 450.0]])
    P = np.concatenate([P, [1e6, 40e6, 1e6, 40e6]])
    v, cv_ref = np.array([coolprop_state(t, p) for t, p in zip(T, P)]).T
    p_err = np.abs(np.asarray(gas.bwr_pressure(T, v)) / P - 1)
    cv_err = np.abs(np.asarray(gas.bwr_cv(T, v)) / cv_ref - 1)
    assert p_err.max() < 0.015
    assert cv_err[P <= 20e6].max() < 0.025
    assert cv_err.max() < 0.05


@needs_coolprop
def test_ideal_cv_against_coolprop_dilute_limit():
    T = np.linspace(200.0, 600.0, 9)
    ref = np.array([CP.PropsSI("Cvmass", "T", t, "Dmass", 1e-4, "Nitrogen") for t in T])
    np.testing.assert_allclose(gas.ideal_cv(T), ref, rtol=2e-3)


@needs_coolprop
def test_default_constant_set_is_the_more_accurate_one():
    T, P = np.meshgrid(np.linspace(250, 450, 9), np.linspace(1e6, 40e6, 9))
    v = np.vectorize(lambda t, p: coolprop_state(t, p)[0])(T, P)
    worst = {
        name: np.max(np.abs(np.asarray(gas.bwr_pressure(T, v, k)) / P - 1))
        for name, k in [("handbook", gas.BWR_HANDBOOK), ("cooper", gas.BWR_COOPER_GOLDFRANK)]
    }
    assert gas.DEFAULT_BWR is gas.BWR_HANDBOOK
    assert worst["handbook"] < worst["cooper"]


def test_low_density_limit_is_ideal_gas():
    T = 300.0
    v = np.logspace(-1, 3, 5)
    ratio = np.asarray(gas.bwr_pressure(T, v) / gas.ideal_pressure(T, v))
    assert abs(ratio[-1] - 1) < 1e-6
    assert np.all(np.diff(np.abs(ratio - 1)) < 0)  # the departure shrinks monotonically with v
    np.testing.assert_allclose(gas.bwr_cv(T, 1e8), gas.ideal_cv(T), rtol=1e-10)


def test_closed_forms_match_helmholtz_autodiff():
    T = jnp.array([250.0, 300.0, 380.0, 450.0])
    v = jnp.array([2e-3, 5e-3, 1e-2, 8e-2])
    a = gas.helmholtz_energy
    p_ad = -jax.vmap(jax.grad(a, argnums=1))(T, v)
    cv_ad = -T * jax.vmap(jax.grad(jax.grad(a, argnums=0), argnums=0))(T, v)
    # Maxwell relation (ds/dv)_T = (dP/dT)_v with s = -(da/dT)_v
    dsdv = -jax.vmap(jax.grad(jax.grad(a, argnums=0), argnums=1))(T, v)
    np.testing.assert_allclose(gas.bwr_pressure(T, v), p_ad, rtol=1e-11)
    np.testing.assert_allclose(gas.bwr_cv(T, v), cv_ad, rtol=1e-9)
    np.testing.assert_allclose(gas.bwr_dpdt(T, v), dsdv, rtol=1e-10)
    np.testing.assert_allclose(jax.vmap(jax.grad(gas.bwr_pressure))(T, v), gas.bwr_dpdt(T, v), rtol=1e-11)


def _isentrope(model, T0, v0, v1):
    """Integrate the energy equation with tau -> infinity, dT/dv = -(T/c_v)(dP/dT)_v, with SciPy."""

    def rhs(_, y):
        return [float(model.temperature_rate(1.0, jnp.asarray(_), y[0], 1.0))]

    sol = solve_ivp(rhs, (v0, v1), [T0], method="DOP853", rtol=1e-11, atol=1e-9)
    return sol.y[0, -1]


@needs_coolprop
def test_bwr_ee_adiabatic_compression_against_coolprop_isentrope():
    model = gas.GasModel("bwr-ee", thermal_time_constant=1e30, ambient_temperature=300.0)
    T0, P0 = 300.0, 5e6
    v0 = float(model.specific_volume(P0))
    v1 = v0 / 2
    T1 = _isentrope(model, T0, v0, v1)
    P1 = float(gas.bwr_pressure(T1, v1))
    s0 = CP.PropsSI("Smass", "T", T0, "P", P0, "Nitrogen")
    rho1 = 1.0 / (CP.PropsSI("Dmass", "T", T0, "P", P0, "Nitrogen") ** -1 / 2)
    T_ref = CP.PropsSI("T", "Smass", s0, "Dmass", rho1, "Nitrogen")
    P_ref = CP.PropsSI("P", "Smass", s0, "Dmass", rho1, "Nitrogen")
    assert abs(T1 / T_ref - 1) < 0.01
    assert abs(P1 / P_ref - 1) < 0.015


def test_ideal_ee_adiabatic_compression_is_isentropic():
    model = gas.GasModel("ideal-ee", thermal_time_constant=1e30, ambient_temperature=300.0)
    v0, v1 = 0.01, 0.005
    T1 = _isentrope(model, 300.0, v0, v1)
    # exact isentrope of the thermally perfect gas: int c_v0/T dT + R ln v = const
    from scipy.integrate import quad

    def entropy_change(T):
        return quad(lambda t: float(gas.ideal_cv(t)) / t, 300.0, T)[0] + gas.GAS_CONSTANT * np.log(v1 / v0)

    T_exact = brentq(entropy_change, 300.0, 500.0, xtol=1e-10)
    assert abs(T1 - T_exact) < 1e-5
    # and the constant-gamma law T V^(gamma - 1) = const, with gamma at the mean temperature
    gamma = float(gas.ideal_gamma(0.5 * (300.0 + T1)))
    assert abs(T1 / (300.0 * (v0 / v1) ** (gamma - 1)) - 1) < 1e-3


def test_ideal_adiabatic_is_polytropic():
    model = gas.GasModel("ideal-adiabatic", polytropic_exponent=1.35, ambient_temperature=300.0)
    T1 = _isentrope(model, 300.0, 0.01, 0.004)
    P0 = float(model.pressure(1.0, 0.01, 300.0))
    P1 = float(model.pressure(1.0, 0.004, T1))
    np.testing.assert_allclose(P1 * 0.004**1.35, P0 * 0.01**1.35, rtol=1e-8)
    assert abs(float(gas.GasModel("ideal-adiabatic").exponent()) - 1.4) < 2e-3


@pytest.mark.parametrize("name", ["ideal-ee", "bwr-ee"])
def test_isothermal_limit_and_relaxation(name):
    tau = 6.0
    model = gas.GasModel(name, thermal_time_constant=tau, ambient_temperature=293.15)
    # tau -> 0: compression keeps the gas at ambient temperature
    fast = gas.GasModel(name, thermal_time_constant=1e-6, ambient_temperature=293.15)
    m, V0 = 0.05, 4e-4

    def compress(mdl, t_end):
        def rhs(t, y):
            V = V0 * (1 - 0.5 * t / t_end)
            return [float(mdl.temperature_rate(m, V, y[0], -0.5 * V0 / t_end))]

        return solve_ivp(rhs, (0, t_end), [293.15], method="Radau", rtol=1e-10, atol=1e-10).y[0, -1]

    assert abs(compress(fast, 1.0) - 293.15) < 0.01
    # step in volume, then at fixed volume T relaxes as exp(-t/tau): the pressure falls 63.2 % in one tau
    T_hot = 350.0
    sol = solve_ivp(
        lambda t, y: [float(model.temperature_rate(m, V0, y[0], 0.0))],
        (0, tau),
        [T_hot],
        rtol=1e-11,
        atol=1e-11,
        dense_output=True,
    )
    assert abs((sol.y[0, -1] - 293.15) / (T_hot - 293.15) - np.exp(-1)) < 1e-6
    p_start, p_end, p_eq = (float(model.pressure(m, V0, T)) for T in (T_hot, sol.y[0, -1], 293.15))
    fall = (p_start - p_end) / (p_start - p_eq)
    expected = 1 - np.exp(-1)
    assert abs(fall - expected) < (1e-9 if name == "ideal-ee" else 0.01)


def test_check_grads_on_gas_functions():
    # arguments and outputs scaled to order one, so that one finite-difference step suits both
    for f, scale in [(gas.bwr_pressure, 1e7), (gas.bwr_cv, 1e3), (gas.bwr_dpdt, 1e5), (gas.ideal_pressure, 1e7)]:
        check_grads(
            lambda t, w, f=f, scale=scale: f(100 * t, 1e-3 * w) / scale, (3.1, 4.0), order=2, modes=("fwd", "rev")
        )
    check_grads(lambda t: gas.ideal_cv(100 * t) / 1e3, (3.1,), order=2, modes=("fwd", "rev"))


@needs_coolprop
def test_gradients_finite_at_envelope_edges():
    for T, P in [(250.0, 40e6), (450.0, 1e6), (250.0, 1e6), (450.0, 40e6)]:
        v = coolprop_state(T, P)[0]
        for f in (gas.bwr_pressure, gas.bwr_cv, gas.bwr_dpdt):
            g = jax.grad(f, argnums=(0, 1))(T, v)
            assert np.all(np.isfinite(g))


@pytest.mark.parametrize("name", ["ideal-isothermal", "bwr-ee"])
def test_charge_mass_gradient_against_finite_differences(name):
    model = gas.GasModel(name)
    p, V = 7e6, 2.5e-4
    grad = jax.grad(model.charge_mass, argnums=(0, 1))(p, V)
    for i, (x, h) in enumerate([(p, 1e2), (V, 1e-9)]):
        args_hi = [p, V]
        args_lo = [p, V]
        args_hi[i] = x + h
        args_lo[i] = x - h
        fd = (model.charge_mass(*args_hi) - model.charge_mass(*args_lo)) / (2 * h)
        assert abs(grad[i] / fd - 1) < 1e-6
    check_grads(lambda q, w: model.charge_mass(1e6 * q, 1e-4 * w), (7.0, 2.5), order=1, modes=("fwd", "rev"))


def test_bwr_specific_volume_inverts_pressure():
    T = np.array([250.0, 300.0, 450.0])
    P = np.array([40e6, 10e6, 1e6])
    v = gas.bwr_specific_volume(T, P)
    np.testing.assert_allclose(gas.bwr_pressure(T, v), P, rtol=1e-12)


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: gas.ideal_pressure(-1.0, 1e-2), r"temperature = -1.0 K .*\[60, 2000\]"),
        (lambda: gas.ideal_pressure(10.0, 0.005), r"temperature = 10.0 K is outside the allowed range \[60, 2000\] K"),
        # the real gases above the critical temperature only: BWR's pressure turns negative below it (-1.2e8 Pa at
        # 10 K, 0.005 m^3/kg)
        (lambda: gas.bwr_pressure(-1.0, 1e-2), r"temperature = -1.0 K .*\(126.192, 2000\]"),
        (
            lambda: gas.bwr_pressure(10.0, 0.005),
            r"temperature = 10.0 K is outside the allowed range \(126.192, 2000\] K",
        ),
        (lambda: gas.ideal_cv(1e5), r"temperature = 100000.0 K is outside the allowed range \[60, 2000\] K"),
        # the charge's Newton solve has one root only above the critical temperature
        (lambda: gas.bwr_specific_volume(20.0, 1e6), r"temperature = 20.0 K is outside the allowed range \(126.192"),
        (lambda: gas.bwr_pressure(np.ones(3) * 300.0, np.ones(4) * 0.005), r"do not broadcast"),
        (lambda: gas.bwr_pressure(300.0, 0.0), r"specific_volume = 0.0 m\^3/kg"),
        (lambda: gas.bwr_cv(float("nan"), 1e-2), r"temperature = nan K"),
        (lambda: gas.ideal_pressure(300.0, np.array([1e-2, -1e-3])), r"specific_volume"),
        (lambda: gas.GasModel("van-der-waals"), r"gas_model = 'van-der-waals' is not one of"),
        (lambda: gas.GasModel("bwr-ee", thermal_time_constant=0.0), r"thermal_time_constant = 0.0 s"),
        (lambda: gas.GasModel("bwr-ee", ambient_temperature=-5.0), r"ambient_temperature = -5.0 K"),
        (lambda: gas.GasModel("bwr").charge_mass(-1e6, 1e-4), r"static_pressure = -1000000.0 Pa"),
    ],
)
def test_bad_input_raises_named_value_error(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_functions_work_under_jit_and_vmap():
    T = jnp.linspace(260.0, 440.0, 7)
    v = jnp.full(7, 5e-3)
    np.testing.assert_allclose(jax.jit(gas.bwr_pressure)(T, v), gas.bwr_pressure(T, v), rtol=1e-14)
    np.testing.assert_allclose(jax.vmap(gas.bwr_cv)(T, v), gas.bwr_cv(T, v), rtol=1e-14)


def test_fused_properties_equal_the_separate_closed_forms():
    """The simulation's one-pass `_bwr_properties` / `_ideal_cv_fast` against the separate closed forms, over the
    validated envelope (150-600 K, 0.05-400 kg/m^3) and the c_v0 correlation's range (60-2000 K)."""
    T = jnp.asarray(RNG.uniform(150.0, 600.0, 400))
    v = 1.0 / jnp.asarray(RNG.uniform(0.05, 400.0, 400))
    rho = 1.0 / (gas.MOLAR_MASS * v)
    p, dpdt, cv = gas._bwr_properties(T, 1.0 / T, rho, gas.DEFAULT_BWR)
    np.testing.assert_allclose(p, gas.bwr_pressure(T, v), rtol=1e-13, atol=0)
    np.testing.assert_allclose(dpdt, gas.bwr_dpdt(T, v), rtol=1e-12, atol=0)
    np.testing.assert_allclose(cv, gas.bwr_cv(T, v), rtol=1e-13, atol=0)
    # c_v0 against the Jacobsen & Stewart (1973) correlation written out as published (e^u/(e^u - 1)^2 form)
    wide = np.linspace(60.0, 2000.0, 500)
    n1, n2, n3, n4, n5, n6, n7, n8, n9 = gas._CP0
    u = n9 / wide
    cp0 = (
        n1 / wide**3
        + n2 / wide**2
        + n3 / wide
        + n4
        + n5 * wide
        + n6 * wide**2
        + n7 * wide**3
        + n8 * u**2 * np.exp(u) / np.expm1(u) ** 2
    )
    np.testing.assert_allclose(gas.ideal_cv(jnp.asarray(wide)), gas.GAS_CONSTANT * (cp0 - 1.0), rtol=1e-13, atol=0)


# ---------------------------------------------------------------------------------------------------------------
# Reference nitrogen (Span et al. 2000) against CoolProp, which implements the same equation

REFERENCE_GRID_T = np.linspace(200.0, 500.0, 6)  # K
REFERENCE_GRID_P = np.geomspace(0.05e6, 80e6, 8)  # Pa


def coolprop_properties(T, P):
    """CoolProp (HEOS, Span et al. 2000) at the states (T, P): the density from its PT flash, and every
    property evaluated at that (T, rho), so that the comparison does not depend on the flash's tolerance."""
    state = CP.AbstractState("HEOS", "Nitrogen")
    rows = []
    for t, p in zip(np.ravel(T), np.ravel(P)):
        state.update(CP.PT_INPUTS, p, t)
        rho = state.rhomass()
        state.update(CP.DmassT_INPUTS, rho, t)
        rows.append(
            (
                1.0 / rho,
                state.p(),
                state.cvmass(),
                state.cpmass(),
                state.first_partial_deriv(CP.iP, CP.iT, CP.iDmass),
                state.speed_sound(),
                state.umass(),
                state.smass(),
            )
        )
    names = ("v", "pressure", "cv", "cp", "dpdt", "speed_of_sound", "internal_energy", "entropy")
    return {k: np.array(col) for k, col in zip(names, zip(*rows))}


@needs_coolprop
def test_reference_properties_against_coolprop():
    """P, c_v, c_p, (dP/dT)_v and w within 1e-8 of CoolProp over 200-500 K x 0.05-80 MPa; u and s on the same
    reference state (Span et al. 2000, CoolProp's default) within 1e-8 of their scale."""
    T, P = (a.ravel() for a in np.meshgrid(REFERENCE_GRID_T, REFERENCE_GRID_P))
    ref = coolprop_properties(T, P)
    v = ref["v"]
    ours = {
        "pressure": gas.reference_pressure(T, v),
        "cv": gas.reference_cv(T, v),
        "dpdt": gas.reference_dpdt(T, v),
        "cp": gas.reference_cp(T, v),
        "speed_of_sound": gas.reference_speed_of_sound(T, v),
    }
    for name, value in ours.items():
        rel = np.max(np.abs(np.asarray(value) / ref[name] - 1))
        assert rel <= 1e-8, (name, rel)
    props = gas.reference_properties(T, v)
    for name, value in ours.items():  # the one-pass evaluation gives the same numbers
        np.testing.assert_allclose(props[name], value, rtol=1e-14)
    np.testing.assert_allclose(
        props["internal_energy"], ref["internal_energy"], rtol=0, atol=1e-8 * np.max(np.abs(ref["internal_energy"]))
    )
    np.testing.assert_allclose(props["entropy"], ref["entropy"], rtol=0, atol=1e-8 * np.max(np.abs(ref["entropy"])))
    np.testing.assert_allclose(gas.reference_internal_energy(T, v), props["internal_energy"], rtol=1e-14)
    np.testing.assert_allclose(gas.reference_entropy(T, v), props["entropy"], rtol=1e-14)


def test_reference_closed_forms_match_helmholtz_autodiff():
    """Every closed-form derivative against JAX autodiff of a(T, v) = R T alpha: P = -(da/dv)_T,
    s = -(da/dT)_v, c_v = T (ds/dT)_v, (dP/dT)_v, u = a + T s, c_p and w from their definitions."""
    T = jnp.array([200.0, 260.0, 330.0, 410.0, 500.0])
    v = jnp.array([2.2e-3, 1.5e-2, 3.1e-3, 1.0e-1, 1.7e-3])

    @jax.jit
    def autodiff(T, v):
        a = gas.reference_helmholtz_energy
        p_ad = -jax.vmap(jax.grad(a, argnums=1))(T, v)
        s_ad = -jax.vmap(jax.grad(a, argnums=0))(T, v)
        cv_ad = -T * jax.vmap(jax.grad(jax.grad(a, argnums=0), argnums=0))(T, v)
        dpdt_ad = jax.vmap(jax.grad(gas.reference_pressure, argnums=0))(T, v)
        dpdv_ad = jax.vmap(jax.grad(gas.reference_pressure, argnums=1))(T, v)
        cp_ad = cv_ad - T * dpdt_ad**2 / dpdv_ad
        w_ad = jnp.sqrt(-(v**2) * dpdv_ad * cp_ad / cv_ad)
        return p_ad, s_ad, cv_ad, dpdt_ad, dpdv_ad, cp_ad, w_ad, a(T, v) + T * s_ad

    p_ad, s_ad, cv_ad, dpdt_ad, dpdv_ad, cp_ad, w_ad, u_ad = autodiff(T, v)
    props = jax.jit(gas.reference_properties)(T, v)
    np.testing.assert_allclose(props["pressure"], p_ad, rtol=1e-12)
    np.testing.assert_allclose(props["entropy"], s_ad, rtol=1e-12)
    np.testing.assert_allclose(props["cv"], cv_ad, rtol=1e-11)
    np.testing.assert_allclose(props["dpdt"], dpdt_ad, rtol=1e-12)
    np.testing.assert_allclose(props["dpdv"], dpdv_ad, rtol=1e-12)
    np.testing.assert_allclose(props["cp"], cp_ad, rtol=1e-11)
    np.testing.assert_allclose(props["speed_of_sound"], w_ad, rtol=1e-11)
    np.testing.assert_allclose(props["internal_energy"], u_ad, rtol=1e-12)
    # the public single-property functions are the same closed forms
    for name, f in [
        ("pressure", gas.reference_pressure),
        ("cv", gas.reference_cv),
        ("dpdt", gas.reference_dpdt),
        ("entropy", gas.reference_entropy),
        ("internal_energy", gas.reference_internal_energy),
    ]:
        np.testing.assert_allclose(jax.jit(f)(T, v), props[name], rtol=1e-14)


@needs_coolprop
def test_reference_ee_compression_follows_coolprop_isentrope():
    """The energy equation of `reference-ee` with tau -> infinity, integrated by SciPy from 300 K and 5 MPa to a
    quarter of the volume (about 45 MPa), ends on CoolProp's isentrope (constant s at the final density);
    `GasModel.isentropic_temperature` (Newton on the entropy) lands on the same state."""
    model = gas.GasModel("reference-ee", thermal_time_constant=1e30, ambient_temperature=300.0)
    T0, P0 = 300.0, 5e6
    v0 = float(model.specific_volume(P0))
    v1 = v0 / 4
    rate = jax.jit(lambda v, T: model.temperature_rate(1.0, v, T, 1.0))
    sol = solve_ivp(lambda v, y: [float(rate(v, y[0]))], (v0, v1), [T0], method="DOP853", rtol=1e-13, atol=1e-10)
    T1 = sol.y[0, -1]
    P1 = float(gas.reference_pressure(T1, v1))
    s0 = CP.PropsSI("Smass", "T", T0, "P", P0, "Nitrogen")
    T_ref = CP.PropsSI("T", "Smass", s0, "Dmass", 1.0 / v1, "Nitrogen")
    P_ref = CP.PropsSI("P", "Smass", s0, "Dmass", 1.0 / v1, "Nitrogen")
    assert P1 > 40e6
    assert abs(T1 / T_ref - 1) < 1e-8
    assert abs(P1 / P_ref - 1) < 1e-8
    T_newton = float(model.isentropic_temperature(T0, v0, v1))
    assert abs(T_newton / T_ref - 1) < 1e-10


@needs_coolprop
def test_reference_specific_volume_inverts_pressure_and_matches_coolprop():
    T = np.array([200.0, 293.15, 500.0, 250.0])
    P = np.array([80e6, 8e6, 0.05e6, 40e6])
    v = jax.jit(gas.reference_specific_volume)(T, P)
    np.testing.assert_allclose(gas.reference_pressure(T, v), P, rtol=1e-13)
    rho = [CP.PropsSI("Dmass", "T", t, "P", p, "Nitrogen") for t, p in zip(T, P)]
    np.testing.assert_allclose(1.0 / np.asarray(v), rho, rtol=1e-10)
    # implicit-function gradient: dv/dP = 1/(dP/dv)_T
    dvdp = jax.jit(jax.grad(lambda p: gas.reference_specific_volume(293.15, p)))(8e6)
    dpdv = gas.reference_properties(293.15, v[1])["dpdv"]
    assert abs(float(dvdp * dpdv) - 1) < 1e-10


def test_reference_gradients_finite_over_the_envelope():
    """Gradients of every reference property (and of the simulation's one-pass form) are finite on a grid over
    200-500 K x 0.05-80 MPa, corners included, and agree with finite differences (`check_grads`)."""
    T, P = (a.ravel() for a in np.meshgrid([200.0, 350.0, 500.0], [0.05e6, 3e6, 80e6]))
    T, v = jnp.asarray(T), gas.reference_specific_volume(T, P)
    model = gas.GasModel("reference-ee")

    def everything(t, w):
        props = gas.reference_properties(t, w)
        return jnp.stack(
            [
                props[k]
                for k in (
                    "pressure",
                    "cv",
                    "cp",
                    "dpdt",
                    "speed_of_sound",
                    "internal_energy",
                    "entropy",
                    "helmholtz_energy",
                )
            ]
            + list(model.pressure_and_heating(1.0, w, t))
        )

    jacobian = jax.jit(jax.vmap(jax.jacfwd(everything, argnums=(0, 1))))(T, v)
    assert all(np.all(np.isfinite(np.asarray(j))) for j in jacobian)

    def scaled(t, w):  # arguments and outputs of order one, so that one finite-difference step suits all
        return jnp.stack(
            [
                gas.reference_pressure(100 * t, 1e-3 * w) / 1e7,
                gas.reference_cv(100 * t, 1e-3 * w) / 1e3,
                gas.reference_dpdt(100 * t, 1e-3 * w) / 1e5,
            ]
        )

    check_grads(jax.jit(scaled), (2.3, 2.0), order=1, modes=("fwd", "rev"))


def test_reference_fused_properties_equal_the_separate_forms():
    from hpsjax import reference_nitrogen as span

    T = jnp.asarray(RNG.uniform(200.0, 500.0, 200))
    rho = jnp.asarray(RNG.uniform(0.5, 700.0, 200))
    p, dpdt, cv = span._properties(T, 1.0 / T, rho)
    np.testing.assert_allclose(p, gas.reference_pressure(T, 1.0 / rho), rtol=1e-14, atol=0)
    np.testing.assert_allclose(dpdt, gas.reference_dpdt(T, 1.0 / rho), rtol=1e-14, atol=0)
    np.testing.assert_allclose(cv, gas.reference_cv(T, 1.0 / rho), rtol=1e-14, atol=0)


def test_reference_bad_input_raises_named_value_error():
    with pytest.raises(ValueError, match=r"temperature = -1.0 K"):
        gas.reference_pressure(-1.0, 1e-2)
    with pytest.raises(ValueError, match=r"specific_volume = 0.0 m\^3/kg"):
        gas.reference_cv(300.0, 0.0)
    with pytest.raises(ValueError, match=r"pressure = nan Pa"):
        gas.reference_specific_volume(300.0, float("nan"))


@pytest.mark.parametrize("name", gas.GAS_MODELS)
def test_gas_model_refuses_a_non_positive_mass(name):
    # a negative mass gave a (negative) pressure
    model = gas.GasModel(name)
    for mass in (-0.01, 0.0):
        with pytest.raises(ValueError, match=rf"mass = {mass!r} kg is outside the allowed range \(0, inf\) kg"):
            model.pressure(mass, 1e-3, 300.0)
    with pytest.raises(ValueError, match=r"volume = -0.001 m\^3 is outside the allowed range \(0, inf\) m\^3"):
        model.pressure_and_heating(0.01, -1e-3, 300.0)
    with pytest.raises(TypeError, match=r"mass = '0.01' is not a number"):
        model.stored_energy("0.01", 1e-3, 300.0)


@pytest.mark.parametrize(
    "call, match",
    [
        (
            lambda: gas.GasModel("reference-ee").pressure(np.full(2, 0.01), np.full(3, 1e-3), 300.0),
            r"mass of shape \(2,\), volume of shape \(3,\) and temperature of shape \(\) do not broadcast",
        ),
        (
            lambda: gas.GasModel("reference").pressure(0.01, np.full(3, 1e-3), np.full(2, 300.0)),
            r"volume of shape \(3,\) and temperature of shape \(2,\) do not broadcast",
        ),
        (
            lambda: gas.GasModel("bwr").charge_mass(np.full(2, 3e6), np.full(3, 1e-3)),
            r"static_pressure of shape \(2,\) and static_volume of shape \(3,\) do not broadcast",
        ),
        (
            lambda: gas.GasModel("reference-ee").specific_volume(np.full(2, 3e6), np.full(3, 300.0)),
            r"pressure of shape \(2,\) and temperature of shape \(3,\) do not broadcast",
        ),
        (
            lambda: gas.GasModel("reference-ee").eos_pressure(np.full(2, 300.0), np.full(3, 5e-3)),
            r"temperature of shape \(2,\) and specific_volume of shape \(3,\) do not broadcast",
        ),
    ],
    ids=["pressure", "isothermal-pressure", "charge_mass", "specific_volume", "eos_pressure"],
)
def test_gas_model_shapes_must_broadcast(call, match):
    with pytest.raises(ValueError, match=match):
        call()


@pytest.mark.parametrize(
    "call",
    [
        lambda: gas.bwr_pressure(65.0, 0.002),  # -31 MPa: inside the saturation dome
        lambda: gas.reference_pressure(100.0, 0.004),  # +87 GPa
        lambda: gas.reference_properties(120.0, 0.1),
        lambda: gas.GasModel("bwr-ee").pressure(1.0, 2e-3, 80.0),  # -18 MPa
        lambda: gas.GasModel("reference-ee").eos_pressure(100.0, 0.01),
        lambda: gas.GasModel("bwr-ee").heating_rate(100.0),
    ],
)
def test_real_gases_refuse_states_below_the_critical_temperature(call):
    """Below nitrogen's critical temperature (126.192 K) the real-gas equations hold liquid and two-phase states,
    where they gave negative or absurd pressures silently; the ideal gas keeps the c_v0 correlation's 60 K."""
    with pytest.raises(
        ValueError, match=r"temperature = .* K is outside the allowed range \(126.192, 2000\] K .*critical"
    ):
        call()
    assert float(gas.GasModel("ideal-ee").pressure(1.0, 2e-3, 80.0)) > 0.0
    assert float(gas.bwr_pressure(130.0, 0.01)) > 0.0
