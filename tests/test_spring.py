"""The single-accumulator gas spring against closed forms, thermodynamic identities, CoolProp and brute force."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hpsjax import gas
from hpsjax import spring as sp
from hpsjax.gas import GasModel

AREA, VOLUME, PRESSURE = 1.9635e-3, 4.0e-4, 3.1e6
X = np.linspace(-0.1, 0.1, 9)


def make(model="ideal-ee", tau=6.0, **kw):
    return sp.GasSpring(
        piston_area=AREA,
        static_volume=VOLUME,
        static_pressure=PRESSURE,
        gas=GasModel(model, thermal_time_constant=tau),
        **kw,
    )


@pytest.mark.parametrize("model", ["ideal-isothermal", "ideal-ee", "ideal-adiabatic"])
def test_isothermal_ideal_gas_is_boyle(model):
    s = make(model)
    expected = AREA * (PRESSURE * VOLUME / (VOLUME - AREA * X) - s.atmospheric_pressure)
    np.testing.assert_allclose(sp.isothermal_force(s, X), expected, rtol=1e-12)


def test_adiabatic_ideal_gas_is_p_v_gamma():
    s = make("ideal-ee")
    g = float(gas.ideal_gamma(s.gas.ambient_temperature))
    expected = AREA * (PRESSURE * (VOLUME / (VOLUME - AREA * X)) ** g - s.atmospheric_pressure)
    np.testing.assert_allclose(sp.adiabatic_force(s, X), expected, rtol=1e-12)


def test_static_rate_equals_meller_with_n_1_and_gamma():
    s = make("ideal-ee")
    g = float(gas.ideal_gamma(s.gas.ambient_temperature))
    np.testing.assert_allclose(sp.tangent_stiffness(sp.isothermal_force, s), sp.meller_rate(s, 1.0), rtol=1e-12)
    np.testing.assert_allclose(sp.tangent_stiffness(sp.adiabatic_force, s), sp.meller_rate(s, g), rtol=1e-12)
    np.testing.assert_allclose(sp.meller_rate(s), 1.35 * PRESSURE * AREA**2 / VOLUME, rtol=1e-15)


def test_bwr_adiabatic_rate_is_gamma_times_isothermal_rate():
    # thermodynamic identity K_s / K_T = c_p / c_v links the isentrope to heat_capacity_ratio
    s = make("bwr-ee").replace(static_pressure=15e6)
    ratio = sp.tangent_stiffness(sp.adiabatic_force, s) / sp.tangent_stiffness(sp.isothermal_force, s)
    np.testing.assert_allclose(ratio, sp.static_heat_capacity_ratio(s), rtol=1e-9)


def test_bwr_isentrope_equals_energy_equation_without_heat_transfer():
    s = make("bwr-ee", tau=1e12).replace(static_pressure=10e6)
    n = 400
    dt = 0.25 / n  # a quarter cycle at 1 Hz: x from 0 to the amplitude
    x, xdot = sp.sinusoid(0.08, 1.0, dt, n)
    r = sp.displacement_response(s, x, xdot, dt)
    np.testing.assert_allclose(r.force, sp.adiabatic_force(s, r.displacement), rtol=1e-9)


def test_bwr_gamma_against_coolprop():
    CP = pytest.importorskip("CoolProp.CoolProp")
    for p in (1e6, 10e6, 20e6):
        s = make("bwr-ee").replace(static_pressure=p)
        T = s.gas.ambient_temperature
        ref = CP.PropsSI("Cpmass", "T", T, "P", p, "Nitrogen") / CP.PropsSI("Cvmass", "T", T, "P", p, "Nitrogen")
        assert abs(float(sp.static_heat_capacity_ratio(s)) / ref - 1) < 0.02


def test_tangent_and_secant_stiffness_closed_forms():
    # Saravanakumar et al. (2018), Eqs. 8, 11, 13: zero force at atmospheric charge V0
    p0, v0, a = gas.STANDARD_ATMOSPHERE, 5e-3, 2e-3
    s = sp.GasSpring(piston_area=a, static_volume=v0, static_pressure=p0, gas=GasModel("ideal-isothermal"))
    x_s = float(sp.isothermal_equilibrium(s, 6000.0))
    force = p0 * a**2 * x_s / (v0 - a * x_s)
    np.testing.assert_allclose(force, 6000.0, rtol=1e-10)
    np.testing.assert_allclose(
        sp.tangent_stiffness(sp.isothermal_force, s, x_s), p0 * v0 * a**2 / (v0 - a * x_s) ** 2, rtol=1e-10
    )
    z = 0.05
    f_z = p0 * a**2 * (x_s + z) / (v0 - a * (x_s + z))
    np.testing.assert_allclose(sp.secant_stiffness(sp.isothermal_force, s, x_s, z), (f_z - 6000.0) / z, rtol=1e-9)


def anelastic(gamma, omega_tau):
    """Independent statement of the linear anelastic model: K/K_T = (1 + i a gamma)/(1 + i a)."""
    k = (1 + 1j * omega_tau * gamma) / (1 + 1j * omega_tau)
    return k, k.imag / k.real


@pytest.mark.parametrize("model", ["ideal-ee", "bwr-ee"])
def test_small_amplitude_loss_factor_and_energy_match_anelastic_closed_form(model):
    s = make(model)
    tau, amplitude = 6.0, 1e-3
    gamma = float(sp.static_heat_capacity_ratio(s))
    k_t = float(sp.isothermal_rate(s))
    f = np.array([0.005, 1 / (2 * np.pi * tau * np.sqrt(gamma)), 0.3])  # below, at and above the peak
    r = jax.vmap(lambda fr: sp.periodic_response(s, amplitude, fr, 512))(jnp.asarray(f))
    k, eta = anelastic(gamma, 2 * np.pi * f * tau)
    np.testing.assert_allclose(sp.loss_factor(r), eta, rtol=1e-3)
    np.testing.assert_allclose(sp.loop_energy(r), np.pi * k_t * k.imag * amplitude**2, rtol=1e-3)
    # the peak value (gamma - 1)/(2 sqrt(gamma))
    np.testing.assert_allclose(sp.loss_factor(r)[1], (gamma - 1) / (2 * np.sqrt(gamma)), rtol=1e-3)
    if model == "ideal-ee":
        np.testing.assert_allclose(gamma, gas.ideal_gamma(s.gas.ambient_temperature), rtol=1e-14)
        np.testing.assert_allclose(k_t, PRESSURE * AREA**2 / VOLUME, rtol=1e-12)


@pytest.mark.parametrize("model", ["ideal-ee", "bwr-ee"])
def test_loop_area_equals_heat_rejected(model):
    # first law over a settled cycle: oint F dx = -oint P dV = -oint Qdot dt
    s = make(model)
    r = sp.periodic_response(s, 0.04, 0.03, 512)
    e, q = float(sp.loop_energy(r)), float(sp.cycle_heat(r))
    assert e > 1.0
    np.testing.assert_allclose(-q, e, rtol=1e-6)
    pdv = -float(jnp.sum(r.gas_pressure * (-AREA * r.displacement_rate)) * (r.time[1] - r.time[0]))
    np.testing.assert_allclose(pdv, e, rtol=1e-10)


def test_shooting_equals_brute_force_settling():
    s = make("bwr-ee", tau=1.0)
    f, n, cycles = 0.2, 256, 8  # f tau = 0.2: the start-up transient decays by exp(-40)
    dt = 1.0 / (f * n)
    x, xdot = sp.sinusoid(0.03, f, dt, cycles * n)
    brute = sp.displacement_response(s, x, xdot, dt)
    last = slice(-n - 1, -1)
    shot = sp.periodic_response(s, 0.03, f, n)
    np.testing.assert_allclose(brute.gas_temperature[last], shot.gas_temperature, rtol=1e-10)
    np.testing.assert_allclose(brute.force[last], shot.force, rtol=1e-10)


def test_isothermal_and_polytropic_models_have_no_loop():
    for model in ("ideal-isothermal", "bwr", "ideal-adiabatic"):
        r = sp.periodic_response(make(model), 0.04, 0.05, 256)
        assert abs(float(sp.loop_energy(r))) < 1e-9 * float(jnp.max(r.force)) * 0.04
        assert abs(float(sp.loss_factor(r))) < 1e-9


def test_characteristic_gradients():
    from jax.test_util import check_grads

    s = make("bwr-ee").replace(static_pressure=8e6)
    check_grads(lambda x: sp.adiabatic_force(s, x), (jnp.array([-0.05, 0.07]),), order=1, modes=["fwd"])


def test_steps_per_cycle_and_errors():
    assert sp.steps_per_cycle(10.0, 6.0) == 256
    assert sp.steps_per_cycle(1e-4, 6.0) == 8192
    with pytest.raises(ValueError, match="frequency"):
        sp.steps_per_cycle(0.0, 6.0)
    with pytest.raises(ValueError, match="load"):
        sp.gas_spring_for_load(-1.0)
    with pytest.raises(ValueError, match="static_volume"):
        make().replace(static_volume=-1.0).validate()


@pytest.mark.parametrize(
    "force",
    [sp.isothermal_force, sp.adiabatic_force, lambda s, x: sp.polytropic_force(s, x, 1.4)],
    ids=["isothermal", "adiabatic", "polytropic"],
)
def test_characteristics_refuse_a_stroke_beyond_the_gas_volume(force):
    # the jitted characteristic could not run the stroke check: beyond V_s/A = 0.2037 m it gave a negative force
    s = make("ideal-ee")
    with pytest.raises(
        ValueError, match=r"displacement = 0.3 m is outside the allowed range \(-inf, V_s/A = 0.2037\) m"
    ):
        force(s, np.array([0.05, 0.3]))
    with pytest.raises(TypeError, match=r"spring = 'a spring' is not an hpsjax.spring.GasSpring"):
        force("a spring", 0.05)
    # traced (tangent_stiffness is jitted; a gradient with respect to the spring), the check is skipped
    assert float(sp.tangent_stiffness(force, s, 0.05)) > 0.0
    assert float(jax.grad(lambda p: force(s.replace(static_pressure=p), 0.05))(PRESSURE)) > 0.0
