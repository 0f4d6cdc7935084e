"""The preview driver on the ISO 3888-1 and ISO 3888-2 courses, with a Defender-like single-track model.

A check of `hpsjax.driver.PreviewDriver` (defaults or given gains) before the full vehicle: planar bicycle model at
constant speed (mass 2900 kg, yaw inertia 5700 kg m^2, CG midway on the 2.794 m wheelbase), the default Magic
Formula tyres at the static axle loads with their relaxation length, RK4 at 10 ms. Prints, per course and speed,
the cone strikes, the largest lane violation and path deviation, the peak road-wheel angle and lateral
acceleration.

    python experiments/driver_courses.py [--quick] [--json OUT] [--preview-time 0.85 --gain 1.0 --lag-time 0.1]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402

from hpsjax import _scripts as scripts  # noqa: E402
from hpsjax._files import atomic_write_text, json_text  # noqa: E402
from hpsjax.driver import PreviewDriver, state_rate  # noqa: E402
from hpsjax.manoeuvre import double_lane_change_course, obstacle_avoidance_course  # noqa: E402
from hpsjax.tyre import default_tyre, slip_angle_rate  # noqa: E402

MASS, YAW_INERTIA, A, B = 2900.0, 5700.0, 1.397, 1.397  # kg, kg m^2, m, m (assumed, Defender-like)
WIDTH, LENGTH = 1.79, 4.6  # m, Defender 110 body width (manoeuvre.DEFENDER_110_WIDTH) and an assumed length
TYRE = default_tyre()
LOAD_FRONT = MASS * 9.81 * B / (A + B) / 2.0
LOAD_REAR = MASS * 9.81 * A / (A + B) / 2.0


def rate(state, driver, path, speed):
    """State (x, y, yaw, v, r, delta, alpha_front, alpha_rear): the slip angles relax (tyre.slip_angle_rate)."""
    x, y, yaw, v, r, delta, alpha_front, alpha_rear = state
    force_front = 2.0 * TYRE.lateral_force(alpha_front, LOAD_FRONT)
    force_rear = 2.0 * TYRE.lateral_force(alpha_rear, LOAD_REAR)
    # contact-point lateral velocities in wheel axes (front wheel steered by delta)
    slip_front = (v + A * r) * jnp.cos(delta) - speed * jnp.sin(delta)
    speed_front = speed * jnp.cos(delta) + (v + A * r) * jnp.sin(delta)
    return jnp.stack([
        speed * jnp.cos(yaw) - v * jnp.sin(yaw),
        speed * jnp.sin(yaw) + v * jnp.cos(yaw),
        r,
        (force_front * jnp.cos(delta) + force_rear) / MASS - speed * r,
        (A * force_front * jnp.cos(delta) - B * force_rear) / YAW_INERTIA,
        state_rate(driver, delta, path, x, y, yaw, v, r, speed),
        slip_angle_rate(alpha_front, slip_front, speed_front, TYRE.relaxation_length),
        slip_angle_rate(alpha_rear, v - B * r, speed, TYRE.relaxation_length),
    ])  # fmt: skip


def drive(driver, course, speed, dt=0.01, lead_in=20.0):
    duration = (lead_in + course.course_length) / speed + 3.0
    initial = jnp.array([-lead_in, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])

    def step(state, _):
        k1 = rate(state, driver, course.path, speed)
        k2 = rate(state + 0.5 * dt * k1, driver, course.path, speed)
        k3 = rate(state + 0.5 * dt * k2, driver, course.path, speed)
        k4 = rate(state + dt * k3, driver, course.path, speed)
        state = state + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        return state, state

    return jax.lax.scan(step, initial, None, length=round(duration / dt))[1]


def main(argv=None) -> int:
    parser = scripts.parser(__doc__.splitlines()[0], common=False)
    parser.add_argument("--json", help="write the table as JSON to this file")
    parser.add_argument("--quick", action="store_true", help="12.5 m/s only")
    parser.add_argument("--preview-time", type=float, default=PreviewDriver.preview_time)
    parser.add_argument("--gain", type=float, default=PreviewDriver.gain)
    parser.add_argument("--lag-time", type=float, default=PreviewDriver.lag_time)
    args = parser.parse_args(argv)
    scripts.check_outputs(argparse.Namespace(json=None if args.json is None else Path(args.json)))
    driver = PreviewDriver(preview_time=args.preview_time, gain=args.gain, lag_time=args.lag_time)
    try:
        driver.validate()
    except ValueError as error:  # "gain = -1.0 (-) is outside ...": named by its option
        flag = "--" + str(error).split(" =")[0].replace("_", "-")
        raise scripts.ScriptError(f"argument {flag}: {error}") from None
    rows = []
    print(f"driver: preview {driver.preview_time} s, gain {driver.gain}, lag {driver.lag_time} s")
    print(f"{'course':<32} {'V m/s':>6} {'strikes':>7} {'lane m':>7} {'dev m':>6} {'delta deg':>9} {'a_y g':>6}")
    for course in (double_lane_change_course(WIDTH), obstacle_avoidance_course(WIDTH)):
        for speed in (12.5,) if args.quick else (10.0, 12.5, 16.0):
            history = jax.jit(drive, static_argnums=(1, 2))(driver, course, speed)
            result = course.evaluate(history[:, 0], history[:, 1], history[:, 2], WIDTH, LENGTH)
            lateral_acceleration = speed * history[:, 4]  # steady part, V r
            row = {
                "course": course.name,
                "speed": speed,
                "cone_strikes": int(result.cone_strikes),
                "max_lane_violation": float(result.max_lane_violation),
                "max_path_deviation": float(result.max_path_deviation),
                "peak_steer_deg": float(jnp.degrees(jnp.max(jnp.abs(history[:, 5])))),
                "peak_lateral_acceleration_g": float(jnp.max(jnp.abs(lateral_acceleration)) / 9.81),
            }
            rows.append(row)
            print(
                f"{row['course']:<32} {speed:>6.1f} {row['cone_strikes']:>7d} {row['max_lane_violation']:>7.3f} "
                f"{row['max_path_deviation']:>6.3f} {row['peak_steer_deg']:>9.2f} "
                f"{row['peak_lateral_acceleration_g']:>6.2f}"
            )
    if args.json:
        atomic_write_text(args.json, json_text({"driver": vars(args), "rows": rows}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(scripts.run(main))
