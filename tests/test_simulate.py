"""Verification of the RK4 simulation: order, SciPy Radau, energy balance, rest, stiffness, gradients, transforms.

Excitations are analytic functions of time (Gaussian bumps, a Gaussian lateral-acceleration pulse), sampled at the
half steps t_k = k dt/2 that the RK4 step uses, so the references below (a finer RK4, SciPy's Radau) see exactly
the same continuous inputs.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import central_difference
from jax.flatten_util import ravel_pytree
from scipy.integrate import solve_ivp
from scipy.special import erf

from hpsjax import metrics
from hpsjax import simulation as sim
from hpsjax.gas import GAS_MODELS, GasModel
from hpsjax.road import HalfCosineBump, iso8608_profile, sample_road
from hpsjax.strut import Strut
from hpsjax.vehicle import GRAVITY, QuarterCar, RollPlane


def gaussian(t, height, centre, width, xp=np):
    """h exp(-((t - t_c)/w)^2) and its time derivative (smooth, so the RK4 order is not spoiled by the input)."""
    value = height * xp.exp(-(((t - centre) / width) ** 2))
    return value, -2.0 * (t - centre) / width**2 * value


def half_step_times(dt, duration):
    n = round(duration / dt)
    return n, 0.5 * dt * np.arange(2 * n + 1)


def excitation(dt, duration, road, lateral=None, n_struts=1):
    """Excitation from road(t, xp) -> (height, rate) of shape (W, ...) and lateral(t, xp) -> a_y, at half steps."""
    _, t = half_step_times(dt, duration)
    height, rate = road(t, np)
    ay = np.zeros_like(t) if lateral is None else lateral(t, np)
    shape = (n_struts, t.size)
    return sim.Excitation(
        jnp.asarray(np.broadcast_to(height, shape)), jnp.asarray(np.broadcast_to(rate, shape)), jnp.asarray(ay)
    )


def final_inputs(ex):
    return ex.road_height[:, -1], ex.road_rate[:, -1], ex.lateral_acceleration[-1]


# ---------------------------------------------------------------------------------------------------------------
# Integrator order


def test_rk4_converges_with_order_four():
    strut = Strut(gas=GasModel("ideal-ee"))

    def road(t, xp):
        return gaussian(t, 0.04, 0.3, 0.05, xp)

    duration, stride, reference_dt = 1.0, 4e-3, 1.25e-4  # errors compared on a common grid of 4 ms up to 1 s
    n = round(duration / reference_dt)

    def compression(dt):
        # every run takes n steps (one compilation); the coarse ones simply run on past 1 s
        history = sim.simulate(QuarterCar(), strut, excitation(dt, n * dt, road), dt, outputs=("compression",)).history[
            "compression"
        ][0]
        return np.asarray(history)[: round(duration / dt) : round(stride / dt)]

    reference = compression(reference_dt)
    steps = np.array([4e-3, 2e-3, 1e-3])
    errors = np.array([np.max(np.abs(compression(dt) - reference)) for dt in steps])
    slope = np.polyfit(np.log(steps), np.log(errors), 1)[0]
    assert 3.6 < slope < 4.4, (slope, errors)
    assert errors[-1] < 1e-8  # m; measured 6e-9 against a peak compression of 4 cm


def test_rk4_keeps_order_four_on_a_sampled_iso_road():
    """On an ISO 8608 road sampled every 0.05 m, at 15 m/s (a sample every 3.33 ms) and steps of 1, 0.5 and
    0.25 ms (samples inside steps): the spline road keeps RK4's fourth order; the straight lines between the
    samples lose it."""
    speed, duration, reference_dt, stride = 15.0, 0.4, 6.25e-5, 1e-3
    road = iso8608_profile("C", speed * duration + 1.0, seed=8608, ramp_length=0.0)
    strut = Strut(gas=GasModel("bwr-ee"), valve3_open=0.0, damper_law="linear", accumulators=1)
    n = round(duration / reference_dt)

    def compression(dt, interpolate):
        steps = round(duration / dt)
        s = speed * 0.5 * dt * np.arange(2 * n + 1)  # every run takes n steps (one compilation)
        height, rate = interpolate(s)
        ex = sim.Excitation(jnp.asarray(height)[None], jnp.asarray(rate)[None], jnp.zeros(2 * n + 1))
        history = sim.simulate(QuarterCar(), strut, ex, dt, outputs=("compression",)).history["compression"][0]
        return np.asarray(history)[: steps : round(stride / dt)]

    def spline(s):
        return np.asarray(road.height(s)), speed * np.asarray(road.slope(s))

    def straight_lines(s):
        grid, z = np.asarray(road.grid_distance), np.asarray(road.grid_height)
        index = np.clip(np.searchsorted(grid, s, side="right") - 1, 0, grid.size - 2)
        return np.interp(s, grid, z), speed * (np.diff(z) / np.diff(grid))[index]

    steps = np.array([1e-3, 5e-4, 2.5e-4])
    slopes, finest = {}, {}
    for name, interpolate in (("spline", spline), ("straight lines", straight_lines)):
        reference = compression(reference_dt, interpolate)
        errors = np.array([np.max(np.abs(compression(dt, interpolate) - reference)) for dt in steps])
        slopes[name] = np.polyfit(np.log(steps), np.log(errors), 1)[0]
        finest[name] = errors[-1]
    # measured: spline 3.99 (errors 1.9e-8, 1.3e-9, 7.7e-11 m), straight lines 3.01 (1.1e-7, 1.4e-8, 1.6e-9 m)
    assert 3.6 < slopes["spline"] < 4.4, slopes
    assert slopes["straight lines"] < 3.4, slopes
    assert finest["spline"] < 0.1 * finest["straight lines"], finest


# ---------------------------------------------------------------------------------------------------------------
# Agreement with SciPy's Radau


def roll_road(t, xp):
    left = gaussian(t, 0.03, 0.3, 0.04, xp)
    right = gaussian(t, 0.015, 0.35, 0.04, xp)
    return xp.stack([left[0], right[0]]), xp.stack([left[1], right[1]])


def roll_lateral(t, xp):
    return gaussian(t, 3.0, 0.8, 0.15, xp)[0]


CASES = {
    "quarter-car": (QuarterCar(), lambda t, xp: tuple(v[None] for v in gaussian(t, 0.03, 0.3, 0.04, xp)), None),
    "roll-plane": (RollPlane(), roll_road, roll_lateral),
}


def radau_history(vehicle, strut, road, lateral, dt, duration):
    """Outputs at the RK4 sample times from SciPy's Radau on `derivatives` (state flattened, jitted RHS and
    Jacobian), with the road and lateral acceleration as continuous functions of time."""
    w = vehicle.n_struts
    setup = sim.make_setup(vehicle, strut)
    y0, unravel = ravel_pytree(sim.initial_state(setup))
    commands = jnp.broadcast_to(strut.valve_commands(), (w, 3))

    def lateral_at(t):
        return 0.0 * t if lateral is None else lateral(t, jnp)

    def evaluate(t, y):
        height, rate = road(t, jnp)
        return sim.derivatives(setup, unravel(y), height, rate, lateral_at(t), commands)

    rhs = jax.jit(lambda t, y: ravel_pytree(evaluate(t, y)[0])[0])
    n = round(duration / dt)
    # Radau's own finite-difference Jacobian: it is evaluated only a few times on this problem
    solution = solve_ivp(
        lambda t, y: np.asarray(rhs(t, y)),
        (0.0, duration),
        np.asarray(y0),
        method="Radau",
        rtol=1e-9,
        atol=1e-12,
        t_eval=dt * np.arange(n),
        first_step=1e-4,
    )
    assert solution.success, solution.message
    outputs = jax.jit(jax.vmap(lambda t, y: evaluate(t, y)[1]))(jnp.asarray(solution.t), jnp.asarray(solution.y.T))
    return sim.Trajectory({k: jnp.moveaxis(v, 0, -1) for k, v in outputs.items()}, None, setup)


@pytest.mark.parametrize("case", list(CASES))
def test_agrees_with_scipy_radau(case):
    vehicle, road, lateral = CASES[case]
    strut, dt, duration = Strut(), 1e-3, 1.2
    ex = excitation(dt, duration, road, lateral, vehicle.n_struts)
    rk4 = sim.simulate(vehicle, strut, ex, dt)
    radau = radau_history(vehicle, strut, road, lateral, dt, duration)
    ours, theirs = sim.summary_metrics(rk4, dt), sim.summary_metrics(radau, dt)
    assert float(ours["min_tyre_force"]) > 0  # smooth case: no lift-off
    names = [
        "max_compression",
        "peak_gas_pressure",
        "rms_sprung_acceleration",
        "wk_rms_sprung_acceleration",
        "dynamic_tyre_load_rms",
    ] + (["rms_roll_angle", "peak_roll_angle"] if case == "roll-plane" else [])
    for name in names:
        # issue 3 asks for 0.1 %; measured 1e-7 (RK4 at dt = 1 ms), so hold it to 1e-5
        assert float(ours[name]) == pytest.approx(float(theirs[name]), rel=1e-5), name
    comp, comp_ref = np.asarray(rk4.history["compression"]), np.asarray(radau.history["compression"])
    assert np.max(np.abs(comp - comp_ref)) < 1e-5 * np.max(np.abs(comp_ref))


# ---------------------------------------------------------------------------------------------------------------
# Energy balance


# compiled: evaluated eagerly, the BWR internal energy and the network would dispatch op by op
derivatives = jax.jit(sim.derivatives)
mechanical_energy = jax.jit(sim.mechanical_energy)


def energy_residual(vehicle, strut, ex, dt):
    """Residual of int(P_in) dt = Delta E + int(P_diss) dt - int(Q_heat) dt (trapezoid on the step starts and the
    final state), with P_in the road power plus, where the library reports it, the power of the manoeuvre."""
    tr = sim.simulate(vehicle, strut, ex, dt)
    setup, h = tr.setup, tr.history
    commands = jnp.broadcast_to(strut.valve_commands(), (vehicle.n_struts, 3))
    _, last = derivatives(setup, tr.final_state, *final_inputs(ex), commands)

    def integral(name):
        if name not in h:
            return 0.0
        power = np.append(np.asarray(h[name]), float(last[name]))
        return dt * (power.sum() - 0.5 * (power[0] + power[-1]))

    road_work = integral("road_power") + integral("manoeuvre_power")
    e0 = mechanical_energy(setup, sim.initial_state(setup), ex.road_height[:, 0])
    e1 = mechanical_energy(setup, tr.final_state, ex.road_height[:, -1])
    dissipated = integral("dissipated_power")
    residual = road_work - float(e1 - e0) - dissipated + integral("heat_to_gas")
    return residual, road_work, dissipated, tr


@pytest.mark.parametrize("tyre_damping", [0.0, 800.0])
@pytest.mark.parametrize("gas", ["bwr-ee", "ideal-isothermal"])
def test_energy_balance_quarter_car(gas, tyre_damping):
    dt, duration = 2.5e-4, 1.0
    # 35 mm: the highest bump the default corner (275 kN/m tyre, 7.4 MPa strut) rides without lift-off
    ex = excitation(dt, duration, lambda t, xp: gaussian(t, 0.035, 0.3, 0.04, xp))
    residual, road_work, dissipated, tr = energy_residual(
        QuarterCar(tyre_damping=tyre_damping), Strut(gas=GasModel(gas)), ex, dt
    )
    assert float(jnp.min(tr.history["tyre_force"])) > 0  # no lift-off
    gross = dt * np.sum(np.abs(np.asarray(tr.history["road_power"])))
    assert road_work > 150.0 and gross > 400.0  # J: the road does real work, so the balance can fail
    assert dissipated > 0.9 * road_work
    # issue 3 asks for 0.5 %; measured 4e-10 of the road work
    assert abs(residual) < 1e-6 * road_work, (residual, road_work)


ROLL_ENERGY_CASES = {
    # one-sided bump: the body rolls, and the gravity moment m g h sin(phi) stores m g h (1 - cos(phi))
    "bump-left": (
        lambda t, xp: (
            xp.stack([gaussian(t, 0.04, 0.3, 0.04, xp)[0], 0.0 * t]),
            xp.stack([gaussian(t, 0.04, 0.3, 0.04, xp)[1], 0.0 * t]),
        ),
        None,
        0.5,
    ),
    # flat road, a lateral-acceleration pulse: the manoeuvre's inertial load does the work (on the body, and
    # through the links and the unsprung masses' inertia on the wheels)
    "lateral-pulse": (
        lambda t, xp: (xp.zeros((2,) + t.shape), xp.zeros((2,) + t.shape)),
        lambda t, xp: gaussian(t, 5.0, 0.6, 0.15, xp)[0],
        1.2,
    ),
}
# the same pulse with the struts inboard of the tyres (motion ratio 1.2/1.486 on travel and force); more damping,
# since the wheel sees r^2 of it
ROLL_ENERGY_CASES["lateral-pulse-motion-ratio"] = ROLL_ENERGY_CASES["lateral-pulse"][:1] + (
    lambda t, xp: gaussian(t, 4.5, 0.6, 0.15, xp)[0],
    1.2,
)
ROLL_ENERGY_SETUPS = {
    "lateral-pulse-motion-ratio": (RollPlane(strut_spacing=1.2), Strut(damper_coefficients=(6000.0, 6000.0)))
}


@pytest.mark.parametrize("case", list(ROLL_ENERGY_CASES))
def test_energy_balance_roll_plane(case):
    """The identity of `mechanical_energy`'s docstring for the roll plane (fails today: see the report)."""
    road, lateral, duration = ROLL_ENERGY_CASES[case]
    vehicle, strut = ROLL_ENERGY_SETUPS.get(case, (RollPlane(), Strut()))
    dt = 2.5e-4
    ex = excitation(dt, duration, road, lateral, n_struts=2)
    residual, road_work, dissipated, tr = energy_residual(vehicle, strut, ex, dt)
    assert float(jnp.min(tr.history["tyre_force"])) > 0
    assert dissipated > 150.0  # J
    phi = float(tr.final_state.body_position[1])
    roll_potential = vehicle.sprung_mass * GRAVITY * vehicle.cg_height_above_roll_axis * (1.0 - np.cos(phi))
    # the same bound as the quarter car's (measured there: 4e-10)
    assert abs(residual) < 1e-6 * dissipated, (
        f"energy residual {residual:.4g} J of {dissipated:.4g} J dissipated (roll potential at the end "
        f"m g h (1 - cos phi) = {roll_potential:.4g} J; road work {road_work:.4g} J)"
    )


# ---------------------------------------------------------------------------------------------------------------
# Rest stays at rest


# the reference models (slow to compile) on the quarter car only; tests/test_gas_conformance.py covers them fully
REST_CASES = [
    (gas, vehicle)
    for gas in GAS_MODELS
    for vehicle in (QuarterCar(), RollPlane())
    if not gas.startswith("reference") or isinstance(vehicle, QuarterCar)
]
REST_CASES.append(("bwr-ee", QuarterCar(nominal_sprung_mass=540.0)))  # charged at another load: static offset


@pytest.mark.parametrize(
    "gas, vehicle",
    REST_CASES,
    ids=[f"{g}-{type(v).__name__}{'-off-nominal' if v.nominal_sprung_mass else ''}" for g, v in REST_CASES],
)
def test_rest_stays_at_rest(gas, vehicle):
    dt, duration, w = 2e-3, 10.0, vehicle.n_struts
    n, _ = half_step_times(dt, duration)
    flat = sim.Excitation(jnp.zeros((w, 2 * n + 1)), jnp.zeros((w, 2 * n + 1)), jnp.zeros(2 * n + 1))
    tr = sim.simulate(vehicle, Strut(gas=GasModel(gas)), flat, dt, outputs=("body_position", "compression"))
    assert np.max(np.abs(np.asarray(tr.history["body_position"]))) < 1e-9
    assert np.max(np.abs(np.asarray(tr.history["compression"]))) < 1e-9
    assert np.max(np.abs(np.asarray(tr.final_state.unsprung_position))) < 1e-9
    np.testing.assert_allclose(tr.final_state.gas_volume, tr.setup.charge.static_volumes, rtol=1e-10)


# ---------------------------------------------------------------------------------------------------------------
# Valve 3 closed: the single-accumulator stiffness, from the body's free vibration


def body_mode_frequency(spring, vehicle):
    """Lower natural frequency (Hz) of the undamped two-mass model with strut spring `spring` and the tyre."""
    k_t = vehicle.tyre_stiffness
    stiffness = np.array([[spring, -spring], [-spring, spring + k_t]])
    mass = np.diag([vehicle.sprung_mass, vehicle.unsprung_mass])
    return np.sqrt(np.min(np.linalg.eigvals(np.linalg.solve(mass, stiffness)).real)) / (2 * np.pi)


@pytest.mark.parametrize("valve3_open", [0.0, 1.0])
def test_free_vibration_shows_the_connected_gas_volume(valve3_open):
    vehicle = QuarterCar()
    # light damping so that the damped frequency is the natural one (zeta < 1 %)
    strut = Strut(
        gas=GasModel("ideal-isothermal"),
        damper_coefficients=(100.0, 100.0),
        valve3_coefficient=10.0,
        valve3_open=valve3_open,
    )
    rise = 5e-4  # m, a smooth road step: small, so the gas spring is linear to 1 %

    def road(t, xp):
        return 0.5 * rise * (1 + erf((t - 0.1) / 0.02)), gaussian(t, rise / (0.02 * np.sqrt(np.pi)), 0.1, 0.02)[0]

    dt, duration = 1e-3, 4.0
    tr = sim.simulate(vehicle, strut, excitation(dt, duration, road), dt, outputs=("body_position",))
    z = np.asarray(tr.history["body_position"][0]) - rise
    t = dt * np.arange(z.size)
    z, t = z[t > 0.4], t[t > 0.4]
    crossing = np.nonzero(np.sign(z[1:]) != np.sign(z[:-1]))[0]
    times = t[crossing] - z[crossing] * dt / (z[crossing + 1] - z[crossing])
    measured = 0.5 * (len(times) - 1) / (times[-1] - times[0])
    ch = tr.setup.charge
    p, volumes, area = float(ch.static_pressure[0]), np.asarray(ch.static_volumes[0]), strut.piston_area
    connected = volumes[0] if valve3_open == 0.0 else volumes.sum()
    expected = body_mode_frequency(area**2 * p / connected, vehicle)
    assert measured == pytest.approx(expected, rel=5e-3)
    other = volumes.sum() if valve3_open == 0.0 else volumes[0]
    assert abs(measured / body_mode_frequency(area**2 * p / other, vehicle) - 1) > 0.2


# ---------------------------------------------------------------------------------------------------------------
# Gradients against central finite differences, through a short run with bump-stop contact


GRADIENT_DT, GRADIENT_STEPS = 1e-3, 400
_, _GRADIENT_T = half_step_times(GRADIENT_DT, GRADIENT_DT * GRADIENT_STEPS)
GRADIENT_ROAD = sim.Excitation(
    *(jnp.asarray(v[None]) for v in gaussian(_GRADIENT_T, 0.04, 0.15, 0.05)), jnp.zeros(_GRADIENT_T.size)
)
GRADIENT_STRUT = Strut(bump_travel=0.025)
PARAMETER_NAMES = ["V1", "V2", "c1", "c2", "bypass1", "bypass2", "valve3"]
P0 = np.array([1e-4, 4e-4, 3000.0, 3000.0, 0.5, 0.5, 0.5])


def gradient_strut(p):
    return GRADIENT_STRUT.replace(
        accumulator_volumes=p[0:2], damper_coefficients=p[2:4], bypass_valves_open=p[4:6], valve3_open=p[6]
    )


def gradient_metrics(p):
    tr = sim.simulate(QuarterCar(), gradient_strut(p), GRADIENT_ROAD, GRADIENT_DT)
    m = sim.summary_metrics(tr, GRADIENT_DT)
    smooth = jnp.stack(
        [m["wk_rms_sprung_acceleration"], metrics.rms(tr.history["compression"][0]), m["peak_gas_pressure"]]
    )
    return smooth, m


def test_metric_gradients_match_finite_differences():
    values, m = gradient_metrics(jnp.asarray(P0))
    assert float(m["peak_end_stop_force"]) > 1000.0  # N: the bump stop is hit
    assert float(m["min_tyre_force"]) > 0  # and the tyre stays on the road
    jacobian = np.asarray(jax.jit(jax.jacfwd(lambda p: gradient_metrics(p)[0]))(jnp.asarray(P0)))
    forward = jax.jit(lambda p: gradient_metrics(p)[0])
    fd = central_difference(lambda p: forward(jnp.asarray(p)), P0, 1e-5 * P0)
    relative = np.abs(jacobian - fd) / np.abs(fd)
    assert np.all(np.abs(fd) * P0 > 1e-4 * np.asarray(values)[:, None])  # every sensitivity is resolvable
    assert np.max(relative) < 1e-5, dict(zip(PARAMETER_NAMES, relative.max(axis=0)))


@pytest.mark.parametrize("checkpoint", [True, "steps", 7])
def test_checkpointed_reverse_mode_equals_forward_mode(checkpoint):
    """Every reverse-mode schedule of `simulate(..., checkpoint=...)` gives the plain scan's values and the
    forward-mode gradient to 1e-10 (400 steps: True is 20 segments of 20 steps; 7 leaves a remainder of 1)."""

    def objective(p, checkpoint):
        tr = sim.simulate(
            QuarterCar(),
            gradient_strut(p),
            GRADIENT_ROAD,
            GRADIENT_DT,
            checkpoint=checkpoint,
            outputs=("body_acceleration", "compression"),
        )
        return metrics.wk_weighted_rms(tr.history["body_acceleration"][0], GRADIENT_DT) + 10.0 * metrics.rms(
            tr.history["compression"][0]
        ), tr.history["compression"]

    p = jnp.asarray(P0)
    (value, history), gradient = jax.jit(jax.value_and_grad(lambda q: objective(q, checkpoint), has_aux=True))(p)
    plain_value, plain_history = jax.jit(lambda q: objective(q, False))(p)
    forward = jax.jit(jax.jacfwd(lambda q: objective(q, False)[0]))(p)
    # the same steps in the same order, compiled as a different program (nested loops, the gradient beside
    # them): XLA may vectorise a loop differently, so the last bits can differ (measured: the objective 2e-16
    # relative, the compression 2.3e-18 m against a peak of ~4e-2 m, i.e. rounding of the positions it subtracts)
    np.testing.assert_allclose(value, plain_value, rtol=1e-14, atol=0)
    scale = float(np.max(np.abs(plain_history)))
    np.testing.assert_allclose(history, plain_history, rtol=0, atol=1e-15 * scale)
    np.testing.assert_allclose(gradient, forward, rtol=1e-10, atol=0)
    assert np.all(np.abs(np.asarray(forward)) > 0)


def test_checkpoint_schedules():
    assert [sim.segment_length(c, 10_000) for c in (False, True, "segments", "steps", 64, 20_000)] == [
        None,
        100,
        100,
        1,
        64,
        10_000,
    ]
    assert sim.segment_length(True, 401) == 21 and sim.segment_length(True, 1) == 1
    for bad in ("binomial", 0, -3, 2.5):
        with pytest.raises(ValueError, match="checkpoint = "):
            sim.simulate(QuarterCar(), GRADIENT_STRUT, GRADIENT_ROAD, GRADIENT_DT, checkpoint=bad)


# ---------------------------------------------------------------------------------------------------------------
# Transformations


def test_vmap_equals_loop_and_no_recompilation():
    dt = 1e-3
    ex = excitation(dt, 0.3, lambda t, xp: gaussian(t, 0.04, 0.1, 0.03, xp))
    volumes = jnp.array([[1.0e-4, 4.0e-4], [1.3e-4, 3.0e-4], [0.8e-4, 5.0e-4]])

    def run(v, step=dt):
        tr = sim.simulate(QuarterCar(), Strut(accumulator_volumes=v), ex, step, outputs=("compression", "gas_pressure"))
        return tr.history

    batched = jax.vmap(run)(volumes)
    looped = [run(v) for v in volumes]
    size = sim._simulate_jit._cache_size()
    looped.append(run(volumes[0] * 1.1, 0.9 * dt))  # new parameter values and a new dt: the same compiled code
    assert sim._simulate_jit._cache_size() == size
    for name in ("compression", "gas_pressure"):
        np.testing.assert_allclose(batched[name], np.stack([h[name] for h in looped[:3]]), rtol=1e-12, atol=0)
    assert not np.allclose(looped[0]["compression"], looped[1]["compression"])


# ---------------------------------------------------------------------------------------------------------------
# Lift-off and bad inputs


def test_lift_off_stays_finite():
    dt, n = 5e-4, 2000
    height, rate = sample_road(HalfCosineBump(0.12, 0.6, start=2.0), 15.0, dt, n)
    ex = sim.Excitation(height[None], rate[None], jnp.zeros(2 * n + 1))
    tr = sim.simulate(QuarterCar(tyre_damping=500.0), Strut(), ex, dt)
    tyre = np.asarray(tr.history["tyre_force"][0])
    assert tyre.min() == 0.0 and np.sum(tyre == 0.0) > 10  # airborne for several steps
    for name, value in tr.history.items():
        assert np.all(np.isfinite(np.asarray(value))), name
    assert all(np.all(np.isfinite(np.asarray(leaf))) for leaf in jax.tree_util.tree_leaves(tr.final_state))
    assert np.all(np.isfinite(np.asarray(list(sim.summary_metrics(tr, dt).values()))))


BAD_INPUTS = [
    ("accumulator_volumes", {"strut": Strut(accumulator_volumes=(-1e-4, 4e-4))}),
    ("damper_coefficients", {"strut": Strut(damper_coefficients=(3000.0, 0.0))}),
    ("bypass_valves_open", {"strut": Strut(bypass_valves_open=(1.5, 0.0))}),
    ("valve3_open", {"strut": Strut(valve3_open=1.5)}),
    ("dt", {"dt": 0.0}),
    ("dt", {"dt": -1e-3}),
    ("sprung_mass", {"vehicle": QuarterCar(sprung_mass=-600.0)}),
]


@pytest.mark.parametrize("name, bad", BAD_INPUTS, ids=[f"{n}-{i}" for i, (n, _) in enumerate(BAD_INPUTS)])
def test_bad_inputs_raise_before_compilation(name, bad, monkeypatch):
    def must_not_compile(*args, **kwargs):
        raise AssertionError("reached the jitted simulation")

    monkeypatch.setattr(sim, "_simulate_jit", must_not_compile)
    case = {"vehicle": QuarterCar(), "strut": Strut(), "dt": 1e-3} | bad
    ex = sim.Excitation(jnp.zeros((1, 21)), jnp.zeros((1, 21)), jnp.zeros(21))
    with pytest.raises(ValueError, match=rf"^{name} = "):
        sim.simulate(case["vehicle"], case["strut"], ex, case["dt"])


def test_single_accumulator_topology_equals_valve3_closed():
    dt, duration = 1e-3, 0.6
    ex = excitation(dt, duration, lambda t, xp: gaussian(t, 0.03, 0.25, 0.05, xp))
    two = Strut(valve3_open=0.0)
    one = Strut(accumulators=1, valve3_open=1.0)  # valve 3 settings are ignored by the one-accumulator strut
    m_two = sim.summary_metrics(sim.simulate(QuarterCar(), two, ex, dt), dt)
    m_one = sim.summary_metrics(sim.simulate(QuarterCar(), one, ex, dt), dt)
    assert float(m_two["max_compression"]) > 5e-3  # a real response, not rest
    for key in ("max_compression", "peak_gas_pressure", "peak_gas_temperature", "wk_rms_sprung_acceleration"):
        np.testing.assert_allclose(m_one[key], m_two[key], rtol=1e-12)


@pytest.mark.parametrize(
    "strut",
    [Strut(bypass_valves_open=(0.3, 0.0), valve3_open=0.7), Strut(accumulators=1, damper_law="orifice")],
    ids=["two", "one-orifice"],
)
def test_frozen_states_equal_integrated_ones(strut):
    """The passive run freezes the valve openings (and accumulator 2 of the one-accumulator strut) instead of
    integrating them; a controller that returns the same constant commands integrates every state. Same result."""
    dt, duration = 1e-3, 0.5
    ex = excitation(dt, duration, lambda t, xp: gaussian(t, 0.03, 0.2, 0.05, xp))
    constant = strut.valve_commands()

    def hold(measurements, state, commands):
        return jnp.broadcast_to(commands, measurements.travel.shape + (3,)), state

    passive = sim.simulate(QuarterCar(), strut, ex, dt)
    held = sim.simulate(QuarterCar(), strut, ex, dt, controller=hold, controller_params=constant)
    assert float(jnp.max(passive.history["compression"])) > 5e-3
    for key in ("compression", "gas_pressure", "gas_temperature", "body_acceleration"):
        np.testing.assert_allclose(passive.history[key], held.history[key], rtol=1e-13, atol=1e-15)
    for a, b in zip(passive.final_state, held.final_state):
        np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-15)
    np.testing.assert_array_equal(passive.final_state.valves, jnp.broadcast_to(constant, (1, 3)))


@pytest.mark.parametrize("levelling", [False, True])
def test_levelling_keeps_the_nominal_ride_height(levelling):
    vehicle = QuarterCar(sprung_mass=700.0, nominal_sprung_mass=600.0)
    setup = sim.make_setup(vehicle, Strut(levelling=levelling))
    offset = float(setup.charge.static_offset[0])
    p = float(setup.charge.static_pressure[0])
    if levelling:
        assert offset == 0.0
    else:
        # the heavier load compresses the fixed charges: the strut sits lower by the oil displaced
        v_nominal = np.sum(Strut().accumulator_volumes)
        assert offset > 0.01
        assert abs(offset * Strut().piston_area - (v_nominal - float(np.sum(setup.charge.static_volumes[0])))) < 1e-12
    assert abs(p - (101325.0 + 700.0 * GRAVITY / Strut().piston_area)) < 1e-6


@pytest.mark.parametrize("flat", [False, True])
def test_state_layout_round_trip_with_frozen_elements(flat):
    """`_StateLayout` packs the integrated elements only and unpacks them beside the frozen initial values, for
    frozen whole leaves and frozen elements inside a leaf (accumulator 2 of a one-accumulator corner)."""
    from hpsjax import full_vehicle as fv

    rng = np.random.default_rng(11)
    y0 = fv.FullVehicleState(*(rng.normal(size=shape) for shape in _full_vehicle_state_shapes()))
    frozen = jax.tree_util.tree_map(lambda leaf: np.zeros(np.shape(leaf), bool), y0)
    second = np.zeros((4, 2), bool)
    second[..., 1] = True
    frozen = frozen._replace(valves=np.ones((4, 3), bool), gas_volume=second, gas_temperature=second)
    layout = sim._StateLayout(y0, frozen, flat=flat)
    y1 = fv.FullVehicleState(*(rng.normal(size=np.shape(leaf)) for leaf in y0))
    packed = layout.pack(y1)
    assert np.size(ravel_pytree(packed)[0]) == 53 - 12 - 8
    back = layout.unpack(packed)
    for name, got, moved, initial, mask in zip(y0._fields, back, y1, y0, frozen):
        expected = np.where(mask, initial, moved)
        np.testing.assert_array_equal(np.asarray(got), expected, err_msg=name)


def _full_vehicle_state_shapes():
    return [(3,), (3,), (4,), (4,), (4, 2), (4, 2), (4, 3), (3,), (2,), (4,), (), ()]


def _skyhook(vehicle, dt):
    from hpsjax import control

    return {
        "controller": control.skyhook,
        "controller_params": control.parameters(vehicle, dt),
        "controller_state": control.initial_state(vehicle.n_struts),
    }


FAST_MODE_CASES = {
    # a damper on the wheel: c/m_u dt = 40e3/40 * 3e-3 = 3 (plus the body's share) > 2.785
    "wheel damping": (
        QuarterCar(unsprung_mass=40.0),
        Strut(damper_coefficients=(40e3, 40e3), valve3_open=0.0),
        3e-3,
        False,
        r"the wheel-hop damping mode \(the strut's damping of 4e\+04 N s/m .* 40 kg\) decays at a rate lambda = 1067",
    ),
    # a controller moves the valves: dt/tau_v = 5e-3/1.5e-3 = 3.3 > 2.785
    "valve lag": (
        QuarterCar(),
        Strut(valve_time_constant=1.5e-3),
        5e-3,
        True,
        r"the valves' first-order lag has a valve_time_constant of 0\.0015 s",
    ),
}


@pytest.mark.parametrize("case", list(FAST_MODE_CASES))
def test_time_step_beyond_the_wheel_damping_or_valve_lag_limit_is_refused_before_compiling(case, monkeypatch):
    vehicle, strut, dt, controlled, message = FAST_MODE_CASES[case]

    def must_not_compile(*args, **kwargs):
        raise AssertionError("reached the jitted simulation")

    monkeypatch.setattr(sim, "_simulate_jit", must_not_compile)
    ex = sim.Excitation(jnp.zeros((1, 21)), jnp.zeros((1, 21)), jnp.zeros(21))
    limit = float(sim.time_step_limits(vehicle, strut, controlled=controlled)[case])
    with pytest.raises(
        ValueError, match=rf"^dt = {dt:g} s is outside the allowed range \(0, {limit:.3g}\] s: {message}"
    ):
        sim.simulate(vehicle, strut, ex, dt, **(_skyhook(vehicle, dt) if controlled else {}))
    # the passive strut's valves do not move: no valve-lag limit; a smaller dt passes both checks
    assert ("valve lag" in sim.time_step_limits(vehicle, strut, controlled=controlled)) == controlled
    with pytest.raises(AssertionError, match="reached the jitted simulation"):
        sim.simulate(vehicle, strut, ex, 0.9 * limit, **(_skyhook(vehicle, 0.9 * limit) if controlled else {}))


def test_first_fault_reports_a_valve_opening_outside_the_unit_interval():
    n = 10
    valves = np.full((1, 3, n), 0.5)
    valves[0, 2, 6:] = [1.0 + 1e-9, 1.3, -0.2, 5.0]  # rounding within the tolerance, then outside from step 7
    state = sim.VehicleState(*(np.zeros(s) for s in [(1,), (1,), (1,), (1,), (1, 2), (1, 2), (1, 3)]))
    state = state._replace(gas_volume=np.ones((1, 2)), valves=np.full((1, 3), 0.5))
    history = {"commands": np.full((1, 3, n), 0.5), "valves": valves, "gas_volume": np.ones((1, 2, n))}
    assert sim.first_fault(sim.Trajectory(history, state, None)) == (
        7,
        "a valve opening reached 1.3, outside [0, 1] (closed to fully open)",
    )
    history["valves"] = np.full((1, 3, n), 0.5)
    assert sim.first_fault(sim.Trajectory(history, state, None)) is None
    assert sim.first_fault(sim.Trajectory(history, state._replace(valves=np.full((1, 3), -0.1)), None))[0] == n


def test_controller_commands_outside_the_unit_interval_are_saturated_and_warned():
    def bad(meas, state, gain):  # commands from -0.5 to 1.5
        c = jnp.clip(gain * meas.travel_velocity, -0.5, 1.5)
        return jnp.stack([c, c, jnp.ones_like(c)], -1), state

    dt = 1e-3
    road = iso8608_profile("E", 40.0, seed=2)
    ex = sim.Excitation.from_road(road, 20.0, 0.3, dt)
    with pytest.warns(sim.SimulationWarning, match=r"valve commands ranged from -0\.5 to 1\.5, outside \[0, 1\]"):
        tr = sim.simulate(
            QuarterCar(), Strut(), ex, dt, controller=bad, controller_params=jnp.asarray(5.0), controller_state=0.0
        )
    commands, valves = np.asarray(tr.history["commands"]), np.asarray(tr.history["valves"])
    assert commands.min() == -0.5 and commands.max() == 1.5  # the controller's own commands are kept
    assert valves.min() >= 0.0 and valves.max() <= 1.0 and sim.first_fault(tr) is None


def test_saturated_commands_keep_values_and_unit_derivative_inside_the_unit_interval():
    c = jnp.array([-0.3, 0.0, 0.25, 1.0, 1.7])
    np.testing.assert_array_equal(sim.saturate_commands(c), [0.0, 0.0, 0.25, 1.0, 1.0])
    slope = jax.vmap(jax.grad(sim.saturate_commands))(c)
    np.testing.assert_array_equal(slope, [0.0, 1.0, 1.0, 1.0, 0.0])  # exactly 0 and 1 are inside
