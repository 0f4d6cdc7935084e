"""Semi-active control: controllers under jit/vmap, hard vs relaxed switching, valve lag, gradients, skyhook logic."""

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hpsjax import control as C
from hpsjax.design import defender_roll_plane
from hpsjax.simulation import Excitation, Measurements, simulate
from helpers import central_difference

DT = 2e-3
VEHICLE = defender_roll_plane()
STRUT = C.design_strut(C.DEFAULT_DESIGN)


def pulse_excitation(n_steps=600, peak=2.0, start=0.1, rise=0.15, flat=0.3, road=True):
    """Flat or gently wavy road and a smooth lateral-acceleration pulse (cosine ramps), at half steps."""
    t = 0.5 * DT * np.arange(2 * n_steps + 1)
    ramp = lambda x: 0.5 * (1 - np.cos(np.pi * np.clip(x, 0, 1)))  # noqa: E731
    ay = peak * (ramp((t - start) / rise) - ramp((t - start - rise - flat) / rise))
    amp = 0.01 if road else 0.0
    z = np.stack([amp * np.sin(2 * np.pi * 1.3 * t), amp * np.sin(2 * np.pi * 1.7 * t + 1.0)])
    zr = np.stack(
        [amp * 2 * np.pi * 1.3 * np.cos(2 * np.pi * 1.3 * t), amp * 2 * np.pi * 1.7 * np.cos(2 * np.pi * 1.7 * t + 1.0)]
    )
    return Excitation(jnp.asarray(z), jnp.asarray(zr), jnp.asarray(ay))


def params(**rule):
    base = dict(upper_threshold=1.0, lower_threshold=0.5, hold_time=0.2, roll_rate_gain=0.1, sharpness=15.0)
    base.update(rule)
    return C.parameters(VEHICLE, DT, seed=3, switching=C.SwitchingRule(**base))


def run(excitation, controller, p, strut=STRUT):
    return simulate(
        VEHICLE,
        strut,
        excitation,
        DT,
        controller=controller,
        controller_params=p,
        controller_state=C.initial_state(2),
        outputs=("body_acceleration", "body_position", "valves"),
    )


def score(traj):
    """A ride-plus-roll score of a short run: RMS heave acceleration + 10 RMS roll."""
    h = traj.history
    return jnp.sqrt(jnp.mean(h["body_acceleration"][0] ** 2)) + 10 * jnp.sqrt(jnp.mean(h["body_position"][1] ** 2))


def hand_measurements(travel, travel_velocity, roll_rate=0.0):
    return Measurements(
        time=jnp.zeros(()),
        vertical_acceleration=jnp.zeros(()),
        lateral_acceleration=jnp.zeros(()),
        roll_rate=jnp.asarray(roll_rate, dtype=float),
        travel=jnp.asarray(travel, dtype=float),
        travel_velocity=jnp.asarray(travel_velocity, dtype=float),
    )


# ---------------------------------------------------------------------------------------------------------------
# Transformations


def test_controllers_jit_equal_eager_and_noise_is_reproducible():
    p = params()
    meas = hand_measurements([0.01, -0.02], [0.1, 0.3], roll_rate=0.05)._replace(lateral_acceleration=jnp.array(2.0))
    state = C.initial_state(2)
    for fn in C.CONTROLLERS.values():
        eager = fn(meas, state, p)
        jitted = jax.jit(fn)(meas, state, p)
        for a, b in zip(jax.tree_util.tree_leaves(eager), jax.tree_util.tree_leaves(jitted)):
            np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-12, atol=1e-15)
        commands = np.asarray(eager[0])
        assert commands.shape == (2, 3) and np.all((commands >= 0) & (commands <= 1))
    # the noise is a function of (key, step): the same step repeats it, the next step does not
    f1 = C.sense(meas, state, p).filtered
    f2 = C.sense(meas, state, p).filtered
    f3 = C.sense(meas, state._replace(step=state.step + 1), p).filtered
    assert float(f1.lateral_acceleration) == float(f2.lateral_acceleration) != float(f3.lateral_acceleration)


def test_vmap_over_switching_parameters_equals_a_loop():
    ex = pulse_excitation(n_steps=200)
    thresholds = jnp.array([0.6, 1.2, 1.8])

    def one(threshold):
        p = params(upper_threshold=threshold, lower_threshold=0.5 * threshold, relaxed=True)
        return score(run(ex, C.switching, p))

    batched = jax.vmap(one)(thresholds)
    looped = jnp.stack([one(x) for x in thresholds])
    np.testing.assert_allclose(np.asarray(batched), np.asarray(looped), rtol=1e-10)
    assert len(set(np.round(np.asarray(batched), 8))) == 3  # the threshold matters


# ---------------------------------------------------------------------------------------------------------------
# Hard and relaxed switching


def test_relaxed_switching_tends_to_the_hard_rule():
    ex = pulse_excitation(n_steps=600, road=False)
    p = params(hold_time=0.2503, roll_rate_gain=0.0)  # no tie with the step grid
    # the path accelerometer with the 5 ms filter (the rule, not the body-fixed sensor, is under test here)
    p = p.replace(
        sensors=dataclasses.replace(
            p.sensors.noiseless(), lateral_accelerometer="path", lateral_low_pass_time_constant=0.005
        )
    )
    hard = run(ex, C.switching, p)
    hard_score = float(score(hard))
    errors = []
    for beta in (30.0, 300.0, 3000.0):
        relaxed = run(ex, C.switching, p.replace(switching=p.switching.replace(sharpness=beta, relaxed=True)))
        errors.append(abs(float(score(relaxed)) / hard_score - 1))
        mode_error = np.max(np.abs(np.asarray(relaxed.history["commands"]) - np.asarray(hard.history["commands"])))
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 1e-3
    assert mode_error < 0.1
    # the hard run did switch to handling and back to ride
    v3 = np.asarray(hard.history["commands"])[0, 2]
    assert v3[0] == 1.0 and v3.min() == 0.0 and v3[-1] == 1.0


def test_hard_rule_hysteresis_and_hold_on_a_hand_made_signal():
    rule = C.SwitchingRule(upper_threshold=1.0, lower_threshold=0.5, hold_time=0.01)
    dt = 2e-3
    signal = [0.8, 1.2, 0.8, 0.4, 0.4, 0.6, 0.4, 0.4, 0.4, 0.4, 0.4, 0.8]
    mode, timer, modes = jnp.zeros(()), jnp.zeros(()), []
    for s in signal:
        mode, timer = C.switching_update(jnp.asarray(s), mode, timer, rule, dt)
        modes.append(float(mode))
    # 0.8 < upper: stays ride; 1.2: handling; 0.6 resets the hold timer; 5 steps (10 ms) below 0.5: ride;
    # 0.8 is not an exceedance, so ride is kept
    assert modes == [0, 1, 1, 1, 1, 1, 1, 1, 1, 1, 0, 0]


@pytest.mark.parametrize("relaxed", [False, True])
def test_release_ramp_returns_to_ride_linearly_and_switches_to_handling_at_once(relaxed):
    # release time t_r: the mode falls dt/t_r per step once released, is held part-way where the timer resets,
    # and an exceedance is still a step to handling (the relaxed rule the same, to its sigmoids' rounding)
    dt, t_r = 2e-3, 8e-3
    rule = C.SwitchingRule(
        upper_threshold=1.0, lower_threshold=0.5, hold_time=0.004, release_time=t_r, relaxed=relaxed, sharpness=1e4
    )
    signal = [1.2] + [0.2] * 3 + [0.7] * 2 + [0.2] * 5 + [1.2]
    mode, timer, modes = jnp.zeros(()), jnp.zeros(()), []
    for x in signal:
        mode, timer = C.switching_update(jnp.asarray(x), mode, timer, rule, dt)
        modes.append(float(mode))
    # released 2 steps (4 ms) below: 0.75, held at 0.75 while 0.7 resets the timer, released again after 2 steps
    expected = [1, 1, 0.75, 0.5, 0.5, 0.5, 0.5, 0.25, 0, 0, 0, 1]
    np.testing.assert_allclose(modes, expected, atol=1e-6 if relaxed else 0)
    assert C.rule_from_json(C.rule_json(rule)).release_time == t_r
    with pytest.raises(ValueError, match="release_time"):
        C.parameters(VEHICLE, dt, switching=C.SwitchingRule(release_time=-0.1))


@pytest.mark.parametrize("relaxed", [False, True])
def test_cumulative_hold_counts_the_time_below_and_restarts_only_at_an_exceedance(relaxed):
    # a signal that hovers around s_low after a manoeuvre (noise): the continuous hold restarts at every crossing
    # and never releases here; the cumulative hold releases once 3 steps below (t_hold = 2.5 dt) have been counted
    # since the last exceedance of s_high (the crossings only pause it), and a new exceedance restarts the count
    dt = 2e-3
    signal = [1.2, 0.4, 0.6, 0.4, 0.6, 0.4, 0.6, 0.6, 1.2, 0.4, 0.4, 0.6, 0.4]
    expected = {"continuous": [1] * 13, "cumulative": [1, 1, 1, 1, 1, 0, 0, 0, 1, 1, 1, 1, 0]}
    for hold in C.HOLD_MODES:
        rule = C.SwitchingRule(
            upper_threshold=1.0, lower_threshold=0.5, hold_time=2.5 * dt, hold=hold, relaxed=relaxed, sharpness=1e4
        )
        mode, timer, out = jnp.zeros(()), jnp.zeros(()), []
        for x in signal:
            mode, timer = C.switching_update(jnp.asarray(x), mode, timer, rule, dt)
            out.append(float(mode))
        np.testing.assert_allclose(out, expected[hold], atol=1e-6 if relaxed else 0, err_msg=hold)
    rule = C.SwitchingRule(hold="cumulative")
    assert C.rule_from_json(C.rule_json(rule)).hold == "cumulative"
    with pytest.raises(ValueError, match="switching.hold"):
        C.parameters(VEHICLE, dt, switching=C.SwitchingRule(hold="sometimes"))


def _decaying_swing(dt=2e-3, n=600):
    """(dt, t, s): a hand-made switching signal, a decaying swing with a ripple around s_low."""
    t = dt * np.arange(n)
    return dt, t, jnp.asarray(1.6 * np.exp(-t / 0.3) * np.abs(np.cos(2 * np.pi * t)) + 0.45 + 0.1 * np.sin(40 * t))


def _rule_gradients(objective, rule, names, x0, relative_step=1e-5):
    """(forward-mode gradient, central differences) of objective(rule with the fields `names` set to x) at x0."""

    def f(x):
        return objective(rule.replace(**dict(zip(names, x))))

    x0 = np.asarray(x0, dtype=float)
    grad = np.asarray(jax.jit(jax.jacfwd(f))(jnp.asarray(x0)))
    return grad, central_difference(jax.jit(f), x0, relative_step * np.abs(x0))


def test_cumulative_hold_and_damping_release_gradients_match_central_differences():
    # the relaxed rule with the cumulative hold and the damping ramp, on a hand-made signal (a decaying swing with
    # a ripple around s_low): forward-mode gradients of the time spent in handling and with high damping
    dt, t, signal = _decaying_swing()
    names = ("upper_threshold", "lower_threshold", "hold_time", "damping_release_time", "release_time")

    def time_in_handling_and_high_damping(rule):
        def step(carry, s):
            mode, timer, damping = carry
            mode, timer = C.switching_update(s, mode, timer, rule, dt)
            damping = C.damping_update(mode, damping, rule, dt)
            return (mode, timer, damping), mode + damping

        return dt * jnp.sum(jax.lax.scan(step, (jnp.zeros(()),) * 3, signal)[1])

    base = C.SwitchingRule(hold="cumulative", relaxed=True, sharpness=20.0)
    grad, fd = _rule_gradients(time_in_handling_and_high_damping, base, names, [1.0, 0.5, 0.2, 0.3, 0.1])
    assert np.all(np.abs(fd) > 1e-3), dict(zip(names, fd))
    np.testing.assert_allclose(grad, fd, rtol=1e-5, atol=0)


def test_damping_release_keeps_the_bypass_valves_closed_after_valve_3_reopens():
    # t_d: the damping mode d' = max(m', d - dt/t_d) ramps the bypass valves open over t_d after the release,
    # valve 3 follows the mode (a step here, t_r = 0); a new exceedance closes both at once
    dt, t_d = 2e-3, 8e-3
    rule = C.SwitchingRule(upper_threshold=1.0, lower_threshold=0.5, hold_time=dt, damping_release_time=t_d)
    damping, out = jnp.ones(()), []
    for mode in [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]:
        damping = C.damping_update(jnp.asarray(mode), damping, rule, dt)
        out.append(float(damping))
    np.testing.assert_allclose(out, [1, 0.75, 0.5, 0.25, 0, 0, 1], atol=1e-12)
    assert float(C.damping_update(jnp.asarray(0.0), 1.0, rule.replace(damping_release_time=0.0), dt)) == 0.0
    # in the controller: released to ride, valve 3 commanded open, bypass valves still dt/t_d = 25 % open
    p = C.parameters(VEHICLE, dt, switching=rule, sensors=C.SensorModel().noiseless())
    state = C.initial_state(2)._replace(
        handling_fraction=jnp.ones(()), damping_fraction=jnp.ones(2), time_below=jnp.asarray(dt)
    )
    commands, new = C.switching(hand_measurements(jnp.zeros(2), jnp.zeros(2)), state, p)
    np.testing.assert_allclose(np.asarray(commands), [[0.25, 0.25, 1.0]] * 2, atol=1e-12)
    assert float(new.handling_fraction) == 0.0
    np.testing.assert_allclose(np.asarray(new.damping_fraction), [0.75, 0.75], atol=1e-12)
    # the 4s4-skyhook variant holds the same damping floor under its skyhook commands
    commands, _ = C.switching_skyhook(hand_measurements(jnp.zeros(2), jnp.zeros(2)), state, p)
    assert np.all(np.asarray(commands)[:, :2] <= 0.25 + 1e-12) and np.all(np.asarray(commands)[:, 2] == 1.0)
    assert C.rule_from_json(C.rule_json(rule)).damping_release_time == t_d
    with pytest.raises(ValueError, match="damping_release_time"):
        C.parameters(VEHICLE, dt, switching=C.SwitchingRule(damping_release_time=-1.0))
    # one t_d per strut (e.g. one axle of the full vehicle): the first strut ramps over 4 steps, the second follows
    # the mode (t_d = 0); the commands and the JSON round trip keep the per-strut values
    per_strut = rule.replace(damping_release_time=jnp.array([t_d, 0.0]))
    p = C.parameters(VEHICLE, dt, switching=per_strut, sensors=C.SensorModel().noiseless())
    commands, new = C.switching(hand_measurements(jnp.zeros(2), jnp.zeros(2)), state, p)
    np.testing.assert_allclose(np.asarray(commands), [[0.25, 0.25, 1.0], [1.0, 1.0, 1.0]], atol=1e-12)
    np.testing.assert_allclose(np.asarray(new.damping_fraction), [0.75, 0.0], atol=1e-12)
    back = C.rule_from_json(C.rule_json(per_strut))
    assert C.rule_json(per_strut)["damping_release_time_s"] == [t_d, 0.0]
    np.testing.assert_array_equal(np.asarray(back.damping_release_time), [t_d, 0.0])
    with pytest.raises(ValueError, match=r"switching.damping_release_time has shape \(3,\)"):
        C.parameters(VEHICLE, dt, switching=rule.replace(damping_release_time=jnp.array([1.0, 1.0, 1.0])))


# ---------------------------------------------------------------------------------------------------------------
# The pressure-matched release of valve 3


def test_valve_3_reopens_only_as_fast_as_the_pressure_difference_across_it_allows():
    # rho = 1 bar/s: released to ride (m' = 0), the matched strut's valve 3 follows at once, the strut with 5 bar
    # trapped opens rho dt/5 bar = 0.04 % per step (5 s in all), one with 0.1 bar in 0.1 s (50 steps); a new
    # exceedance (m' = 1) closes every valve at once; rho = 0 keeps today's behaviour (v' = m')
    dt, rho = 2e-3, 1e5
    rule = C.SwitchingRule(release_pressure_rate=rho)
    dp = jnp.array([0.0, 5e5, 1e4])
    v = C.valve3_update(jnp.asarray(0.0), jnp.ones(3), dp, rule, dt)
    np.testing.assert_allclose(np.asarray(v), [0.0, 1 - 4e-4, 1 - 0.02], rtol=1e-12)
    for _ in range(48):
        v = C.valve3_update(jnp.asarray(0.0), v, dp, rule, dt)
    assert float(v[2]) == pytest.approx(0.02, abs=1e-12) and float(v[1]) > 0.98
    v = C.valve3_update(jnp.asarray(0.0), v, dp, rule, dt)
    assert float(v[2]) == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_array_equal(np.asarray(C.valve3_update(jnp.asarray(1.0), v, dp, rule, dt)), [1.0, 1.0, 1.0])
    off = C.valve3_update(jnp.asarray(0.25), jnp.ones(3), dp, rule.replace(release_pressure_rate=0.0), dt)
    np.testing.assert_array_equal(np.asarray(off), [0.25, 0.25, 0.25])
    # in the controller: the rule releases (timer at the hold, signal below s_low); the filtered gas-pressure
    # difference p_1 - p_2 of each strut (Measurements.gas_pressure) holds the trapped strut's valve 3 nearly closed
    sensors = C.SensorModel(pressure_low_pass_time_constant=1e-12).noiseless()
    p = C.parameters(VEHICLE, dt, sensors=sensors, switching=C.SwitchingRule(hold_time=dt, release_pressure_rate=rho))
    state = C.initial_state(2)._replace(
        handling_fraction=jnp.ones(()),
        damping_fraction=jnp.ones(2),
        valve3_fraction=jnp.ones(2),
        time_below=jnp.asarray(dt),
    )
    gas = jnp.array([[7.4e6, 7.4e6], [7.9e6, 7.4e6]])  # Pa: strut 1 matched, strut 2 with 5 bar across valve 3
    meas = hand_measurements(jnp.zeros(2), jnp.zeros(2))._replace(gas_pressure=gas)
    commands, new = C.switching(meas, state, p)
    np.testing.assert_allclose(np.asarray(new.pressure_difference), [0.0, 5e5], atol=1e-3)
    np.testing.assert_allclose(np.asarray(commands)[:, 2], [1.0, 4e-4], rtol=1e-9)
    np.testing.assert_allclose(np.asarray(commands)[:, :2], 1.0)  # the bypass valves follow the mode (t_d = 0)
    assert float(new.handling_fraction) == 0.0
    commands, _ = C.switching_skyhook(meas, state, p)
    np.testing.assert_allclose(np.asarray(commands)[:, 2], [1.0, 4e-4], rtol=1e-9)
    assert C.rule_from_json(C.rule_json(p.switching)).release_pressure_rate == rho


def test_pressure_matched_release_in_a_simulation_delays_valve_3_on_the_trapped_difference():
    # a lateral pulse closes valve 3 while the body rolls; the rule releases during the roll (short hold), so
    # valve 3 reopens against the pressure difference it trapped. rho = 1 bar/s reopens it later than rho = 0;
    # a rho far above any difference's rate (1e12 Pa/s) gives back rho = 0 (the measured pressures reach the rule:
    # without them the difference would read 0 and every rho would equal rho = 0)
    ex = pulse_excitation(n_steps=500, peak=4.0, road=False)
    base = dict(upper_threshold=1.0, lower_threshold=0.9, hold_time=0.02, roll_rate_gain=0.0)
    valves = {}
    for rho in (0.0, 1e5, 1e12):
        p = params(**base, release_pressure_rate=rho)
        p = p.replace(sensors=p.sensors.noiseless())
        valves[rho] = np.asarray(run(ex, C.switching, p).history["valves"])[:, 2]
    closed = valves[0.0] < 0.5
    assert closed.any() and not closed[:, -1].any()  # closed during the pulse, reopened by the end
    np.testing.assert_allclose(valves[1e12], valves[0.0], atol=1e-9)
    assert np.sum(valves[1e5] < 0.5) > np.sum(closed) + 10  # held closed longer


def test_pressure_matched_release_gradients_match_central_differences():
    # the relaxed rule with the release pressure rate on hand-made signals: a decaying swing of the switching
    # signal and a trapped pressure difference that bleeds off; forward-mode gradients of the time valve 3 of the
    # two struts spends closed, against central differences (float64)
    dt, t, signal = _decaying_swing()
    dp = jnp.asarray(
        np.stack([4e5 * np.exp(-t / 0.4), -2e5 * np.exp(-t / 0.8)], axis=1) + 2e4 * np.sin(30 * t)[:, None]
    )
    names = ("upper_threshold", "lower_threshold", "hold_time", "release_time", "release_pressure_rate")
    x0 = np.array([1.0, 0.5, 0.2, 0.1, 2e5])

    def valve_3_open_time(rule):
        def step(carry, inputs):
            mode, timer, valve3 = carry
            s, d = inputs
            mode, timer = C.switching_update(s, mode, timer, rule, dt)
            valve3 = C.valve3_update(mode, valve3, d, rule, dt)
            return (mode, timer, valve3), jnp.sum(valve3)

        return dt * jnp.sum(jax.lax.scan(step, (jnp.zeros(()), jnp.zeros(()), jnp.zeros(2)), (signal, dp))[1])

    base = C.SwitchingRule(hold="cumulative", relaxed=True, sharpness=20.0)
    grad, fd = _rule_gradients(valve_3_open_time, base, names, x0)
    assert np.all(np.abs(fd * x0) > 1e-3), dict(zip(names, fd))  # every parameter matters (elasticity, s)
    np.testing.assert_allclose(grad, fd, rtol=1e-5, atol=0)


@pytest.mark.parametrize("value", [-1.0, float("nan"), float("inf")])
def test_a_bad_release_pressure_rate_or_pressure_sensor_is_refused_before_compiling(value):
    with pytest.raises(
        ValueError, match=r"switching.release_pressure_rate = .* Pa/s is outside the allowed range \[0, inf\) Pa/s"
    ):
        C.parameters(VEHICLE, DT, switching=C.SwitchingRule(release_pressure_rate=value))
    with pytest.raises(ValueError, match=r"sensors.pressure_noise = .* \(SI\) is outside the allowed range"):
        C.parameters(VEHICLE, DT, sensors=C.SensorModel(pressure_noise=value))
    with pytest.raises(ValueError, match=r"sensors.pressure_low_pass_time_constant = .* s is outside"):
        C.parameters(VEHICLE, DT, sensors=C.SensorModel(pressure_low_pass_time_constant=-abs(value)))
    with pytest.raises(ValueError, match="switching.release_pressure_rate"):
        C.from_rule(C.SwitchingRule(), ("upper_threshold", "lower_ratio", "hold_time", "release_pressure_rate"))


# ---------------------------------------------------------------------------------------------------------------
# Valve lag


@pytest.mark.parametrize("tau", [0.04, 0.05])
def test_valve_lag_bounds_the_switching_time(tau):
    strut = STRUT.replace(valve_time_constant=tau)
    n = 150
    # a step command at t = 0: the valves open from closed (initial state: the strut's own settings)
    closed = strut.replace(bypass_valves_open=(0.0, 0.0), valve3_open=0.0)
    p = params()
    ex = pulse_excitation(n_steps=n, road=False)._replace(lateral_acceleration=jnp.zeros(2 * n + 1))
    traj = run(ex, C.fixed, p, strut=closed)
    t90 = C.switching_time(np.asarray(traj.history["valves"])[0, 2], DT)
    assert abs(t90 - tau * math.log(10)) <= DT  # first order: 0 -> 90 % in tau ln 10 = 2.30 tau
    # the 4S4 rule: a lateral-acceleration step above the threshold at t0 closes valve 3 (ride -> handling)
    t0 = 0.02
    t = 0.5 * DT * np.arange(2 * n + 1)
    ex = ex._replace(lateral_acceleration=jnp.asarray(np.where(t >= t0, 3.0, 0.0)))
    # the path sensor with the 5 ms filter alone: this test is about the valve, not the accelerometer's low-pass
    sensors = dataclasses.replace(
        p.sensors.noiseless(), lateral_accelerometer="path", lateral_low_pass_time_constant=0.005
    )
    traj = run(ex, C.switching, p.replace(sensors=sensors), strut=strut)
    v3 = np.asarray(traj.history["valves"])[0, 2]
    closing = C.switching_time(v3, DT) - t0
    detection = 2 * DT  # zero-order hold plus one step of the 5 ms sensor filter at 3x the threshold
    assert closing <= tau * math.log(10) + detection + DT
    if tau <= 0.0434:  # the 4S4's "< 100 ms" (0 -> 90 %) needs tau_v <= 0.1 s/ln 10
        assert closing <= 0.1


# ---------------------------------------------------------------------------------------------------------------
# Gradients


def test_gradients_of_the_scenario_score_match_central_differences():
    ex = pulse_excitation(n_steps=400)
    p0 = params(relaxed=True)
    names = ("upper_threshold", "lower_threshold", "hold_time", "roll_rate_gain", "sharpness")
    x0 = [getattr(p0.switching, k) for k in names]
    grad, fd = _rule_gradients(
        lambda rule: score(run(ex, C.switching, p0.replace(switching=rule))), p0.switching, names, x0, 1e-4
    )
    assert np.all(np.abs(fd) > 0), dict(zip(names, fd))
    np.testing.assert_allclose(grad, fd, rtol=1e-5, atol=0)


# ---------------------------------------------------------------------------------------------------------------
# Skyhook and Rakheja-Sankar logic


def test_skyhook_against_its_definition_on_hand_made_measurements():
    # direct law: high damping iff v_b (v_b - v_w) > 0, with v_b - v_w = -travel_velocity
    for vb in (-0.3, 0.3):
        for tv in (-0.2, 0.2):
            expected = float(vb * (-tv) > 0)
            assert float(C.skyhook_high_damping(jnp.asarray(vb), jnp.asarray(tv))) == expected
    # the controller: heave velocity estimate 0.1 m/s, roll rate 0.2 rad/s, so v_b = 0.1 + y_i 0.2
    p = C.parameters(
        VEHICLE, DT, sensors=C.SensorModel(low_pass_time_constant=1e-12).noiseless(), skyhook_leak_time_constant=1e9
    )
    y = np.asarray(C.lateral_positions(VEHICLE))
    assert y[0] > 0 > y[1]
    vb = 0.1 + y * 0.2  # left 0.249, right -0.049 m/s
    for tv in ([-0.5, -0.5], [0.5, 0.5], [-0.5, 0.5], [0.5, -0.5]):
        state = C.initial_state(2)._replace(heave_velocity=jnp.asarray(0.1))
        commands, _ = C.skyhook(hand_measurements([0.0, 0.0], tv, roll_rate=0.2), state, p)
        high = vb * (-np.asarray(tv)) > 0
        np.testing.assert_allclose(
            np.asarray(commands)[:, :2], np.where(high, 0.0, 1.0)[:, None] * np.ones(2), atol=1e-9
        )
        np.testing.assert_allclose(np.asarray(commands)[:, 2], 1.0)  # spring in the ride setting


def test_rakheja_sankar_on_off_on_hand_made_measurements():
    p = C.parameters(VEHICLE, DT, sensors=C.SensorModel(low_pass_time_constant=1e-12).noiseless())
    travel = [0.02, -0.02]
    for tv in ([0.1, 0.1], [-0.1, -0.1]):
        commands, _ = C.relative_on_off(hand_measurements(travel, tv), C.initial_state(2), p)
        high = np.asarray(travel) * np.asarray(tv) < 0  # damper force opposes the spring force
        np.testing.assert_allclose(np.asarray(commands)[:, 0], np.where(high, 0.0, 1.0), atol=1e-9)


def test_leaky_integrator_estimates_the_heave_velocity():
    # a 1 Hz heave acceleration a = -A w^2 sin(w t): above the 0.16 Hz corner the estimate follows v = A w cos
    p = C.parameters(VEHICLE, DT, sensors=C.SensorModel().noiseless())
    w = 2 * np.pi * 1.0
    t = DT * np.arange(3000)

    def step(state, a):
        meas = hand_measurements([0.0, 0.0], [0.0, 0.0])._replace(vertical_acceleration=a)
        _, state = C.skyhook(meas, state, p)
        return state, state.heave_velocity

    _, est = jax.lax.scan(step, C.initial_state(2), jnp.asarray(-0.01 * w**2 * np.sin(w * t)))
    true = 0.01 * w * np.cos(w * t)
    est, true = np.asarray(est[-1000:]), np.asarray(true[-1000:])
    gain = np.sqrt(np.mean(est**2) / np.mean(true**2))
    assert abs(gain - w / math.hypot(w, 1.0)) < 0.02  # |tau s/(1 + tau s)| at 1 Hz, tau = 1 s: 0.988


def test_parameters_are_validated():
    with pytest.raises(ValueError, match="switching.hold_time"):
        C.parameters(VEHICLE, DT, switching=C.SwitchingRule(hold_time=-1.0))
    with pytest.raises(ValueError, match="design file"):
        import json
        import tempfile

        with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as f:
            json.dump({"handling": {}}, f)
        C.read_design(f.name)


# ---------------------------------------------------------------------------------------------------------------
# Valve law, body-fixed accelerometer, steering channel, loads (issue 15)


def test_quadratic_valve_law_equals_the_linear_law_at_the_squared_opening():
    from hpsjax.strut import cylinder_pressure, valve_conductance_fraction

    quadratic = STRUT.replace(valve_law="quadratic")
    openings = jnp.array([[1.0, 0.5, 0.1], [0.3, 0.0, 0.03]])
    np.testing.assert_allclose(
        np.asarray(valve_conductance_fraction(quadratic, openings)), np.asarray(openings) ** 2, rtol=0, atol=0
    )
    p_gas = jnp.array([[6.0e6, 5.5e6], [6.2e6, 6.0e6]])
    q = jnp.array([1e-4, -2e-4])
    pc_q, flows_q = cylinder_pressure(quadratic, openings, p_gas, q)
    pc_l, flows_l = cylinder_pressure(STRUT, openings**2, p_gas, q)
    np.testing.assert_allclose(np.asarray(pc_q), np.asarray(pc_l), rtol=1e-14)
    np.testing.assert_allclose(np.asarray(flows_q), np.asarray(flows_l), rtol=1e-12, atol=1e-18)
    # a 10 % open valve 3 alone passes 1 % of the full-open flow at the same pressure drop
    ratio = (
        valve_conductance_fraction(quadratic, jnp.array([0.0, 0.0, 0.1]))[2]
        / valve_conductance_fraction(quadratic, jnp.array([0.0, 0.0, 1.0]))[2]
    )
    assert abs(float(ratio) - 0.01) < 1e-15
    with pytest.raises(ValueError, match="valve_law"):
        STRUT.replace(valve_law="cubic").validate()


def test_body_fixed_accelerometer_reads_gravity_and_roll_acceleration():
    # a prescribed roll phi = A sin(w t) and a constant path acceleration: the sensor model integrates the true
    # roll rate to phi and differences it to phi'' (half a step late), the reading follows the specific force
    dt, amplitude, w, ay = 1e-3, 0.05, 2 * np.pi * 1.5, 2.0
    sensors = C.SensorModel(low_pass_time_constant=1e-12, lateral_low_pass_time_constant=1e-12).noiseless()
    p = C.parameters(VEHICLE, dt, sensors=sensors)
    t = dt * np.arange(2000)
    roll_rate = amplitude * w * np.cos(w * t)
    roll_rate[0] = 0.0  # the body starts at rest, as in a simulation
    phi_true = amplitude * np.sin(w * t)

    def step(state, p_k):
        meas = hand_measurements([0.0, 0.0], [0.0, 0.0], roll_rate=p_k)._replace(lateral_acceleration=jnp.asarray(ay))
        sensed = C.sense(meas, state, p)
        return C._advance(state, sensed), (sensed.measured.lateral_acceleration, sensed.roll_angle)

    _, (reading, phi) = jax.lax.scan(step, C.initial_state(2), jnp.asarray(roll_rate))
    reading, phi = np.asarray(reading)[100:], np.asarray(phi)[100:]
    # the roll angle starts 0 while the true one is A sin: offset by the missing initial rate step only
    phi_offset = phi - phi_true[100:]
    assert np.ptp(phi_offset) < 1e-5
    phi_model = phi_true[100:] + phi_offset
    phi_dd = -amplitude * w**2 * np.sin(w * (t[100:] - 0.5 * dt))
    expected = ay * np.cos(phi_model) + 9.81 * np.sin(phi_model) - sensors.accelerometer_height * phi_dd
    np.testing.assert_allclose(reading, expected, atol=2e-4 * amplitude * w**2)
    # the path sensor reads a_y alone
    path = p.replace(sensors=dataclasses.replace(sensors, lateral_accelerometer="path"))
    meas = hand_measurements([0.0, 0.0], [0.0, 0.0], roll_rate=0.3)._replace(lateral_acceleration=jnp.asarray(ay))
    assert float(C.sense(meas, C.initial_state(2), path).filtered.lateral_acceleration) == pytest.approx(ay)
    with pytest.raises(ValueError, match="lateral_accelerometer"):
        C.parameters(VEHICLE, dt, sensors=dataclasses.replace(sensors, lateral_accelerometer="chassis"))


def test_lateral_response_and_steering_channel_against_closed_forms():
    # first-order response of a ramp u = c t: y = c (t - tau (1 - exp(-t/tau))), exact for the first-order hold
    h, tau, c = 1e-3, 0.2, 3.0
    t = h * np.arange(3001)
    y = C.lateral_response(c * t, h, tau)
    np.testing.assert_allclose(y, c * (t - tau * (1 - np.exp(-t / tau))), rtol=1e-12, atol=1e-13)
    np.testing.assert_array_equal(C.lateral_response(c * t, h, None), c * t)
    # the steering channel: samples at the step starts, rate by the last half step (causal)
    dt = 2 * h
    rows = C.steering_signal(c * t, dt)
    assert rows.shape == (1500, 2)
    np.testing.assert_allclose(rows[:, 0], c * t[:-1:2], rtol=1e-14)
    np.testing.assert_allclose(rows[1:, 1], c, rtol=1e-9)
    assert rows[0, 1] == 0.0
    # the switching signal adds the steering channel with its gains
    rule = C.SwitchingRule(roll_rate_gain=0.5, steering_gain=2.0, steering_rate_gain=0.1)
    meas = hand_measurements([0.0, 0.0], [0.0, 0.0], roll_rate=-0.2)._replace(lateral_acceleration=jnp.asarray(-1.0))
    s = C.switching_signal(meas, rule, jnp.array([-0.3, 4.0]))
    assert float(s) == pytest.approx(1.0 + 0.5 * 0.2 + 2.0 * 0.3 + 0.1 * 4.0)
    assert float(C.switching_signal(meas, rule)) == pytest.approx(1.1)


def test_scenario_steering_leads_the_lateral_acceleration_and_loads_scale_the_body():
    sc = C.scenario(dt=4e-3, straight_time=1.0, sprung_mass=1350.0)
    assert sc.vehicle.sprung_mass == 1350.0 and sc.vehicle.nominal_sprung_mass == 1200.0
    assert sc.vehicle.roll_inertia == pytest.approx(VEHICLE.roll_inertia * 1350.0 / 1200.0)
    ay = np.asarray(sc.excitation.lateral_acceleration)[:-1:2]
    steer = sc.steering[:, 0]
    t = sc.time()
    first = [t[np.argmax(np.abs(x) > 0.5)] for x in (steer, ay)]
    assert 0.03 < first[1] - first[0] < 0.3  # the steering crosses 0.5 m/s^2 first
    # the same steady-state gain: the lateral acceleration integrates to the steering's (both return to zero)
    assert abs(np.sum(ay) - np.sum(steer)) < 1e-3 * np.sum(np.abs(steer))
    # the steering channel reaches the controller: a rule on steering alone switches before a_y reaches 0.5
    p = C.parameters(
        sc.vehicle,
        sc.dt,
        steering=jnp.asarray(sc.steering),
        switching=C.SwitchingRule(upper_threshold=0.5, lower_threshold=0.25, hold_time=0.5, steering_gain=1.0),
        sensors=dataclasses.replace(C.SensorModel().noiseless(), lateral_accelerometer="path"),
    )
    k = int(np.argmax(np.abs(steer) > 0.5)) + 3

    def step(state, a):
        meas = hand_measurements([0.0, 0.0], [0.0, 0.0])._replace(lateral_acceleration=a)
        return C.switching(meas, state, p)[1], None

    state, _ = jax.lax.scan(step, C.initial_state(2), jnp.asarray(ay[:k]))
    assert float(state.handling_fraction) == 1.0 and abs(ay[k - 1]) < 0.5


def test_switching_rule_coordinates_round_trip():
    # the unconstrained coordinates of `optimise_switching` map back to the same rule, over any subset of names
    rule = C.SwitchingRule(
        upper_threshold=1.3,
        lower_threshold=0.4,
        hold_time=0.7,
        roll_rate_gain=0.2,
        steering_gain=3.0,
        steering_rate_gain=0.05,
        sharpness=100.0,
        release_pressure_rate=2e5,
    )
    for names in (C.SWITCHING_PARAMETERS, ("upper_threshold", "lower_ratio", "hold_time", "roll_rate_gain")):
        base = rule.replace(steering_gain=7.0) if "steering_gain" not in names else rule.replace(steering_gain=1.0)
        back = C.to_rule(C.from_rule(rule, names), base, names)
        for name in ("upper_threshold", "lower_threshold", "hold_time", "roll_rate_gain"):
            assert abs(float(getattr(back, name)) / getattr(rule, name) - 1) < 1e-12
        # a gain that is not named keeps the base's value
        assert float(back.steering_gain) == pytest.approx(3.0 if "steering_gain" in names else 7.0, rel=1e-12)
        assert float(back.release_pressure_rate) == pytest.approx(2e5, rel=1e-12)
    assert C.rule_json(back)["hold_time_s"] == pytest.approx(0.7, rel=1e-12)
    assert C.rule_from_json(C.rule_json(rule)) == rule
    with pytest.raises(ValueError, match="names"):
        C.from_rule(rule, ("upper_threshold", "hold_time"))
    with pytest.raises(ValueError, match="switching.steering_gain"):
        C.from_rule(rule.replace(steering_gain=0.0))


def test_optimise_switching_descends_and_keeps_the_best_hard_iterate():
    # a synthetic objective with a known minimum (no simulation): the relaxed rule's J is smooth, the "hard" one
    # adds a penalty, so the selected iterate is the best by the hard score, not the last
    target = {"upper_threshold": 1.2, "hold_time": 0.4, "steering_gain": 2.0}

    def objective(rule):
        j = sum((jnp.log(getattr(rule, k)) - np.log(v)) ** 2 for k, v in target.items())
        return j + (0.0 if rule.relaxed else 0.5 * jnp.abs(rule.roll_rate_gain - 0.05))

    start = C.SwitchingRule(
        upper_threshold=2.0,
        lower_threshold=1.0,
        hold_time=1.0,
        roll_rate_gain=0.05,
        steering_gain=1.0,
        steering_rate_gain=0.02,
        release_pressure_rate=1e5,
    )
    rule, history, best = C.optimise_switching(objective, start, 40, learning_rate=0.05)
    hard = [h["hard_objective"] for h in history]
    assert len(history) == 41 and best == int(np.argmin(hard))
    assert hard[best] < 0.2 * hard[0]
    assert not rule.relaxed and rule.upper_threshold < start.upper_threshold
    # the relaxed objective's gradient is the one Adam used: zero in the untargeted lower-threshold ratio
    assert abs(history[0]["gradient"][1]) < 1e-12


def test_design_variables_from_the_design_json_and_the_default_design():
    data = {
        "handling": {"accumulator_1_volume_m3": 1.828e-4, "damper_1_coefficient_N_s_per_m": 15000.0},
        "ride": {"accumulator_2_volume_m3": 2.5e-4, "damper_2_coefficient_N_s_per_m": 424.0},
    }
    assert C.design_variables(data) == C.DEFAULT_DESIGN
    with pytest.raises(ValueError, match="damper_2_coefficient_N_s_per_m"):
        C.design_variables({"handling": data["handling"], "ride": {"accumulator_2_volume_m3": 2.5e-4}})
    strut = C.design_strut(C.DEFAULT_DESIGN)
    assert strut.levelling and not C.design_strut(C.DEFAULT_DESIGN, levelling=False).levelling


def test_ride_roll_stability_against_coolprop():
    # the ride setting's slow roll stiffness over the gravity moment, against the same sum with CoolProp's
    # isothermal (dP/drho)_T for nitrogen (the reference equation of state)
    cp = pytest.importorskip("CoolProp.CoolProp")
    strut = C.design_strut(C.DEFAULT_DESIGN)
    # at the nominal load the gas sits at the design volumes, at p_atm + F/A
    load = VEHICLE.sprung_mass * 9.81 / 2
    p, t = float(strut.atmospheric_pressure) + load / float(strut.piston_area), 293.15
    rho = cp.PropsSI("Dmass", "P", p, "T", t, "Nitrogen")
    dp_drho = cp.PropsSI("d(P)/d(Dmass)|T", "P", p, "T", t, "Nitrogen")
    volume = sum(C.DEFAULT_DESIGN[k] for k in ("accumulator_1_volume", "accumulator_2_volume"))
    k = float(strut.piston_area) ** 2 * rho * dp_drho / volume  # A^2 |dP/dV| at constant T and gas mass
    s, track = VEHICLE.track_width, VEHICLE.track_width  # struts at the track
    k_struts, k_tyres = k * s**2 / 2, VEHICLE.tyre_stiffness * track**2 / 2
    expected = (
        k_struts * k_tyres / (k_struts + k_tyres) / (VEHICLE.sprung_mass * 9.81 * VEHICLE.cg_height_above_roll_axis)
    )
    margin = C.ride_roll_stability(VEHICLE, strut)
    assert margin == pytest.approx(expected, rel=5e-3)
    assert margin > 1.5
    # a 2 L accumulator 2 (the quarter-car ride study's bound) is unstable: the scenario says so
    soft = dict(C.DEFAULT_DESIGN, accumulator_2_volume=2e-3)
    assert C.ride_roll_stability(VEHICLE, C.design_strut(soft)) < 0.5
    with pytest.warns(UserWarning, match="statically unstable in roll"):
        C._check_ride_roll_stability(VEHICLE, C.design_strut(soft))  # what `scenario` calls


def test_full_vehicle_strut_positions_and_the_measured_steering_channel():
    from hpsjax.full_vehicle import defender_110

    vehicle, _ = defender_110()
    y = np.asarray(C.lateral_positions(vehicle))
    spacing = vehicle.track_width if vehicle.strut_spacing is None else vehicle.strut_spacing  # None: at the track
    spacing = np.broadcast_to(np.asarray(spacing, dtype=float), (2,))
    np.testing.assert_allclose(y, 0.5 * spacing[[0, 0, 1, 1]] * np.array([1, -1, 1, -1]), rtol=1e-12)
    # the channel from a measured road-wheel angle: a_delta = G delta, its rate the backward difference
    gain, dt = 55.9, 1e-3
    sensors = C.SensorModel(low_pass_time_constant=1e-12).noiseless()
    p = C.parameters(vehicle, dt, sensors=sensors, steering_acceleration_gain=gain)
    state = C.initial_state(4)
    angles = [0.0, 0.01, 0.025, 0.02]
    for k, delta in enumerate(angles):
        meas = hand_measurements(np.zeros(4), np.zeros(4))._replace(steering_angle=jnp.asarray(delta))
        sensed = C.sense(meas, state, p)
        previous = angles[k - 1] if k else 0.0
        np.testing.assert_allclose(
            np.asarray(sensed.steering), [gain * delta, gain * (delta - previous) / dt], rtol=1e-9
        )
        state = C._advance(state, sensed)
    with pytest.raises(ValueError, match="steering_acceleration_gain"):
        C.parameters(vehicle, dt, steering_acceleration_gain=-1.0)


def test_full_vehicle_switching_closes_every_valve_3_on_the_drivers_steer():
    # the full vehicle passes its road-wheel angle to the controller (Measurements.steering_angle): a rule led by
    # the steering channel closes valve 3 of all four struts once k_d V^2 delta/L crosses the threshold
    from hpsjax.full_vehicle import defender_110, road_excitation

    vehicle, strut = defender_110()
    strut = strut.replace(valve_time_constant=0.04)
    speed, dt, n = 12.5, 2e-3, 400
    t0, rise, peak = 0.2, 0.3, 0.02  # s, s, rad

    def steer(t):
        x = jnp.clip((t - t0) / rise, 0.0, 1.0)
        return peak * 0.5 * (1 - jnp.cos(jnp.pi * x))

    ex = road_excitation(vehicle, dt, n, speed, steering=steer)
    gain = speed**2 / float(vehicle.wheelbase)
    rule = C.SwitchingRule(upper_threshold=2.8, lower_threshold=1.4, hold_time=1.0, steering_gain=5.0)
    sensors = dataclasses.replace(C.SensorModel().noiseless(), lateral_accelerometer="path")
    p = C.parameters(vehicle, dt, switching=rule, sensors=sensors, steering_acceleration_gain=gain)
    traj = simulate(
        vehicle,
        strut,
        ex,
        dt,
        controller=C.switching,
        controller_params=p,
        controller_state=C.initial_state(4),
        outputs=("valves", "steering_angle", "lateral_acceleration"),
    )
    valves = np.asarray(traj.history["valves"])  # (4, 3, N)
    commands = np.asarray(traj.history["commands"])
    assert commands.shape == (4, 3, n) and np.all(commands == commands[:1])  # one rule, all four corners
    t = dt * np.arange(n)
    # the time at which the steering channel alone reaches the threshold (5 ms filter: a step later at most)
    crossing = t[np.argmax(rule.steering_gain * gain * np.asarray(traj.history["steering_angle"]) > 2.8)]
    assert np.max(np.abs(np.asarray(traj.history["lateral_acceleration"])[t <= crossing])) < 0.5
    closed = [t[np.argmax(valves[i, 2] < 0.1)] for i in range(4)]
    assert np.all(valves[:, 2, t < crossing] == 1.0)
    for c in closed:  # 0 -> 90 % closed in tau ln 10 = 92 ms, plus the detection
        assert crossing < c <= crossing + 0.04 * math.log(10) + 3 * dt, (crossing, closed)


def test_full_vehicle_scenario_roads_and_loads():
    # the default road is the roll plane's class C tracks (the same profile for the same seed); a load scales the
    # body and its inertias with the accumulators charged at the preset's mass; a bad road is refused by name
    from hpsjax.full_vehicle import defender_110
    from hpsjax.road import enveloped, sample_wheel_paths, two_track_iso8608

    preset, _ = defender_110()
    sc = C.full_vehicle_scenario(dt=0.02, straight_time=1.0, seed=2, sprung_mass=2600.0)
    assert (sc.road, sc.road_class) == ("iso8608", "C")
    v = sc.vehicle
    assert v.sprung_mass == 2600.0 and v.nominal_sprung_mass == preset.sprung_mass
    for name in ("roll_inertia", "pitch_inertia", "yaw_inertia"):
        assert getattr(v, name) == pytest.approx(getattr(preset, name) * 2600.0 / preset.sprung_mass)
    paving = C.full_vehicle_scenario(dt=0.02, straight_time=1.0, seed=2, road="belgian-paving")
    assert (paving.road, paving.road_class) == ("belgian-paving", None)
    # the class C road is the roll plane's two-track profile of the same seed, enveloped, a wheelbase later behind
    length = sc.speed * sc.duration + 10.0
    tracks = [enveloped(x, 0.2) for x in two_track_iso8608("C", length, float(preset.track_width), seed=2)]
    height, _ = sample_wheel_paths(*tracks, sc.speed, sc.dt, sc.n_steps, preset.wheelbase)
    np.testing.assert_allclose(np.asarray(sc.excitation.road_height), np.asarray(height), rtol=0, atol=1e-15)
    # ... and much smoother than the paving's D/E-boundary profile (past the 5 m start ramp)
    used = sc.speed * 0.5 * sc.dt * np.arange(2 * sc.n_steps + 1) > 6.0
    z_c, z_p = (np.asarray(x.excitation.road_height)[0, used] for x in (sc, paving))
    assert np.std(z_p) > 2.0 * np.std(z_c)
    with pytest.raises(ValueError, match="road"):
        C.full_vehicle_scenario(dt=0.02, straight_time=1.0, road="cobbles")
    with pytest.raises(ValueError, match="sprung_mass"):
        C.full_vehicle_scenario(dt=0.02, straight_time=1.0, sprung_mass=-1.0)
