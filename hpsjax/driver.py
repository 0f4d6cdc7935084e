"""A path-following driver: single-point preview of the predicted position, with a first-order steering lag.

Model (a single-point form of MacAdam's preview driver: MacAdam, "Application of an optimal preview control for
simulation of closed-loop automobile driving", IEEE Trans. SMC 11(6), 1981)
----------------------------------------------------------------------------------------------------------------
The driver predicts where the vehicle will be after a preview time T if it kept its speed V, body-axis lateral
velocity v and yaw rate r (an arc; `predicted_point`), to second order in body axes

    Δ_forward ≈ V T,   Δ_lateral ≈ v T + V r T²/2,   D = sqrt((V T_p)² + D_min²),   T = D/V,

measures the path's lateral error at that predicted point, e = path.lateral_error(x_pred, y_pred) (positive:
left of the path), and corrects the current road-wheel angle δ by the steer that would cancel it over the
preview distance: with the driver's internal model "δ = L_s κ" (a steer change Δδ bends the path by Δκ = Δδ/L_s,
displacing it laterally by Δκ D²/2 after D),

    δ_dem = clip(δ − G · 2 L_s e / D², −δ_max, δ_max)   (steering lock δ_max),

with G a dimensionless gain (1: the internal model's exact correction), L_s the steering length (the wheelbase
of a neutral-steer car) and T_p the preview time. The demand reaches the road wheels through a first-order lag
(neuromuscular and steering-system response; 0.1 s by default, an assumption):

    dδ/dt = (δ_dem − δ)/τ.

Because the correction is incremental, the loop has integral action: on a circle the steady state has zero
predicted error whatever the car's understeer, so the car holds the radius with the steer it needs
(δ = L/R + K a_y of the linear bicycle model, checked in the tests).

Defaults (preview 0.85 s, G = 1, τ = 0.1 s) were chosen from a scan over preview time, gain and lag with a
Defender-like bicycle model on the default Magic Formula tyres (docs/models/tyres-and-driver.md): they drive
the ISO 3888-1 lane change at 10, 12.5 and 16 m/s without touching a cone.

State and use: the driver state is the road-wheel angle δ (`init_state`, `state_rate`); the vehicle steers
its wheels with that state. `steering_angle(..., state=δ)` is the demand; with `state=0` it is a plain
proportional preview law (no lag, no integral action). The steering-wheel angle is i_s δ
(`steering_wheel_angle`).

Sign conventions: ISO 8855 axes (x forward, y left, yaw ψ positive counter-clockwise seen from above); a
positive δ steers to the left.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from hpsjax._checks import check_positive, check_range, short_repr


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class PreviewDriver:
    """Single-point preview driver parameters (every field a float leaf: differentiable and vmappable).

    Attributes:
        preview_time: T_p, s: the preview distance is about V T_p.
        gain: G (-), the loop gain on the pure-pursuit steer demand.
        steering_length: L_s, m: the driver's model of the road-wheel angle per path curvature (δ = L_s κ);
            default the Defender 110's wheelbase, 2.794 m (Land Rover's specification).
        steering_ratio: i_s (-): steering-wheel angle per road-wheel angle.
        max_steer: δ_max, rad: road-wheel steering lock.
        lag_time: τ, s: first-order lag between the demand and the road-wheel angle.
        min_preview_distance: D_min, m: keeps the preview distance finite at low speed.
    """

    preview_time: float = 0.85  # s
    gain: float = 1.0  # -
    steering_length: float = 2.794  # m
    steering_ratio: float = 20.0  # -
    max_steer: float = 0.6  # rad
    lag_time: float = 0.1  # s
    min_preview_distance: float = 2.0  # m

    def validate(self) -> None:
        check_positive("preview_time", self.preview_time, "s")
        check_positive("gain", self.gain, "(-)")
        check_positive("steering_length", self.steering_length, "m")
        check_positive("steering_ratio", self.steering_ratio, "(-)")
        check_range("max_steer", self.max_steer, "rad", lower=0.0, upper=1.5)
        check_positive("lag_time", self.lag_time, "s")
        check_positive("min_preview_distance", self.min_preview_distance, "m")

    def replace(self, **changes) -> PreviewDriver:
        return dataclasses.replace(self, **changes)

    def init_state(self) -> jax.Array:
        """Initial driver state: the road-wheel angle δ = 0 rad."""
        return init_state(self)


def obstacle_avoidance_driver() -> PreviewDriver:
    """The preview driver tuned for the ISO 3888-2 obstacle avoidance on the Defender preset: preview 0.7 s, gain
    1.3, lag 0.1 s (the other parameters the defaults).

    Chosen from a scan over preview time (0.5-1.0 s), gain (0.8-1.6) and lag (0.05, 0.1 s) with
    `hpsjax.defender_110()` in the handling setting (valve 3 closed) at 10-20 m/s (`python
    experiments/obstacle_avoidance.py`, docs/models/tyres-and-driver.md): it is the one setting that drives the
    course without a cone strike at 10, 12.5, 13 and 13.5 m/s; none of the scan drives it cleanly at 14 m/s or
    faster. The default driver (preview 0.85 s) strikes one cone from 10 to 13.5 m/s there. The shorter preview
    follows the course's 3.5 m offset within 13.5 m more tightly; on the ISO 3888-1 course the default's longer
    preview is the steadier one.
    """
    return PreviewDriver(preview_time=0.7, gain=1.3, lag_time=0.1)


def init_state(driver: PreviewDriver) -> jax.Array:
    """The driver's initial state, the road-wheel angle δ = 0 rad (a scalar)."""
    del driver
    return jnp.zeros(())


def _sinc(u):
    """sin(u)/u, with accurate derivatives through u = 0.

    Below |u| = 0.1 the Maclaurin series to u^8 (truncation below 3e-18); above it sin(u)/u, whose derivative
    (u cos u - sin u)/u^2 cancels to about 1e-14 there. Not `jnp.sinc`: autodiff of its sin(x)/x branch loses the
    derivative to cancellation at small x (relative error ~1e-16/x^2: at x = 1e-7 it is 3 % off in forward mode and
    the two modes disagree), and the driver's yaw-rate arc evaluates it at u = r T, near 0 on every straight; the
    full vehicle's reverse-mode gradients were off by up to 5 % (tests/test_driver.py).
    """
    u = jnp.asarray(u, dtype=float)
    small = jnp.abs(u) < 0.1
    u2 = jnp.where(small, u, 0.0) ** 2
    series = 1.0 - u2 / 6.0 * (1.0 - u2 / 20.0 * (1.0 - u2 / 42.0 * (1.0 - u2 / 72.0)))
    safe = jnp.where(small, 1.0, u)
    return jnp.where(small, series, jnp.sin(safe) / safe)


def _check_driver(driver, speed) -> None:
    """`TypeError` unless `driver` is a `PreviewDriver`; its ranges and the speed (> 0: the preview horizon is
    D/V) when they are concrete (a zero lag or speed would steer with NaN, a negative speed with nonsense)."""
    if not isinstance(driver, PreviewDriver):
        raise TypeError(f"driver = {short_repr(driver)} is not a driver: expected an hpsjax.driver.PreviewDriver")
    driver.validate()
    check_positive("speed", speed, "m/s")


def _check_path(path) -> None:
    if not callable(getattr(path, "lateral_error", None)):
        raise TypeError(
            f"path = {short_repr(path)} is not a path: expected one with lateral_error(x, y), e.g. "
            "hpsjax.manoeuvre.Path or CircularPath"
        )


def predicted_point(driver: PreviewDriver, x, y, yaw, lateral_velocity, yaw_rate, speed):
    """Where the vehicle will be after the preview time, holding its body-axis velocity (V, v) and yaw rate r.

    T = D/V with D = sqrt((V T_p)² + D_min²). With θ = r T the body-axis displacement is the exact arc

        Δ_forward = T (V sinc θ − v sin(θ/2) sinc(θ/2)),   Δ_lateral = T (V sin(θ/2) sinc(θ/2) + v sinc θ),

    sinc u = sin(u)/u (so that a car travelling along a circle predicts a point on it). Returns
    (x_pred, y_pred, D) in m.
    """
    _check_driver(driver, speed)
    speed = jnp.asarray(speed, dtype=float)
    distance = jnp.sqrt((speed * driver.preview_time) ** 2 + driver.min_preview_distance**2)
    horizon = distance / speed
    turn = yaw_rate * horizon
    chord = jnp.sin(0.5 * turn) * _sinc(0.5 * turn)  # (1 - cos θ)/θ
    forward = horizon * (speed * _sinc(turn) - lateral_velocity * chord)
    lateral = horizon * (speed * chord + lateral_velocity * _sinc(turn))
    cos, sin = jnp.cos(yaw), jnp.sin(yaw)
    return x + forward * cos - lateral * sin, y + forward * sin + lateral * cos, distance


def steering_angle(driver: PreviewDriver, path, x, y, yaw, lateral_velocity, yaw_rate, speed, state=0.0):
    """The driver's road-wheel steering demand δ_dem in rad (positive left).

    δ_dem = clip(δ − G 2 L_s e_pred / D², −δ_max, δ_max), e_pred = path.lateral_error(predicted point).

    Args:
        driver: a `PreviewDriver`.
        path: anything with `lateral_error(x, y)` (m, positive left of the path), e.g.
            `hpsjax.manoeuvre.Path` or `CircularPath`.
        x: longitudinal position of the vehicle's reference point (the CG), m, ground axes.
        y: its lateral position, m (positive left).
        yaw: heading ψ in rad.
        lateral_velocity: v, body-axis lateral velocity of the reference point in m/s (positive left).
        yaw_rate: r in rad/s.
        speed: forward speed V in m/s (> 0).
        state: the current road-wheel angle δ in rad (the driver state); 0 gives the plain preview law.

    Returns:
        δ_dem in rad, |δ_dem| <= max_steer.
    """
    _check_path(path)
    x_p, y_p, distance = predicted_point(driver, x, y, yaw, lateral_velocity, yaw_rate, speed)
    error = path.lateral_error(x_p, y_p)
    # a hard clip, not a smooth tanh: with the incremental law any curvature of the limiter below the lock
    # would leave a steady path offset (delta_dem = delta needs e = 0 only where the limiter is the identity)
    demand = state - driver.gain * 2.0 * driver.steering_length * error / distance**2
    return jnp.clip(demand, -driver.max_steer, driver.max_steer)


def state_rate(driver: PreviewDriver, state, path, x, y, yaw, lateral_velocity, yaw_rate, speed) -> jax.Array:
    """dδ/dt = (δ_dem − δ)/τ in rad/s: the lagged road-wheel angle δ = `state` follows the demand."""
    demand = steering_angle(driver, path, x, y, yaw, lateral_velocity, yaw_rate, speed, state)
    return (demand - state) / driver.lag_time


def steering_wheel_angle(driver: PreviewDriver, road_wheel_angle) -> jax.Array:
    """Steering-wheel angle i_s δ in rad."""
    if not isinstance(driver, PreviewDriver):
        raise TypeError(f"driver = {short_repr(driver)} is not a driver: expected an hpsjax.driver.PreviewDriver")
    check_range("road_wheel_angle", road_wheel_angle, "rad")
    return driver.steering_ratio * road_wheel_angle


__all__ = [
    "PreviewDriver",
    "init_state",
    "obstacle_avoidance_driver",
    "predicted_point",
    "state_rate",
    "steering_angle",
    "steering_wheel_angle",
]
