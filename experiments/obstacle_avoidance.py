"""The Defender preset in the ISO 3888-2 obstacle avoidance: a scan over speeds and preview-driver settings.

The full vehicle (`hpsjax.defender_110`, BWR gas with the energy equation; the handling setting, valve 3
closed, unless --soft) is driven by `hpsjax.driver.PreviewDriver` through `hpsjax.manoeuvre.
obstacle_avoidance_course()` from 10 m before its entry, at constant speed. For each speed and each driver setting
(preview time x gain x lag, vmapped in one compiled program) the script reports the cone strikes, the largest lane
violation and path deviation, the peak roll on the course, the smallest tyre load and the peak road-wheel angle.
The largest speed without a cone strike, per setting, closes the table.

    python experiments/obstacle_avoidance.py [--quick] [--soft] [--json OUT]
        [--speeds 12.5,13,13.5,14] [--preview-times 0.7,0.85] [--gains 1.0,1.3] [--lag-times 0.1]
"""

from __future__ import annotations

import itertools

import _common
import jax
import jax.numpy as jnp
import numpy as np

from hpsjax import full_vehicle as fv
from hpsjax import simulation as sim
from hpsjax.driver import PreviewDriver
from hpsjax.manoeuvre import obstacle_avoidance_course

LEAD_IN = 10.0  # m before the course's entry
DT = 1e-3  # s


def _floats(text: str) -> list[float]:
    return [_common.positive_float(v) for v in text.split(",")]


def scan(speeds, preview_times, gains, lag_times, *, soft=False):
    """Course metrics for every speed (rows) and driver setting (columns), as a dict of arrays (S, D)."""
    vehicle, strut = fv.defender_110()
    if not soft:
        strut = strut.replace(valve3_open=0.0)
    course = obstacle_avoidance_course()
    settings = list(itertools.product(preview_times, gains, lag_times))
    drivers = jax.tree_util.tree_map(
        lambda *leaves: jnp.array(leaves),
        *[PreviewDriver(preview_time=p, gain=g, lag_time=lag) for p, g, lag in settings],
    )
    n = round((LEAD_IN + course.course_length + 10.0) / min(speeds) / DT)

    @jax.jit
    def run(speed):
        def one(driver):
            ex = fv.road_excitation(vehicle, DT, n, speed, driver=driver, path=course.path, start=(-LEAD_IN, 0.0, 0.0))
            tr = sim.simulate(
                vehicle, strut, ex, DT, outputs=("planar_position", "body_position", "tyre_force", "steering_angle")
            )
            out = fv.course_metrics(tr, course, vehicle_length=fv.DEFENDER_LENGTH)
            out["min_tyre_force"] = jnp.min(tr.history["tyre_force"])
            out["peak_steer"] = jnp.max(jnp.abs(tr.history["steering_angle"]))
            return out

        return jax.vmap(one)(drivers)

    rows = [jax.device_get(run(jnp.asarray(speed, dtype=float))) for speed in speeds]
    metrics = {key: np.stack([row[key] for row in rows]) for key in rows[0]}
    return settings, metrics


def main(argv=None) -> int:
    p = _common.parser(__doc__.splitlines()[0])
    p.add_argument("--soft", action="store_true", help="the soft setting (valve 3 open) instead of the handling one")
    p.add_argument("--speeds", type=_floats, default=None, help="m/s, comma-separated")
    p.add_argument("--preview-times", type=_floats, default=None, help="s, comma-separated")
    p.add_argument("--gains", type=_floats, default=None, help="comma-separated")
    p.add_argument("--lag-times", type=_floats, default=None, help="s, comma-separated")
    args = p.parse_args(argv)
    _common.check_outputs(args)
    speeds = args.speeds or ([12.5, 14.0] if args.quick else [12.5, 13.0, 13.5, 14.0, 15.0])
    previews = args.preview_times or ([0.7, 0.85] if args.quick else [0.6, 0.7, 0.85, 1.0])
    gains = args.gains or ([1.3] if args.quick else [1.0, 1.3, 1.6])
    lags = args.lag_times or [0.1]
    settings, m = scan(speeds, previews, gains, lags, soft=args.soft)
    rows = []
    for i, speed in enumerate(speeds):
        for j, (preview, gain, lag) in enumerate(settings):
            rows.append(
                (
                    f"{speed:.1f}",
                    f"{preview:.2f}",
                    f"{gain:.2f}",
                    f"{lag:.2f}",
                    int(m["cone_strikes"][i, j]),
                    f"{m['max_lane_violation'][i, j]:.3f}",
                    f"{m['max_path_deviation'][i, j]:.3f}",
                    f"{np.degrees(m['peak_roll_on_course'][i, j]):.1f}",
                    f"{m['min_tyre_force'][i, j]:.0f}",
                    f"{np.degrees(m['peak_steer'][i, j]):.1f}",
                )
            )
    header = ("V m/s", "T_p s", "G", "tau s", "cones", "lane m", "dev m", "roll deg", "min Fz N", "steer deg")
    clean = {}
    for j in range(len(settings)):
        passed = [speed for i, speed in enumerate(speeds) if int(m["cone_strikes"][i, j]) == 0]
        clean[j] = max(passed) if passed else None
    summary = {
        "setting": "soft (valve 3 open)" if args.soft else "handling (valve 3 closed)",
        "speeds": speeds,
        "drivers": [{"preview_time": p_, "gain": g, "lag_time": lag} for p_, g, lag in settings],
        "metrics": {key: value.tolist() for key, value in m.items()},
        "largest_clean_speed": [clean[j] for j in range(len(settings))],
    }
    if args.json is None:
        print(_common.table(rows, header))
        for j, (preview, gain, lag) in enumerate(settings):
            print(f"T_p {preview:.2f} s, G {gain:.2f}, tau {lag:.2f} s: largest clean speed {clean[j]} m/s")
    else:
        _common.write_json(args.json, summary)
    return 0


if __name__ == "__main__":
    raise SystemExit(_common.run(main))
