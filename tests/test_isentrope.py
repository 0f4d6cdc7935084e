"""`hpsjax.gas.isentrope`: the end state of a fast compression in each gas model's own law, against CoolProp's
reference isentrope, the energy equation integrated by SciPy, closed forms and finite differences."""

import jax
import numpy as np
import pytest
from helpers import central_difference
from scipy.integrate import quad, solve_ivp

from hpsjax.gas import GAS_CONSTANT, GasModel, bwr_cv, bwr_dpdt, ideal_cv, isentrope

P1, T1 = 8e6, 293.15


def end_state(name, **parameters):
    """isentrope of one gas model, jitted (one compilation instead of an eager Newton loop per call)."""
    model = GasModel(name, **parameters)
    return jax.jit(lambda p, t, r: isentrope(model, p, t, r))


def test_bwr_isentrope_against_coolprop():
    cp = pytest.importorskip("CoolProp.CoolProp")
    for ratio, tolerance in ((1.2, 0.003), (1.5, 0.008), (2.0, 0.02), (3.0, 0.06)):
        rho1 = cp.PropsSI("D", "P", P1, "T", T1, "Nitrogen")
        s1 = cp.PropsSI("S", "D", rho1, "T", T1, "Nitrogen")
        p_ref = cp.PropsSI("P", "D", rho1 * ratio, "S", s1, "Nitrogen")
        t_ref = cp.PropsSI("T", "D", rho1 * ratio, "S", s1, "Nitrogen")
        p2, t2 = end_state("bwr-ee")(P1, T1, ratio)
        # the BWR equation's own error against the reference EOS grows with density (about 4 % at 56 MPa)
        assert abs(float(p2) / p_ref - 1) < tolerance, ratio
        assert abs(float(t2) / t_ref - 1) < tolerance / 2, ratio
        # and the real gas departs from the ideal-gas exponent by more than that
        p_ideal, _ = isentrope(GasModel("ideal-adiabatic"), P1, T1, ratio)
        if ratio >= 1.5:
            assert abs(float(p_ideal) / p_ref - 1) > 2 * tolerance


@pytest.mark.parametrize("name", ["bwr-ee", "ideal-ee"])
def test_isentrope_is_the_energy_equation_without_heat_transfer(name):
    # dT/dv = -T (dP/dT)_v / c_v along an adiabatic compression, integrated at tight tolerance from v1 to v2
    model = GasModel(name)
    v1 = float(model.specific_volume(P1, T1))
    ratio = 2.5
    if name == "bwr-ee":
        slope = jax.jit(lambda t, v: -t * bwr_dpdt(t, v) / bwr_cv(t, v))
    else:
        slope = jax.jit(lambda t, v: -t * GAS_CONSTANT / v / ideal_cv(t))
    sol = solve_ivp(lambda v, t: [float(slope(t[0], v))], (v1, v1 / ratio), [T1], rtol=1e-12, atol=1e-10)
    _, t2 = end_state(name)(P1, T1, ratio)
    assert abs(float(t2) / sol.y[0, -1] - 1) < 1e-9


def test_ideal_gas_isentrope_closed_form():
    # ideal gas with c_v0(T): int_T1^T2 c_v0/T dT = R ln(V1/V2)
    ratio = 3.0
    _, t2 = isentrope(GasModel("ideal-ee"), P1, T1, ratio)
    integral = quad(lambda t: float(ideal_cv(t)) / t, T1, float(t2), epsabs=1e-12)[0]
    assert abs(integral / (GAS_CONSTANT * np.log(ratio)) - 1) < 1e-10
    p2, t2 = isentrope(GasModel("ideal-adiabatic", polytropic_exponent=1.3), P1, T1, ratio)
    assert abs(float(p2) / (P1 * ratio**1.3) - 1) < 1e-14 and abs(float(t2) / (T1 * ratio**0.3) - 1) < 1e-14
    p2, t2 = isentrope(GasModel("ideal-isothermal"), P1, 350.0, ratio)
    assert abs(float(p2) / (P1 * ratio) - 1) < 1e-12 and float(t2) == 293.15


def test_isentrope_gradients_match_central_differences():
    state = end_state("bwr-ee")

    def f(p, t, r):
        return state(p, t, r)[0]

    args = np.array([P1, T1, 2.0])
    grads = np.array(jax.jit(jax.grad(f, argnums=(0, 1, 2)))(*args))
    fd = central_difference(lambda x: float(f(*x)), args, 1e-6 * args)
    np.testing.assert_allclose(grads, fd, rtol=1e-6)


def test_isentrope_rejects_bad_input():
    with pytest.raises(ValueError, match="volume_ratio"):
        isentrope(GasModel(), P1, T1, -1.0)
    with pytest.raises(ValueError, match="pressure"):
        isentrope(GasModel(), 0.0, T1, 2.0)


def test_isentrope_shapes_must_broadcast():
    with pytest.raises(
        ValueError, match=r"pressure of shape \(2,\), temperature of shape \(\) and volume_ratio of shape"
    ):
        isentrope(GasModel("bwr-ee"), np.full(2, P1), T1, np.full(3, 2.0))


@pytest.mark.parametrize(
    ("name", "p1", "ratio", "ends"),
    [
        # past 2000 K the ideal-gas heat capacity correlation (every model's c_v0) turns negative: s(T, v2) is no
        # longer monotone in T, s(T2, v2) = s1 has no root, and Newton's method gave NaN (ideal-ee from 3 MPa at a
        # ratio of 1e4, bwr-ee from 8 MPa at 30); the refusal comes before the solve
        ("ideal-ee", 3e6, np.array([2.0, 1e4]), "ends above 2000 K"),
        ("bwr-ee", P1, 30.0, "ends above 2000 K"),
        # the isothermal real gas stays finite, but far beyond the reference equation's 2200 MPa
        ("bwr", 3.1e6, 100.0, "ends at T2 = 293.15 K, P2 = 1.93636e+12 Pa"),
    ],
)
def test_isentrope_beyond_the_models_range_is_refused(name, p1, ratio, ends):
    offending = float(np.max(ratio))
    with pytest.raises(
        ValueError, match=rf"volume_ratio = {offending!r} \(dimensionless\) is outside the allowed"
    ) as error:
        isentrope(GasModel(name), p1, T1, ratio)
    message = str(error.value)
    assert ends in message
    # the real gases' states lie above nitrogen's critical temperature (gas._check_supercritical)
    low = "126.192" if name.startswith("bwr") else "60"
    assert (f"T in [{low}, 2000] K" in message) == name.endswith("-ee")
    assert ("P up to 2.2e+09 Pa" in message) == name.startswith("bwr")


@pytest.mark.parametrize("name", ["bwr-ee", "reference-ee"])
def test_real_gas_expansion_below_the_critical_temperature_is_refused(name):
    """An isentropic expansion of a real gas ending below 126.192 K would end in the saturation dome, where the
    equations of state give negative pressures; the ideal gas has no dome and goes on."""
    with pytest.raises(ValueError, match=r"volume_ratio = 0.05 .* ends below 126.192 K"):
        isentrope(GasModel(name), 8e6, T1, 0.05)
    p2, t2 = isentrope(GasModel("ideal-ee"), 8e6, T1, 0.05)
    assert 60.0 < float(t2) < 126.192 and float(p2) > 0.0
