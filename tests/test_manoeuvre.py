"""Tests of hpsjax.manoeuvre: ISO 3888-1/-2 geometry, paths, cone strikes, circle test, open-loop steering."""

import math
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hpsjax.manoeuvre import (
    DEFAULT_DLC_SPEED,
    STANDARD_GRAVITY,
    CircularPath,
    SpeedHistory,
    SteadyStateCircle,
    double_lane_change,
    double_lane_change_course,
    obstacle_avoidance_course,
    sample_lateral_acceleration,
    sine_steer,
    step_steer,
    steering_from_csv,
)


@pytest.fixture(scope="module")
def dlc():
    return double_lane_change()


def test_default_speed_gives_severe_peak(dlc):
    assert dlc.speed == pytest.approx(45.0 / 3.6)
    peak = dlc.peak_lateral_acceleration / STANDARD_GRAVITY
    assert 0.6 <= peak <= 0.7
    t = jnp.linspace(0.0, dlc.duration, 20001)
    sampled = jnp.max(jnp.abs(dlc.lateral_acceleration(t))) / STANDARD_GRAVITY
    assert float(sampled) == pytest.approx(peak, rel=1e-3)


def test_iso3888_gate_geometry(dlc):
    b = 1.79
    gate_1, gate_3, gate_5 = dlc.gates
    assert (gate_1.entry, gate_1.exit, gate_3.entry, gate_3.exit, gate_5.entry, gate_5.exit) == (
        0.0, 15.0, 45.0, 70.0, 95.0, 110.0,
    )  # fmt: skip
    assert gate_1.width == pytest.approx(1.1 * b + 0.25)
    assert gate_3.width == pytest.approx(1.2 * b + 0.25)
    assert gate_5.width == pytest.approx(1.3 * b + 0.25)
    assert gate_3.right_boundary - gate_1.centre == pytest.approx(3.5)
    assert gate_5.right_boundary == pytest.approx(gate_1.right_boundary)


@pytest.mark.parametrize("vehicle_width", [1.5, 1.79, 2.2])
def test_path_within_cones(vehicle_width):
    dlc = double_lane_change(vehicle_width=vehicle_width)
    half = 0.5 * vehicle_width
    for gate in dlc.gates:
        x = np.linspace(gate.entry, gate.exit, 501)
        y = np.asarray(dlc.lateral_position(x))
        assert np.all(y - half > gate.right_boundary)
        assert np.all(y + half < gate.left_boundary)
        # straight inside the gates: no yaw, so the body's width is what must fit
        np.testing.assert_allclose(dlc.heading_slope(x), 0.0, atol=1e-12)
    # it does change lanes: in section 3 the body is entirely left of the section-1 lane
    assert float(dlc.lateral_position(57.5)) - half > dlc.gates[0].left_boundary


def test_curvature_matches_autodiff_of_path(dlc):
    x = jnp.linspace(15.5, 94.5, 101)
    dy = jax.vmap(jax.grad(dlc.lateral_position))(x)
    d2y = jax.vmap(jax.grad(jax.grad(dlc.lateral_position)))(x)
    np.testing.assert_allclose(dlc.heading_slope(x), dy, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(dlc.curvature(x), d2y / (1 + dy**2) ** 1.5, rtol=1e-10, atol=1e-12)


def test_lateral_acceleration_zero_outside_course_and_finite(dlc):
    entry = dlc.start_time
    before = jnp.linspace(-1.0, entry + 15.0 / dlc.speed - 1e-3, 200)
    np.testing.assert_array_equal(dlc.lateral_acceleration(before), 0.0)
    after = jnp.linspace(dlc.exit_time + 1e-6, dlc.duration + 5.0, 200)
    np.testing.assert_array_equal(dlc.lateral_acceleration(after), 0.0)
    t = jnp.linspace(0.0, dlc.duration, 5001)
    a = dlc.lateral_acceleration(t)
    assert bool(jnp.all(jnp.isfinite(a)))
    # the first lane change turns left: the first clearly non-zero a_y is positive
    significant = np.flatnonzero(np.abs(np.asarray(a)) > 0.05)
    assert float(a[significant[0]]) > 0.0
    assert entry < float(t[significant[0]]) and float(t[significant[-1]]) < dlc.exit_time


def test_lateral_acceleration_is_v_squared_kappa(dlc):
    # at constant speed along the path, a_y at station x equals V² κ(x)
    station = np.asarray(dlc.table_station)
    time = np.asarray(dlc.table_time)
    mask = (station > 16.0) & (station < 94.0)
    expected = dlc.speed**2 * np.asarray(dlc.curvature(station[mask]))
    np.testing.assert_allclose(dlc.lateral_acceleration(time[mask]), expected, rtol=1e-9, atol=1e-9)
    # course time is about 110 m / V (the path is slightly longer than 110 m)
    course_time = dlc.exit_time - dlc.start_time
    assert 110.0 / dlc.speed < course_time < 1.01 * 110.0 / dlc.speed
    assert dlc.duration == pytest.approx(dlc.exit_time + 3.0)


def test_peak_scales_with_speed_squared():
    slow = double_lane_change(DEFAULT_DLC_SPEED / 2.0)
    fast = double_lane_change(DEFAULT_DLC_SPEED)
    ratio = fast.peak_lateral_acceleration / slow.peak_lateral_acceleration
    assert ratio == pytest.approx(4.0, rel=1e-6)


def test_low_pass_response_smooths_and_lags():
    raw = double_lane_change()
    filtered = double_lane_change(response_frequency=1.2)
    assert filtered.peak_lateral_acceleration < raw.peak_lateral_acceleration
    assert filtered.peak_lateral_acceleration > 0.85 * raw.peak_lateral_acceleration
    t = jnp.linspace(0.0, raw.duration, 20001)
    lag = float(t[jnp.argmax(filtered.lateral_acceleration(t))] - t[jnp.argmax(raw.lateral_acceleration(t))])
    # a second-order low-pass with ζ = 0.7 delays by about 2ζ/ω = 0.19 s at 1.2 Hz
    assert 0.1 < lag < 0.3
    np.testing.assert_array_equal(filtered.lateral_acceleration(jnp.linspace(0.0, 2.0, 50)), 0.0)


def test_sample_lateral_acceleration_half_steps(dlc):
    dt, n_steps = 0.01, 900
    a = sample_lateral_acceleration(dlc, dt, n_steps)
    assert a.shape == (2 * n_steps + 1,)
    t = 0.5 * dt * np.arange(2 * n_steps + 1)
    np.testing.assert_allclose(a, dlc.lateral_acceleration(t))
    assert float(a[2 * 450]) == pytest.approx(float(dlc.lateral_acceleration(4.5)))
    with pytest.raises(ValueError, match="dt = 0.0 s"):
        sample_lateral_acceleration(dlc, 0.0, 10)
    with pytest.raises(ValueError, match="n_steps"):
        sample_lateral_acceleration(dlc, 0.01, 0)


def test_jit_vmap_and_pytree(dlc):
    t = jnp.linspace(0.0, dlc.duration, 64)
    eager = dlc.lateral_acceleration(t)
    np.testing.assert_allclose(jax.jit(lambda m, t: m.lateral_acceleration(t))(dlc, t), eager)
    np.testing.assert_allclose(jax.vmap(dlc.lateral_acceleration)(t), eager)
    leaves, treedef = jax.tree_util.tree_flatten(dlc)
    assert len(leaves) == 3
    rebuilt = jax.tree_util.tree_unflatten(treedef, leaves)
    assert rebuilt.speed == dlc.speed and rebuilt.exit_time == dlc.exit_time


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"speed": -1.0}, "speed = -1.0 m/s"),
        ({"vehicle_width": 0.0}, "vehicle_width = 0.0 m"),
        ({"start_time": -0.5}, "start_time = -0.5 s"),
        ({"response_frequency": 0.0}, "response_frequency = 0.0 Hz"),
    ],
)
def test_validation(kwargs, match):
    with pytest.raises(ValueError, match=match):
        double_lane_change(**kwargs)


# ----- paths, courses, open-loop inputs (driven manoeuvres) ------------------------------------------------


def test_dlc_path_is_the_manoeuvre_path(dlc):
    x = jnp.linspace(-5.0, 115.0, 241)
    np.testing.assert_allclose(dlc.path.lateral_offset(x), dlc.lateral_position(x), rtol=0, atol=0)
    np.testing.assert_allclose(dlc.path.heading(x), jnp.arctan(dlc.heading_slope(x)), rtol=0, atol=0)
    np.testing.assert_allclose(dlc.path.curvature(x), dlc.curvature(x), rtol=0, atol=0)
    course = dlc.course()
    assert course.gates == dlc.gates
    # lateral error: exact perpendicular distance on straights, first order on the blends
    assert float(dlc.path.lateral_error(5.0, 0.3)) == pytest.approx(0.3)
    x0, d = 30.0, 0.05
    y0, slope = float(dlc.lateral_position(x0)), float(dlc.heading_slope(x0))
    normal = np.array([-slope, 1.0]) / math.hypot(1.0, slope)
    px, py = np.array([x0, y0]) + d * normal
    assert float(dlc.path.lateral_error(px, py)) == pytest.approx(d, rel=1e-2)


@pytest.mark.parametrize("vehicle_width", [1.5, 1.79, 2.2])
def test_iso3888_2_geometry(vehicle_width):
    """ISO 3888-2:2011 Table 1: lanes 1.1 b + 0.25, b + 1, 1.3 b + 0.25 (>= 3 m); 12/13.5/11/12.5/12 m; 1 m gap."""
    b = vehicle_width
    course = obstacle_avoidance_course(b)
    lane_1, lane_3, lane_5 = course.gates
    assert (lane_1.entry, lane_1.exit, lane_3.entry, lane_3.exit, lane_5.entry, lane_5.exit) == (
        0.0,
        12.0,
        25.5,
        36.5,
        49.0,
        61.0,
    )
    assert course.course_length == 61.0
    assert lane_1.width == pytest.approx(1.1 * b + 0.25)
    assert lane_3.width == pytest.approx(b + 1.0)
    assert lane_5.width == pytest.approx(max(1.3 * b + 0.25, 3.0))
    assert lane_3.right_boundary - lane_1.left_boundary == pytest.approx(1.0)
    assert lane_5.right_boundary == pytest.approx(lane_1.right_boundary)
    assert lane_1.centre == 0.0
    # the path runs through every lane centre, straight inside the lanes
    for gate in course.gates:
        x = np.linspace(gate.entry, gate.exit, 101)
        np.testing.assert_allclose(course.path.lateral_offset(x), gate.centre, atol=1e-12)
        np.testing.assert_allclose(course.path.heading(x), 0.0, atol=1e-12)
        # cones on both lines, at the ends and at most 3 m apart
        for line in (gate.left_boundary, gate.right_boundary):
            on_line = course.cones[
                np.isclose(course.cones[:, 1], line)
                & (course.cones[:, 0] >= gate.entry)
                & (course.cones[:, 0] <= gate.exit)
            ]
            stations = np.sort(on_line[:, 0])
            assert stations[0] == gate.entry and stations[-1] == gate.exit
            assert np.max(np.diff(stations)) <= 3.0 + 1e-12


def test_defender_width_gives_the_3_m_exit_lane():
    assert obstacle_avoidance_course(1.79).gates[2].width == 3.0
    assert obstacle_avoidance_course(2.2).gates[2].width == pytest.approx(3.11)


def test_cone_strikes_on_a_synthetic_trajectory():
    """A body 0.5 m left of the centre line through lane 1 of ISO 3888-1 sweeps every cone of its left line."""
    b, length = 1.79, 4.6
    course = double_lane_change_course(b)
    x = jnp.linspace(-10.0, 20.0, 3001)
    y = jnp.full_like(x, 0.5)
    result = course.evaluate(x, y, jnp.zeros_like(x), b, length)
    lane_1 = course.gates[0]
    left_line = np.isclose(course.cones[:, 1], lane_1.left_boundary) & (course.cones[:, 0] <= lane_1.exit)
    assert int(result.cone_strikes) == int(np.sum(left_line)) == 6
    np.testing.assert_array_equal(np.asarray(result.struck), left_line)
    assert float(result.max_lane_violation) == pytest.approx(0.5 + 0.5 * b - lane_1.left_boundary)
    assert float(result.max_path_deviation) == pytest.approx(0.5)
    # the centred body misses every cone; a yawed one strikes the cones its corners sweep
    clean = course.evaluate(x, jnp.zeros_like(x), jnp.zeros_like(x), b, length)
    assert int(clean.cone_strikes) == 0 and float(clean.max_lane_violation) == 0.0
    yawed = course.evaluate(jnp.array([7.5]), jnp.array([0.0]), jnp.array([0.3]), b, length)
    corner_y = 0.5 * length * math.sin(0.3) + 0.5 * b * math.cos(0.3)
    assert float(yawed.max_lane_violation) == pytest.approx(corner_y - lane_1.left_boundary)
    assert int(yawed.cone_strikes) >= 1


def test_straight_run_misses_lane_3_by_the_offset():
    course = double_lane_change_course(1.79)
    x = jnp.linspace(-10.0, 120.0, 1301)
    result = course.evaluate(x, jnp.zeros_like(x), jnp.zeros_like(x), 1.79, 4.6)
    assert int(result.cone_strikes) == 0
    # the far (right) corners are 3.5 m + b/2 right of the lane-3 right cone line
    assert float(result.max_lane_violation) == pytest.approx(3.5 + 0.5 * 1.79)


def test_course_result_jits():
    course = obstacle_avoidance_course()
    x = jnp.linspace(0.0, 61.0, 100)
    eager = course.evaluate(x, 0.1 * x / 61.0, jnp.zeros_like(x), 1.79, 4.6)
    jitted = jax.jit(lambda x, y, psi: course.evaluate(x, y, psi, 1.79, 4.6))(x, 0.1 * x / 61.0, jnp.zeros_like(x))
    assert int(jitted.cone_strikes) == int(eager.cone_strikes)
    assert float(jitted.max_lane_violation) == float(eager.max_lane_violation)


@pytest.mark.parametrize("turn", [1.0, -1.0])
def test_circular_path(turn):
    radius = 40.0
    path = CircularPath(radius, turn)
    theta = jnp.linspace(0.0, 2.0 * math.pi, 17)
    # points on the circle entered at the origin heading +x
    x = radius * jnp.sin(theta)
    y = turn * radius * (1.0 - jnp.cos(theta))
    np.testing.assert_allclose(path.lateral_error(x, y), 0.0, atol=1e-12)
    heading = np.unwrap(np.asarray(path.heading_at(x, y)))
    np.testing.assert_allclose(heading, turn * np.asarray(theta), atol=1e-12)
    # 1 m to the left of the direction of travel
    assert float(path.lateral_error(0.0, 1.0)) == pytest.approx(1.0)
    np.testing.assert_allclose(path.curvature(jnp.zeros(3)), turn / radius)


def test_steady_state_circle_schedule():
    test = SteadyStateCircle(radius=40.0, initial_speed=5.0, lateral_acceleration_rate=0.1, duration=60.0)
    t = jnp.linspace(0.0, 60.0, 7)
    np.testing.assert_allclose(test.reference_lateral_acceleration(t), 25.0 / 40.0 + 0.1 * t, rtol=1e-14)
    np.testing.assert_allclose(jax.vmap(jax.grad(test.distance))(t + 0.1), test.speed(t + 0.1), rtol=1e-12)
    np.testing.assert_allclose(test.reference_yaw(t), test.distance(t) / 40.0, rtol=1e-14)
    np.testing.assert_allclose(test.reference_yaw_rate(t), test.speed(t) / 40.0, rtol=1e-14)
    assert float(test.distance(0.0)) == 0.0
    assert test.path == CircularPath(40.0, 1.0)
    with pytest.raises(ValueError, match="radius"):
        SteadyStateCircle(radius=-1.0)
    with pytest.raises(ValueError, match="turn"):
        SteadyStateCircle(turn=0.5)


def test_step_and_sine_steer():
    step = step_steer(0.5, start_time=1.0, rise_time=0.2, duration=4.0)
    assert float(step.steering_wheel_angle(0.99)) == 0.0
    assert float(step.steering_wheel_angle(1.1)) == pytest.approx(0.25, abs=1e-9)  # q(1/2) = 1/2
    assert float(step.steering_wheel_angle(3.0)) == pytest.approx(0.5)
    assert float(step.road_wheel_angle(3.0, 20.0)) == pytest.approx(0.025)
    sine = sine_steer(0.3, 0.5, start_time=1.0, cycles=1.0)
    assert float(sine.steering_wheel_angle(1.5)) == pytest.approx(0.3 * math.sin(math.pi / 2.0), abs=1e-9)
    assert float(sine.steering_wheel_angle(2.5)) == pytest.approx(-0.3, abs=1e-9)
    assert float(sine.steering_wheel_angle(3.5)) == 0.0
    assert sine.duration == pytest.approx(6.0)
    with pytest.raises(ValueError, match="frequency"):
        sine_steer(0.3, 0.0)


def test_steering_csv_round_trip(tmp_path):
    file = tmp_path / "steer.csv"
    file.write_text("time,steering_wheel_angle\n0,0\n1,10\n2,-10\n")
    history = steering_from_csv(file, angle_unit="deg")
    assert float(history.steering_wheel_angle(0.5)) == pytest.approx(math.radians(5.0))
    assert float(history.steering_wheel_angle(1.5)) == pytest.approx(0.0, abs=1e-15)
    assert history.kind == "table"


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("t,angle\n0,0\n1,1\n", "line 1: header"),
        ("time,steering_wheel_angle\n0,0\n1,x\n", "line 3"),
        ("time,steering_wheel_angle\n0,0\n", "at least two rows"),
        ("time,steering_wheel_angle\n0,0\n0,1\n", "line 3"),
        ("time,steering_wheel_angle\n0,0\n1,nan\n", "non-finite"),
        ("", "empty"),
    ],
)
def test_steering_csv_rejects(tmp_path, text, match):
    file = tmp_path / "bad.csv"
    file.write_text(text)
    with pytest.raises(ValueError, match=match):
        steering_from_csv(file)


def test_course_result_batch_equals_loop():
    course = double_lane_change_course()
    x = jnp.linspace(-10.0, 20.0, 301)
    offsets = jnp.array([0.0, 0.3, 0.5])
    y = offsets[:, None] + jnp.zeros_like(x)
    batched = course.evaluate(jnp.broadcast_to(x, y.shape), y, jnp.zeros_like(y), 1.79, 4.6)
    for i, offset in enumerate(offsets):
        single = course.evaluate(x, jnp.full_like(x, offset), jnp.zeros_like(x), 1.79, 4.6)
        for field, value in zip(single._fields, single):
            np.testing.assert_array_equal(getattr(batched, field)[i], value, err_msg=field)


def test_speed_histories_are_differentiable_leaf_by_leaf():
    """`jax.grad` with respect to a whole speed history rebuilds it from its gradients (a radius gradient is
    negative): its construction checks must not run then. Closed forms: V = sqrt(V_0^2 + R a t) and the knots'
    linear weights."""
    circle = SteadyStateCircle(radius=40.0, initial_speed=5.0, lateral_acceleration_rate=0.1, duration=60.0)
    t = 10.0
    g = jax.grad(lambda c: c.speed(t))(circle)
    speed = math.sqrt(5.0**2 + 40.0 * 0.1 * t)
    np.testing.assert_allclose(g.radius, 0.1 * t / (2 * speed), rtol=1e-14)
    np.testing.assert_allclose(g.initial_speed, 5.0 / speed, rtol=1e-14)
    np.testing.assert_allclose(g.lateral_acceleration_rate, 40.0 * t / (2 * speed), rtol=1e-14)
    history = SpeedHistory(times=jnp.array([0.0, 4.0]), speeds=jnp.array([10.0, 20.0]))
    h = jax.grad(lambda s: s.speed(1.0))(history)
    np.testing.assert_allclose(h.speeds, [0.75, 0.25], rtol=1e-14)
    np.testing.assert_allclose(h.times, [-10.0 * 0.75 / 4.0, -10.0 * 0.25 / 4.0], rtol=1e-14)
