"""Tests of hpsjax.manoeuvre: ISO 3888-1 geometry, path inside the cones, lateral acceleration history."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hpsjax.manoeuvre import (
    DEFAULT_DLC_SPEED,
    STANDARD_GRAVITY,
    double_lane_change,
    sample_lateral_acceleration,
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
    lag = float(
        t[jnp.argmax(filtered.lateral_acceleration(t))] - t[jnp.argmax(raw.lateral_acceleration(t))]
    )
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
