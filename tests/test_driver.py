"""Tests of hpsjax.driver: the preview driver closing the loop on a bicycle model written here."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.optimize import fsolve

from hpsjax.driver import PreviewDriver, init_state, state_rate, steering_angle, steering_wheel_angle
from hpsjax.manoeuvre import CircularPath, Path, double_lane_change_course
from hpsjax.tyre import default_tyre

# A Defender-110-like single-track model: total mass, yaw inertia, CG to the axles (the Defender 110's wheelbase).
MASS, YAW_INERTIA, A, B = 2900.0, 5700.0, 1.397, 1.397
GRAVITY = 9.81
TYRE = default_tyre()
LOAD_FRONT = MASS * GRAVITY * B / (A + B) / 2.0
LOAD_REAR = MASS * GRAVITY * A / (A + B) / 2.0
# axle cornering stiffnesses (two tyres each) at the static loads, N/rad
C_FRONT = 2.0 * float(TYRE.cornering_stiffness(LOAD_FRONT))
C_REAR = 2.0 * float(TYRE.cornering_stiffness(LOAD_REAR))


def bicycle_rate(state, driver, path, speed, magic_formula):
    """Planar single-track model at constant speed; state (x, y, yaw, v, r, delta), delta the driver's state."""
    x, y, yaw, v, r, delta = state
    alpha_front = delta - jnp.arctan((v + A * r) / speed)
    alpha_rear = -jnp.arctan((v - B * r) / speed)
    if magic_formula:
        force_front = 2.0 * TYRE.lateral_force(alpha_front, LOAD_FRONT)
        force_rear = 2.0 * TYRE.lateral_force(alpha_rear, LOAD_REAR)
    else:
        force_front, force_rear = C_FRONT * alpha_front, C_REAR * alpha_rear
    v_dot = (force_front * jnp.cos(delta) + force_rear) / MASS - speed * r
    r_dot = (A * force_front * jnp.cos(delta) - B * force_rear) / YAW_INERTIA
    return jnp.stack([
        speed * jnp.cos(yaw) - v * jnp.sin(yaw),
        speed * jnp.sin(yaw) + v * jnp.cos(yaw),
        r, v_dot, r_dot,
        state_rate(driver, delta, path, x, y, yaw, v, r, speed),
    ])  # fmt: skip


def drive(driver, path, speed, duration, *, start=(-20.0, 0.0, 0.0), dt=0.01, magic_formula=False):
    """RK4 in lax.scan; returns the state history, shape (n, 6)."""
    initial = jnp.array([*start, 0.0, 0.0, 0.0]).at[5].set(init_state(driver))

    def step(state, _):
        k1 = bicycle_rate(state, driver, path, speed, magic_formula)
        k2 = bicycle_rate(state + 0.5 * dt * k1, driver, path, speed, magic_formula)
        k3 = bicycle_rate(state + 0.5 * dt * k2, driver, path, speed, magic_formula)
        k4 = bicycle_rate(state + dt * k3, driver, path, speed, magic_formula)
        state = state + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        return state, state

    return jax.lax.scan(step, initial, None, length=round(duration / dt))[1]


STRAIGHT = Path((10.0, 20.0, 30.0, 40.0, 50.0), (0.0, 0.0, 0.0))


def test_closed_loop_converges_onto_a_straight_path():
    """Released 1 m left of a straight line, the car settles on it (error -> 0, steer -> 0)."""
    history = drive(PreviewDriver(), STRAIGHT, 12.5, 8.0, start=(0.0, 1.0, 0.0))
    y = np.asarray(history[:, 1])
    assert abs(y[-1]) < 1e-3 and abs(float(history[-1, 5])) < 1e-4
    assert np.max(np.abs(y)) <= 1.0 + 1e-9  # it steers back at once, never further out
    overshoot = -np.min(y)
    assert overshoot < 0.2


def test_circle_steady_state_matches_bicycle_equilibrium():
    """On a 40 m circle the car holds the radius with the steer of the model's equilibrium on that circle.

    Reference: the steady state (v, r, delta) of the same single-track equations solved by SciPy with the CG
    path radius sqrt(V^2 + v^2)/r = R; and, to first order, the closed form delta = L/R + K a_y.
    """
    radius, speed = 40.0, 10.0
    history = drive(PreviewDriver(), CircularPath(radius), speed, 25.0, start=(0.0, 0.0, 0.0))
    x, y, v, r, delta = (float(history[-1, i]) for i in (0, 1, 3, 4, 5))
    assert math.hypot(x, y - radius) == pytest.approx(radius, abs=1e-6)

    def residual(unknowns):
        v_, r_, delta_ = unknowns
        rates = bicycle_rate(
            jnp.array([0.0, 0.0, 0.0, v_, r_, delta_]), PreviewDriver(), CircularPath(radius), speed, False
        )
        return [float(rates[3]), float(rates[4]), math.hypot(speed, v_) / r_ - radius]

    v_ref, r_ref, delta_ref = fsolve(residual, [0.0, speed / radius, 0.1], xtol=1e-13)
    assert delta == pytest.approx(delta_ref, rel=1e-6)
    assert r == pytest.approx(r_ref, rel=1e-6)
    assert v == pytest.approx(v_ref, rel=1e-5)
    wheelbase = A + B
    understeer = MASS / wheelbase * (B / C_FRONT - A / C_REAR)  # rad per m/s^2
    assert delta == pytest.approx(wheelbase / radius + understeer * speed**2 / radius, rel=1e-2)


def test_double_lane_change_clean_with_magic_formula_tyres():
    course = double_lane_change_course()
    speeds = jnp.array([10.0, 12.5])
    duration = 130.0 / 10.0 + 2.0  # 20 m lead-in + 110 m course at the lower speed, and 2 s

    @jax.jit
    def histories(speeds):
        return jax.vmap(lambda v: drive(PreviewDriver(), course.path, v, duration, magic_formula=True))(speeds)

    for history in histories(speeds):
        result = course.evaluate(history[:, 0], history[:, 1], history[:, 2], vehicle_length=4.6)
        assert float(jnp.max(history[:, 0])) > 110.0 + 2.3  # through the exit
        assert int(result.cone_strikes) == 0
        assert float(result.max_lane_violation) == 0.0
        assert float(result.max_path_deviation) < 0.5
        assert float(jnp.max(jnp.abs(history[:, 5]))) < PreviewDriver().max_steer


def test_steering_lock_is_respected():
    driver = PreviewDriver(max_steer=0.1)
    assert float(steering_angle(driver, STRAIGHT, 0.0, -50.0, 0.0, 0.0, 0.0, 10.0, 0.0)) == pytest.approx(0.1)
    demand = steering_angle(driver, STRAIGHT, 0.0, -0.5, 0.0, 0.0, 0.0, 10.0, 0.02)
    assert float(demand) == pytest.approx(0.02 + 2.0 * driver.steering_length * 0.5 / (8.5**2 + 2.0**2), rel=1e-12)
    assert 0.0 < float(demand) < 0.1
    assert float(steering_wheel_angle(driver, 0.05)) == pytest.approx(20.0 * 0.05)


def test_sign_convention():
    """Right of the path (y < 0) the driver steers left (delta > 0)."""
    assert float(steering_angle(PreviewDriver(), STRAIGHT, 0.0, -0.3, 0.0, 0.0, 0.0, 10.0)) > 0.0
    assert float(steering_angle(PreviewDriver(), STRAIGHT, 0.0, 0.3, 0.0, 0.0, 0.0, 10.0)) < 0.0


def test_gradient_with_respect_to_gain_matches_finite_differences():
    course = double_lane_change_course()

    def tracking_cost(gain, preview_time):
        driver = PreviewDriver(gain=gain, preview_time=preview_time)
        history = drive(driver, course.path, 12.5, 4.0, start=(10.0, 0.0, 0.0), dt=0.02)
        return jnp.mean(course.path.lateral_error(history[:, 0], history[:, 1]) ** 2)

    # forward mode (two parameters): cheaper to compile than reverse mode through the scan
    d_gain, d_preview = jax.jit(jax.jacfwd(tracking_cost, argnums=(0, 1)))(1.0, 0.85)
    cost = jax.jit(tracking_cost)
    h = 1e-5
    fd_gain = (cost(1.0 + h, 0.85) - cost(1.0 - h, 0.85)) / (2 * h)
    fd_preview = (cost(1.0, 0.85 + h) - cost(1.0, 0.85 - h)) / (2 * h)
    assert np.isfinite(float(d_gain)) and float(d_gain) != 0.0
    assert float(d_gain) == pytest.approx(float(fd_gain), rel=1e-6)
    assert float(d_preview) == pytest.approx(float(fd_preview), rel=1e-6)


def test_vmap_over_drivers_equals_loop():
    gains = jnp.array([0.8, 1.0, 1.3])
    drivers = jax.vmap(lambda g: PreviewDriver(gain=g))(gains)
    batched = jax.vmap(lambda d: steering_angle(d, STRAIGHT, 0.0, 0.4, 0.05, 0.2, 0.1, 12.0, 0.01))(drivers)
    looped = [
        float(steering_angle(PreviewDriver(gain=float(g)), STRAIGHT, 0.0, 0.4, 0.05, 0.2, 0.1, 12.0, 0.01))
        for g in gains
    ]
    np.testing.assert_allclose(batched, looped, rtol=1e-14)


@pytest.mark.parametrize(
    ("change", "name"),
    [
        ({"preview_time": 0.0}, "preview_time"),
        ({"gain": -1.0}, "gain"),
        ({"lag_time": 0.0}, "lag_time"),
        ({"max_steer": 2.0}, "max_steer"),
        ({"steering_ratio": float("inf")}, "steering_ratio"),
    ],
)
def test_validate_rejects(change, name):
    with pytest.raises(ValueError, match=name):
        PreviewDriver().replace(**change).validate()


def test_sinc_and_its_derivative_are_accurate_through_zero():
    """The driver's sin(u)/u and its first derivative against the Maclaurin series (|u| < 0.1) and the closed
    form (u cos u - sin u)/u^2 in long double, in both modes: autodiff of jnp.sinc's sin(x)/x branch loses the
    derivative to cancellation at small x (3 % at 1e-7), which made reverse-mode gradients of driven runs wrong."""
    from hpsjax.driver import _sinc

    long = np.longdouble
    for u in (0.0, 1e-12, 1e-9, 1e-7, 1e-5, 1e-3, 0.0999999, 0.1, 0.1000001, 0.5, 2.0, -0.05, -3.0):
        x = long(u)
        if abs(u) < 0.1:
            value = 1 - x**2 / 6 + x**4 / 120 - x**6 / 5040 + x**8 / 362880
            slope = -x / 3 + x**3 / 30 - x**5 / 840 + x**7 / 45360
        else:
            value, slope = np.sin(x) / x, (x * np.cos(x) - np.sin(x)) / x**2
        assert abs(float(_sinc(u)) - float(value)) <= np.finfo(float).eps * abs(float(value))  # one ulp
        assert abs(float(jax.grad(_sinc)(u)) - float(slope)) <= 2e-15, u
        assert abs(float(jax.jvp(_sinc, (u,), (1.0,))[1]) - float(slope)) <= 2e-15, u


def test_driven_full_vehicle_reverse_mode_equals_forward_mode():
    """`jax.grad` (checkpointed) and `jax.jacfwd` of a driven full-vehicle batch objective agree to 1e-10 (with
    jnp.sinc in the driver's preview they differed by 1e-5 to 5e-2, depending on the load and the batch)."""
    from hpsjax import full_vehicle as fv
    from hpsjax import metrics
    from hpsjax.road import two_track_iso8608
    from hpsjax.simulation import simulate

    vehicle0, strut = fv.defender_110()
    dt, steps = 1e-3, 1000
    left, right = two_track_iso8608("C", 20.0 * steps * dt + 10.0, 1.486, seed=8608)
    ex = fv.road_excitation(
        vehicle0, dt, steps, 20.0, left, right, driver=PreviewDriver(), path=double_lane_change_course().path
    )
    factors = jnp.array([1.01107624, 0.92489222, 1.04185575, 0.90692766])

    def mean(volumes, checkpoint):
        def one(factor):
            vehicle = vehicle0.replace(sprung_mass=vehicle0.sprung_mass * factor, nominal_sprung_mass=2400.0)
            history = simulate(
                vehicle,
                strut.replace(accumulator_volumes=volumes),
                ex,
                dt,
                outputs=("body_acceleration",),
                checkpoint=checkpoint,
            ).history
            return metrics.wk_weighted_rms(history["body_acceleration"][0], dt)

        return jnp.mean(jax.vmap(one)(factors))

    volumes = jnp.asarray(strut.accumulator_volumes, dtype=float)
    reverse = np.asarray(jax.jit(jax.grad(lambda v: mean(v, True)))(volumes))
    forward = np.asarray(jax.jit(jax.jacfwd(lambda v: mean(v, False)))(volumes))
    np.testing.assert_allclose(reverse, forward, rtol=1e-10)
