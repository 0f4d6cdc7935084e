"""The 4S4 strut network against closed forms: flow balance, damping, valves, orifice law, end stops, charge.

References are written out here from the network's physics (Els 2006; van der Westhuizen & Els 2015, Fig. 1),
not taken from `hpsjax.strut`: conductances G = A^2/c of restrictions in parallel add, resistances in series add,
and an isothermal (n = 1) or polytropic gas spring of volume V at pressure p has stiffness n p A^2/V.
"""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.test_util import check_grads
from helpers import central_difference
from scipy.integrate import quad

from hpsjax.gas import GAS_CONSTANT, GasModel
from hpsjax.strut import (
    Strut,
    charge,
    cylinder_pressure,
    end_stop_energy,
    end_stop_force,
    static_pressure,
)

A = Strut().piston_area  # m^2, the default piston area
RNG = np.random.default_rng(20260605)
# compiled once per strut structure; eager evaluation of the orifice Newton loops would dispatch op by op
network = jax.jit(cylinder_pressure)
charge = jax.jit(charge)


def network_inputs(n, rng=RNG):
    """A batch of valve openings, gas pressures (Pa) and displaced flows (m^3/s, up to +-2 m/s wheel speed)."""
    valves = rng.uniform(0.0, 1.0, (n, 3))
    pressures = rng.uniform(1.5e6, 6e6, (n, 2))
    flows = A * rng.uniform(-2.0, 2.0, n)
    return jnp.asarray(valves), jnp.asarray(pressures), jnp.asarray(flows)


def reference_conductances(strut, valves):
    """Branch conductances written from the topology: damper || bypass, then valve 3 in series in branch 2."""
    area2 = strut.piston_area**2
    c, cb, c3 = np.asarray(strut.damper_coefficients), np.asarray(strut.bypass_coefficients), strut.valve3_coefficient
    g1 = area2 / c[0] + valves[:, 0] * area2 / cb[0]
    g2d = area2 / c[1] + valves[:, 1] * area2 / cb[1]
    g3 = valves[:, 2] * area2 / c3
    return g1, 1.0 / (1.0 / g2d + 1.0 / g3)


# ---------------------------------------------------------------------------------------------------------------
# Linear network


def test_linear_cylinder_pressure_satisfies_flow_balance():
    strut = Strut(damper_coefficients=(2500.0, 4000.0), bypass_coefficients=(400.0, 700.0), valve3_coefficient=150.0)
    valves, pressures, flows = network_inputs(64)
    pc, q = cylinder_pressure(strut, valves, pressures, flows)
    g1, g2 = reference_conductances(strut, np.asarray(valves))
    # p_c - p_i cancels: the flows carry a rounding error of a few eps G p_c, not eps Q
    rounding = 4 * np.finfo(float).eps * (g1 + g2) * np.asarray(pc)
    assert np.all(np.abs(np.asarray(q.sum(axis=-1) - flows)) <= rounding)
    assert np.all(np.abs(np.asarray(q[:, 0]) - g1 * np.asarray(pc - pressures[:, 0])) <= rounding)
    assert np.all(np.abs(np.asarray(q[:, 1]) - g2 * np.asarray(pc - pressures[:, 1])) <= rounding)


def test_valve3_closed_isolates_accumulator_2():
    strut = Strut(gas=GasModel("ideal-isothermal"))
    valves = jnp.array([0.3, 0.7, 0.0])
    ch = charge(strut, 6000.0)
    mass = ch.gas_mass

    def step(volumes, flow):
        p = strut.gas.pressure(mass, volumes, strut.gas.ambient_temperature)
        _, q = cylinder_pressure(strut, valves, p, flow)
        return volumes - 1e-3 * q, q

    t = 1e-3 * np.arange(400)
    flows = A * 0.8 * np.sin(2 * np.pi * 2.0 * t)
    volumes, q = jax.lax.scan(step, ch.static_volumes, jnp.asarray(flows))
    assert np.all(np.asarray(q[:, 1]) == 0.0)
    assert float(volumes[1]) == float(ch.static_volumes[1])
    p_end = strut.gas.pressure(mass, volumes, strut.gas.ambient_temperature)
    assert float(p_end[1]) == pytest.approx(float(ch.static_pressure), rel=1e-14)
    # while accumulator 1 takes the whole displaced volume
    np.testing.assert_allclose(volumes[0], ch.static_volumes[0] - 1e-3 * flows.sum(), rtol=1e-12)


def damping_force(strut, valves, pressures, velocity):
    """Damping part of the strut force, (p_c - p_1) A, for a wheel velocity (m/s) at equal gas pressures."""
    pc, _ = network(strut, jnp.asarray(valves, dtype=float), jnp.asarray(pressures), strut.piston_area * velocity)
    return (pc - pressures[0]) * strut.piston_area


@pytest.mark.parametrize("damper", [800.0, 3000.0, 12000.0])
def test_single_path_damping_is_c_times_velocity(damper):
    strut = Strut(damper_coefficients=(damper, 5000.0))
    velocity = np.array([-1.5, -0.2, 0.05, 0.7, 2.0])
    force = damping_force(strut, [0.0, 0.0, 0.0], np.array([3e6, 3e6]), velocity)
    np.testing.assert_allclose(force, damper * velocity, rtol=1e-12)
    # the same force as a hydraulic resistance c/A^2 passing the displaced flow
    pc, _ = cylinder_pressure(strut, jnp.zeros(3), jnp.array([3e6, 3e6]), A * velocity)
    np.testing.assert_allclose(pc - 3e6, damper / A**2 * (A * velocity), rtol=1e-12)


@pytest.mark.parametrize("opening", [0.0, 0.25, 0.5, 1.0])
def test_bypass_valve_reduces_damping_as_parallel_conductance(opening):
    strut = Strut(damper_coefficients=(3000.0, 3000.0), bypass_coefficients=(500.0, 500.0))
    velocity = np.array([-0.8, 0.3, 1.1])
    force = damping_force(strut, [opening, 0.0, 0.0], np.array([3e6, 3e6]), velocity)
    expected = 1.0 / (1.0 / 3000.0 + opening / 500.0)
    np.testing.assert_allclose(force / velocity, expected, rtol=1e-12)


def test_both_branches_at_equal_pressure_combine_in_parallel():
    strut = Strut(damper_coefficients=(3000.0, 2000.0), bypass_coefficients=(500.0, 600.0), valve3_coefficient=150.0)
    s1, s2, s3 = 0.4, 0.6, 0.5
    c1 = 1.0 / (1.0 / 3000.0 + s1 / 500.0)
    c2 = 1.0 / (1.0 / 2000.0 + s2 / 600.0) + 150.0 / s3  # valve 3's resistance in series with branch 2
    force = damping_force(strut, [s1, s2, s3], np.array([3e6, 3e6]), np.array([0.5]))
    np.testing.assert_allclose(force / 0.5, 1.0 / (1.0 / c1 + 1.0 / c2), rtol=1e-12)


# ---------------------------------------------------------------------------------------------------------------
# Orifice law


ORIFICE = Strut(
    damper_law="orifice",
    damper_coefficients=(3000.0, 2500.0),
    bypass_coefficients=(500.0, 700.0),
    valve3_coefficient=150.0,
)


def test_orifice_newton_solve_satisfies_flow_balance():
    valves, pressures, _ = network_inputs(48)
    flows = A * jnp.asarray(RNG.uniform(-5.0, 5.0, 48))
    flows = flows.at[:4].set(0.0)
    valves = valves.at[:8, 2].set(0.0)  # include valve 3 closed
    pc, q = network(ORIFICE, valves, pressures, flows)
    scale = A * 5.0
    np.testing.assert_allclose(q.sum(axis=-1), flows, rtol=0, atol=1e-12 * scale)
    assert np.all(np.asarray(q[:8, 1]) == 0.0)
    # each branch flows from the higher to the lower pressure
    assert np.all(np.sign(q[:, 0]) * np.sign(pc - pressures[:, 0]) >= 0)
    assert np.all(np.sign(q[:, 1]) * np.sign(pc - pressures[:, 1]) >= 0)


@pytest.mark.parametrize("valves", [(0.0, 0.0, 0.0), (0.5, 0.2, 0.7), (1.0, 1.0, 1.0)])
def test_orifice_cylinder_pressure_is_monotone_in_flow(valves):
    flows = A * jnp.linspace(-4.0, 4.0, 801)
    v = jnp.broadcast_to(jnp.asarray(valves), (801, 3))
    p = jnp.broadcast_to(jnp.array([3.0e6, 3.4e6]), (801, 2))
    pc, _ = network(ORIFICE, v, p, flows)
    assert np.all(np.diff(np.asarray(pc)) > 0)
    slope = jax.jit(jax.vmap(jax.grad(lambda q, vi, pi: cylinder_pressure(ORIFICE, vi, pi, q)[0])))(flows, v, p)
    assert np.all(np.asarray(slope) > 0)


@pytest.mark.parametrize("damper", [1500.0, 3000.0, 9000.0])
def test_orifice_damper_equals_c_at_the_reference_velocity(damper):
    strut = ORIFICE.replace(damper_coefficients=(damper, 2500.0), orifice_reference_velocity=0.4)
    velocity = np.array([-0.4, 0.4])
    force = damping_force(strut, [0.0, 0.0, 0.0], np.array([3e6, 3e6]), velocity)
    np.testing.assert_allclose(force / velocity, damper, rtol=1e-6)
    # and it is a square-law orifice, not a linear damper: F/v below c under v_ref, above it beyond, and at most
    # 2c (the bleed alone) at high speed
    slow, fast = damping_force(strut, [0.0, 0.0, 0.0], np.array([3e6, 3e6]), np.array([0.04, 4.0]))
    assert slow / 0.04 < 0.8 * damper
    assert 1.2 * damper < fast / 4.0 < 2.0 * damper


@jax.jit
def orifice_pc(dampers, openings, flow):
    strut = ORIFICE.replace(damper_coefficients=dampers, bypass_valves_open=openings[:2], valve3_open=openings[2])
    return cylinder_pressure(strut, strut.valve_commands(), jnp.array([3.0e6, 3.3e6]), flow)[0]


orifice_pc_grad = jax.jit(jax.grad(orifice_pc, argnums=(0, 1)))


@pytest.mark.parametrize("velocity", [-1.2, 0.3, 2.5])
def test_orifice_pressure_gradients_match_finite_differences(velocity):
    flow = A * velocity
    dampers = np.array([3000.0, 2500.0])
    openings = np.array([0.4, 0.6, 0.5])
    g_d, g_o = orifice_pc_grad(jnp.asarray(dampers), jnp.asarray(openings), flow)
    fd_d = central_difference(
        lambda d: float(orifice_pc(jnp.asarray(d), jnp.asarray(openings), flow)), dampers, 1e-4 * dampers
    )
    fd_o = central_difference(
        lambda o: float(orifice_pc(jnp.asarray(dampers), jnp.asarray(o), flow)), openings, np.full(3, 1e-5)
    )
    np.testing.assert_allclose(g_d, fd_d, rtol=1e-6)
    np.testing.assert_allclose(g_o, fd_o, rtol=1e-6)
    assert np.all(np.abs(fd_d) > 0) and np.all(np.abs(fd_o) > 0)


def test_orifice_network_under_jit_and_vmap():
    valves, pressures, flows = network_inputs(6)

    def pc_of(v, p, q):
        return cylinder_pressure(ORIFICE, v, p, q)[0]

    single = jax.jit(pc_of)
    looped = np.array([float(single(v, p, q)) for v, p, q in zip(valves, pressures, flows)])
    np.testing.assert_allclose(jax.jit(jax.vmap(pc_of))(valves, pressures, flows), looped, rtol=1e-13)
    # the network also broadcasts over leading axes
    np.testing.assert_allclose(network(ORIFICE, valves, pressures, flows)[0], looped, rtol=1e-13)
    grads = jax.jit(jax.vmap(jax.grad(pc_of, argnums=2)))(valves, pressures, flows)
    assert np.all(np.isfinite(grads)) and np.all(np.asarray(grads) > 0)


# ---------------------------------------------------------------------------------------------------------------
# End stops


STOPS = Strut(bump_travel=0.08, rebound_travel=0.06, bump_stop_stiffness=1.5e6, bump_stop_transition=0.004)


def test_end_stops_exert_nothing_inside_the_stroke():
    x = jnp.linspace(-0.06, 0.08, 1001)
    assert np.all(np.asarray(end_stop_force(STOPS, x)) == 0.0)
    assert np.all(np.asarray(end_stop_energy(STOPS, x)) == 0.0)
    assert float(end_stop_force(STOPS, 0.081)) > 0 > float(end_stop_force(STOPS, -0.061))


@pytest.mark.parametrize("onset", [0.08, 0.084, -0.06, -0.064])  # engagement and end of the transition
def test_end_stop_force_and_stiffness_are_continuous_at_onset(onset):
    force = jax.jit(lambda x: end_stop_force(STOPS, x))
    stiffness = jax.jit(jax.grad(lambda x: end_stop_force(STOPS, x)))
    eps = 1e-9
    k = STOPS.bump_stop_stiffness
    assert abs(float(force(onset + eps)) - float(force(onset - eps))) < 2 * k * eps
    assert abs(float(stiffness(onset + eps)) - float(stiffness(onset - eps))) < 1e-4 * k
    # the limits: engagement with zero stiffness, the linear law (stiffness k) at the end of the transition
    expected = 0.0 if onset in (0.08, -0.06) else k
    assert float(stiffness(onset)) == pytest.approx(expected, abs=1e-3 * k)


@pytest.mark.parametrize("x", [0.0815, 0.1, -0.0615, -0.09])
def test_end_stop_energy_is_the_integral_of_force(x):
    force = jax.jit(lambda c: end_stop_force(STOPS, c))
    kinks = [c for c in (0.08, 0.084, -0.06, -0.064) if min(0.0, x) < c < max(0.0, x)]
    work, _ = quad(lambda c: float(force(c)), 0.0, x, points=kinks, epsabs=0.0, epsrel=1e-13)
    assert float(end_stop_energy(STOPS, x)) == pytest.approx(work, rel=1e-10)
    assert float(jax.grad(lambda c: end_stop_energy(STOPS, c))(x)) == pytest.approx(
        float(end_stop_force(STOPS, x)), rel=1e-12
    )


# ---------------------------------------------------------------------------------------------------------------
# Charge and static stiffness


@pytest.mark.parametrize("gas", ["ideal-isothermal", "bwr"])
def test_charge_masses_from_nominal_load_and_volumes_at_another(gas):
    strut = Strut(gas=GasModel(gas), accumulator_volumes=(1.2e-4, 3.5e-4))
    nominal, heavier, lighter = 5500.0, 7000.0, 4000.0
    T = strut.gas.ambient_temperature
    p_nominal = strut.atmospheric_pressure + nominal / A
    ch = charge(strut, nominal)
    np.testing.assert_allclose(strut.gas.pressure(ch.gas_mass, jnp.array([1.2e-4, 3.5e-4]), T), p_nominal, rtol=1e-12)
    np.testing.assert_allclose(ch.static_volumes, [1.2e-4, 3.5e-4], rtol=1e-12)
    assert abs(float(ch.static_offset)) < 1e-15
    for load, sign in [(heavier, 1.0), (lighter, -1.0)]:
        other = charge(strut, nominal, load)
        np.testing.assert_allclose(other.gas_mass, ch.gas_mass, rtol=1e-14)
        p = strut.atmospheric_pressure + load / A
        assert float(other.static_pressure) == pytest.approx(p, rel=1e-14)
        np.testing.assert_allclose(strut.gas.pressure(other.gas_mass, other.static_volumes, T), p, rtol=1e-12)
        # a heavier load compresses the strut beyond the nominal position: the displaced oil fills the lost gas volume
        assert np.sign(float(other.static_offset)) == sign
        expected = (1.2e-4 + 3.5e-4 - float(jnp.sum(other.static_volumes))) / A
        assert float(other.static_offset) == pytest.approx(expected, rel=1e-12)
        if gas == "ideal-isothermal":
            np.testing.assert_allclose(other.static_volumes, np.array([1.2e-4, 3.5e-4]) * p_nominal / p, rtol=1e-12)
            np.testing.assert_allclose(
                other.gas_mass, np.array([1.2e-4, 3.5e-4]) * p_nominal / (GAS_CONSTANT * T), rtol=1e-12
            )


def test_charge_gradients_match_finite_differences():
    strut = Strut(gas=GasModel("bwr"))

    def charged(loads):
        ch = charge(strut, loads[0], loads[1])
        return jnp.concatenate([ch.gas_mass * 1e3, ch.static_volumes * 1e4, ch.static_offset[None] * 1e2])

    loads = np.array([5500.0, 7000.0])
    jacobian = np.asarray(jax.jit(jax.jacfwd(charged))(jnp.asarray(loads)))
    fd = np.stack(
        [
            (np.asarray(charged(jnp.asarray(loads + e))) - np.asarray(charged(jnp.asarray(loads - e)))) / 2.0
            for e in np.eye(2)
        ],
        axis=-1,
    )
    np.testing.assert_allclose(jacobian, fd, rtol=1e-6)
    assert np.all(jacobian[:2, 1] == 0.0)  # the masses are fixed by the nominal load alone
    assert np.all(np.abs(fd[:, 0]) > 0) and np.all(np.abs(fd[2:, 1]) > 0)


@functools.partial(jax.jit, static_argnames="valve3_closed")
def quasi_static_force(strut, ch, valves, compression, valve3_closed=False):
    """Strut gas force (N) after the accumulators have settled (no flow, Q = 0) at a compression x (m).

    The displaced volume A x leaves the gas; with valve 3 open oil moves between the accumulators until the flow
    through branch 1 vanishes, found here by Newton on V_1 with the branch flows of `cylinder_pressure`.
    """
    T = jnp.full(2, strut.gas.ambient_temperature)
    total = jnp.sum(ch.static_volumes) - strut.piston_area * compression

    def branch1_flow(v1):
        volumes = jnp.stack([v1, total - v1])
        return cylinder_pressure(strut, valves, strut.gas.pressure(ch.gas_mass, volumes, T), 0.0)[1][0]

    if valve3_closed:
        volumes = ch.static_volumes - jnp.array([strut.piston_area * compression, 0.0])
    else:

        def newton(_, v1):
            q, dq = jax.jvp(branch1_flow, (v1,), (jnp.ones_like(v1),))
            return v1 - q / dq

        v1 = ch.static_volumes[0] - strut.piston_area * compression * ch.static_volumes[0] / jnp.sum(ch.static_volumes)
        v1 = jax.lax.fori_loop(0, 30, newton, v1)
        volumes = jnp.stack([v1, total - v1])
    T = T * (ch.static_volumes / volumes) ** (strut.gas.exponent() - 1.0) if strut.gas.name == "ideal-adiabatic" else T
    pc, q = cylinder_pressure(strut, valves, strut.gas.pressure(ch.gas_mass, volumes, T), 0.0)
    return (pc - strut.atmospheric_pressure) * strut.piston_area, q


@pytest.mark.parametrize("gas, exponent", [("ideal-isothermal", 1.0), ("ideal-adiabatic", 1.4)])
def test_valve3_closed_gives_single_accumulator_stiffness(gas, exponent):
    strut = Strut(gas=GasModel(gas, polytropic_exponent=None if gas == "ideal-isothermal" else exponent))
    ch = charge(strut, 6000.0)
    valves = jnp.array([0.0, 0.0, 0.0])
    force, q = quasi_static_force(strut, ch, valves, 0.0, valve3_closed=True)
    assert float(force) == pytest.approx(6000.0, rel=1e-12)
    assert float(jnp.max(jnp.abs(q))) < 1e-18
    k = jax.jacfwd(lambda x: quasi_static_force(strut, ch, valves, x, valve3_closed=True)[0])(0.0)
    p, v1 = float(ch.static_pressure), float(ch.static_volumes[0])
    assert float(k) == pytest.approx(exponent * p * A**2 / v1, rel=1e-10)


def test_valve3_open_gives_combined_accumulator_stiffness():
    strut = Strut(gas=GasModel("ideal-isothermal"))
    ch = charge(strut, 6000.0)
    for valves in (jnp.array([0.0, 0.0, 1.0]), jnp.array([0.3, 0.8, 0.5])):
        k = jax.jacfwd(lambda x, v=valves: quasi_static_force(strut, ch, v, x)[0])(0.0)
        p, total = float(ch.static_pressure), float(jnp.sum(ch.static_volumes))
        assert float(k) == pytest.approx(A**2 * p / total, rel=1e-10)
        # far from the single-accumulator stiffness: the test tells the two topologies apart
        assert float(k) < 0.5 * A**2 * p / float(ch.static_volumes[0])
        _force, q = quasi_static_force(strut, ch, valves, 0.01)
        assert float(jnp.max(jnp.abs(q))) < 1e-15


def test_static_pressure_carries_the_load():
    strut = Strut()
    assert float(static_pressure(strut, 6000.0)) == pytest.approx(strut.atmospheric_pressure + 6000.0 / A, rel=1e-15)


# ---------------------------------------------------------------------------------------------------------------
# Defaults inside the sources' operating range (issue 11, item 5)


def test_default_strut_works_at_the_sources_pressures():
    """Els (2006, ch. 2, after Els 1993): static 6-10 MPa, at most 40 MPa. At the default corner load the static
    pressure is in range, and an isentropic compression of the real gas (CoolProp, Span et al. 2000) through the
    whole bump stroke stays below 40 MPa with accumulator 1 alone and with both, from 500 to 760 kg per corner."""
    coolprop = pytest.importorskip("CoolProp.CoolProp")
    from hpsjax.vehicle import GRAVITY, QuarterCar

    strut = Strut()
    T = strut.gas.ambient_temperature
    for corner in (500.0, QuarterCar().sprung_mass, 760.0):
        p = strut.atmospheric_pressure + corner * GRAVITY / strut.piston_area
        if corner == QuarterCar().sprung_mass:
            assert 6e6 <= p <= 10e6, p
        rho = coolprop.PropsSI("D", "P", p, "T", T, "Nitrogen")
        entropy = coolprop.PropsSI("S", "P", p, "T", T, "Nitrogen")
        for volume in (strut.accumulator_volumes[0], sum(strut.accumulator_volumes)):
            end = volume - strut.piston_area * strut.bump_travel
            assert end > 0
            p_end = coolprop.PropsSI("P", "D", rho * volume / end, "S", entropy, "Nitrogen")
            assert p_end < 40e6, (corner, volume, p_end)


# ---------------------------------------------------------------------------------------------------------------
# Thermal time constant scaled with the accumulator's size (issue 11, item 6)


def test_thermal_time_constants_scale_with_the_cube_root_of_volume():
    gas = GasModel("bwr-ee", thermal_time_constant=6.0)
    fixed = Strut(gas=gas, accumulator_volumes=(1.5e-4, 1.2e-3))
    np.testing.assert_array_equal(fixed.thermal_time_constants(), [6.0, 6.0])
    assert fixed.accumulator_gas() is fixed.gas
    scaled = fixed.replace(thermal_time_constant_reference_volume=1.5e-4)
    # tau = m c_v/(h A_w) with m ~ V and A_w ~ V^(2/3): eight times the volume, twice the time constant
    np.testing.assert_allclose(scaled.thermal_time_constants(), [6.0, 12.0], rtol=1e-14)
    np.testing.assert_allclose(scaled.accumulator_gas(1).thermal_time_constant, 12.0, rtol=1e-14)

    @jax.jit
    def taus(x):
        return fixed.replace(
            accumulator_volumes=x[:2], thermal_time_constant_reference_volume=x[2]
        ).thermal_time_constants()

    check_grads(taus, (jnp.array([1.5e-4, 1.2e-3, 4e-4]),), order=2, modes=("fwd", "rev"), eps=1e-7)
    with pytest.raises(ValueError, match=r"thermal_time_constant_reference_volume = -0.001 m\^3"):
        fixed.replace(thermal_time_constant_reference_volume=-1e-3).validate()


@pytest.mark.parametrize("accumulators", [2, 1])
def test_each_accumulator_relaxes_with_its_own_time_constant(accumulators):
    """At rest with valve 3 closed and the gas away from ambient, no oil flows and the energy equation reduces
    to dT_i/dt = (T_a - T_i)/tau_i with tau_i = tau (V_i/V_ref)^(1/3)."""
    from hpsjax import simulation as sim
    from hpsjax.vehicle import QuarterCar

    strut = Strut(
        gas=GasModel("bwr-ee"),
        valve3_open=0.0,
        accumulators=accumulators,
        accumulator_volumes=(1.5e-4, 1.2e-3),
        thermal_time_constant_reference_volume=4e-4,
    )
    setup = jax.jit(sim.make_setup)(QuarterCar(), strut)
    temperatures = jnp.array([[310.0, 330.0]])
    y = sim.initial_state(setup)._replace(gas_temperature=temperatures)
    dy, out = jax.jit(sim.derivatives)(setup, y, jnp.zeros(1), jnp.zeros(1), 0.0, y.valves)
    tau = 6.0 * (np.array([1.5e-4, 1.2e-3]) / 4e-4) ** (1.0 / 3.0)
    expected = (293.15 - np.array([310.0, 330.0])) / tau
    if accumulators == 1:
        expected[1] = 0.0  # accumulator 2 of the one-accumulator topology is frozen at its static charge
    np.testing.assert_allclose(np.asarray(dy.gas_temperature)[0], expected, rtol=1e-12)
    np.testing.assert_allclose(np.asarray(dy.gas_volume), 0.0, atol=1e-18)
