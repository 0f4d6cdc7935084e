"""Running a loaded configuration and writing its outputs: `run(spec)`, `run_config(path, json_path, plot_path)`.

A simulation that diverges, produces a non-finite value or uses up a gas volume raises `SimulationError` (a
`ConfigError`: the input asked for it). The JSON and the figure of one run are written atomically and together
(`hpsjax._files.write_together`): both are replaced, or neither, and a failed run leaves no file behind.

The library never changes JAX's global configuration; callers of `run_config` choose float64 first (the `hpsjax`
command does).
"""

from __future__ import annotations

import json
import math
import os
import warnings
from pathlib import Path

import numpy as np

import hpsjax
from hpsjax._files import existing_folder, write_together
from hpsjax.config.errors import ConfigError, SimulationError, cut
from hpsjax.config.load import Run, load_config
from hpsjax import full_vehicle
from hpsjax.full_vehicle import FullVehicle
from hpsjax.simulation import METRIC_UNITS, SimulationWarning, Trajectory, first_fault, simulate, summary_metrics


def check_trajectory(trajectory: Trajectory, dt: float) -> None:
    """Raise `SimulationError` at the first step with a non-finite output or a gas volume <= 0 (`first_fault`)."""
    fault = first_fault(trajectory)
    if fault is None:
        return
    index, what = fault
    if _diverged(trajectory, index):
        advice = (
            f"numerical divergence: the response oscillates from one time step to the next before it "
            f"fails (reduce [solver] dt = {dt!r} s)"
        )
    elif "gas volume" in what:
        advice = "the charge is used up (increase [strut] accumulator_volumes or open valve 3)"
    else:
        advice = f"numerical divergence (try a smaller [solver] dt than {dt!r} s or a milder input)"
    raise SimulationError(f"simulation failed: {what} at t = {index * dt:.4g} s: {advice}")


def _diverged(trajectory: Trajectory, index: int, window: int = 20) -> bool:
    """Whether the compression before step `index` shows RK4's instability rather than a physical event.

    An unstable RK4 mode grows while it alternates in sign from step to step, so the second difference of the
    signal is of the order of the signal's own step-to-step change (ratio near 2-4); a resolved physical motion,
    however violent, changes smoothly at the time-step scale (ratio of order omega dt << 1).
    """
    compression = np.asarray(trajectory.history["compression"], dtype=float)
    segment = compression.reshape(-1, compression.shape[-1])[:, max(index - window, 0) : index]
    segment = segment[:, np.all(np.isfinite(segment), axis=0)]
    if segment.shape[-1] < 4:
        return False
    first = np.abs(np.diff(segment, axis=-1)).max()
    second = np.abs(np.diff(segment, n=2, axis=-1)).max()
    return bool(first > 0 and second > 0.5 * first)


def run_warnings(spec: Run, metrics: dict[str, float], trajectory: Trajectory) -> list[str]:
    """Every warning of a run, those of the Python API (`hpsjax.design.trajectory_warnings`): leaving the models'
    validated envelope, tyre lift-off and end-stop contact per wheel and strut (how long, how often, the minimum
    tyre force and the peak stop force), oil cavitation."""
    from hpsjax.design import trajectory_warnings

    return trajectory_warnings(trajectory, spec.dt, spec.vehicle)


def run(spec: Run) -> tuple[Trajectory, dict[str, float]]:
    """Simulate a resolved configuration and return the trajectory and its metrics as plain floats."""
    try:
        with warnings.catch_warnings():  # a fault is this module's SimulationError (one line), not a warning too
            warnings.simplefilter("ignore", SimulationWarning)
            trajectory = simulate(spec.vehicle, spec.strut, spec.excitation, spec.dt)
    except ValueError as error:  # the simulator's own checks (time step against the fast modes, ...)
        text = str(error)
        raise ConfigError(f"[solver] {text}" if text.startswith("dt =") else f"simulate: {text}") from None
    check_trajectory(trajectory, spec.dt)
    summary = full_vehicle.summary_metrics if isinstance(spec.vehicle, FullVehicle) else summary_metrics
    metrics = {name: float(value) for name, value in summary(trajectory, spec.dt).items()}
    if spec.course is not None:  # the driven full vehicle: cone strikes, path deviation, roll on the course
        metrics |= {
            name: float(value)
            for name, value in full_vehicle.course_metrics(
                trajectory, spec.course, vehicle_length=full_vehicle.DEFENDER_LENGTH
            ).items()
        }
    bad = [name for name, value in metrics.items() if not math.isfinite(value)]
    if bad:
        raise SimulationError(f"simulation failed: metric {bad[0]} is not finite")
    if metrics["min_gas_volume"] <= 0.0:
        raise SimulationError(f"simulation failed: min_gas_volume = {metrics['min_gas_volume']:.3g} m^3 <= 0")
    return trajectory, metrics


def _checked_path(where: str, text: str) -> Path:
    """`text` as a `Path`, refused with a NUL character or a name longer than the system allows."""
    if "\0" in text:
        raise ConfigError(f"{where}: a file name cannot contain a NUL character")
    target = Path(text)
    try:
        max_name = os.pathconf(existing_folder(target), "PC_NAME_MAX")
    except (OSError, ValueError):
        max_name = 255
    too_long = next((part for part in target.parts if len(os.fsencode(part)) > max_name), None)
    if too_long is not None:
        raise ConfigError(f"{where}: a file or folder name is longer than the system's {max_name} bytes")
    return target


def _check_folder_above(where: str, target: Path) -> None:
    folder = existing_folder(target)
    if not folder.is_dir():
        raise ConfigError(f"{where}: {cut(repr(str(folder)))} is not a folder")
    if not os.access(folder, os.W_OK | os.X_OK):  # found now, not after the run
        raise ConfigError(f"{where}: the folder {cut(repr(str(folder)))} is not writable (permission denied)")


def output_target(option: str, path: str | os.PathLike[str]) -> Path:
    """Check an output path before the run; return it as a `Path`. Missing folders are created when written.

    Refused: a NUL character, a name longer than the system allows, a directory, a folder that is a file.
    """
    text = os.fspath(path)
    where = f"{option} {cut(repr(text))}"
    target = _checked_path(where, text)
    if target.is_dir():
        raise ConfigError(f"{where}: is a directory")
    _check_folder_above(where, target)
    return target


def output_folder(option: str, path: str | os.PathLike[str]) -> Path:
    """Check an output folder before the run (it and the folders above it are created when written); return it.

    Refused: a NUL character, a name longer than the system allows, a file where the folder or one above it
    should be.
    """
    text = os.fspath(path)
    where = f"{option} {cut(repr(text))}"
    target = _checked_path(where, text)
    if target.exists() and not target.is_dir():
        raise ConfigError(f"{where}: exists and is not a folder")
    _check_folder_above(where, target / "figure.png")
    return target


def same_file(a: Path, b: Path) -> bool:
    """Whether two output paths name the same file (equal paths, or links to one existing file)."""
    return os.path.abspath(a) == os.path.abspath(b) or (a.exists() and b.exists() and os.path.samefile(a, b))


def check_not_inputs(outputs: dict[str, Path | None], inputs: dict[str, str | os.PathLike[str] | None]) -> None:
    """Refuse an output path that names an input file of the run (the output would overwrite it), before the run.

    outputs: option -> checked output path (None: not given); inputs: what the file is -> its path (None: none)."""
    for option, target in outputs.items():
        if target is None:
            continue
        for what, source in inputs.items():
            try:
                same = source is not None and same_file(target, Path(source))
            except (OSError, ValueError):  # an input path that cannot exist (a NUL, too long a name) is named later
                same = False
            if same:
                raise ConfigError(
                    f"{option} {cut(repr(str(target)))}: is the {what}, an input of the run, which the output "
                    "would overwrite: give another file"
                )


def road_file(spec: Run) -> str | None:
    """The road profile file (CSV) a resolved configuration reads, None for the other road kinds."""
    road = spec.resolved.get("road", {})
    return road.get("path") if road.get("kind") == "csv" else None


# the units of every metric a run reports (the full vehicle adds its own)
_UNITS = METRIC_UNITS | full_vehicle.METRIC_UNITS


def make_payload(
    spec: Run,
    metrics: dict[str, float],
    warnings: list[str] | tuple[str, ...] = (),
    trajectory: Trajectory | None = None,
) -> dict:
    """The JSON document of a run: metrics, their units, warnings, the resolved configuration, version, steps;
    for the full vehicle (given its `trajectory`) also `per_corner`, lists [FL, FR, RL, RR] of
    `hpsjax.full_vehicle.PER_CORNER_METRICS`."""
    payload = {
        "metrics": metrics,
        "units": {name: _UNITS.get(name, "-") for name in metrics} | {"dt": "s"},
        "warnings": list(warnings),
        "config": spec.resolved,
        "hpsjax_version": hpsjax.__version__,
        "n_steps": spec.n_steps,
        "dt": spec.dt,
    }
    if isinstance(spec.vehicle, FullVehicle) and trajectory is not None:
        payload["per_corner"] = {
            name: [float(v) for v in np.asarray(value)]
            for name, value in full_vehicle.per_corner_metrics(trajectory).items()
        }
    return payload


def metrics_table(metrics: dict[str, float]) -> str:
    """The metrics as an aligned text table with units (what `hpsjax simulate` prints without --json)."""
    width = max(len(name) for name in metrics)
    rows = [f"{'metric':<{width}}  {'value':>12}  unit", f"{'-' * width}  {'-' * 12}  ----"]
    rows += [f"{name:<{width}}  {value:>12.5g}  {_UNITS.get(name, '-')}" for name, value in metrics.items()]
    return "\n".join(rows)


def write_outputs(
    spec: Run,
    trajectory: Trajectory,
    payload: dict,
    *,
    json_path: Path | None = None,
    plot_path: Path | None = None,
) -> None:
    """Write the JSON and the figure of a run, atomically and together; `ConfigError` if they cannot be written."""
    from hpsjax.config.plot import write_plot

    def write_json(temporary: Path) -> None:
        with open(temporary, "w", encoding="utf-8") as handle:
            json.dump(payload, handle, indent=2, allow_nan=False)
            handle.write("\n")

    writers = {}
    if plot_path is not None:
        writers[plot_path] = lambda temporary: write_plot(spec, trajectory, temporary)
    if json_path is not None:
        writers[json_path] = write_json
    try:
        write_together(writers)
    except OSError as error:
        raise ConfigError(f"cannot write the output: {error}") from None


def run_config(
    path: str | os.PathLike[str],
    *,
    json_path: str | os.PathLike[str] | None = None,
    plot_path: str | os.PathLike[str] | None = None,
) -> dict:
    """Validate, simulate and (optionally) write the JSON summary and the PNG figure of a configuration.

    Returns:
        The JSON payload: `metrics` (plain floats; m, Pa, K, m/s^2, N, rad; maxima over the corners), for the
        full vehicle `per_corner` (lists [FL, FR, RL, RR] of `hpsjax.full_vehicle.PER_CORNER_METRICS`), `config`
        (the resolved configuration, with the static state under `static`), `hpsjax_version`, `n_steps`, `dt` (s).

    Raises:
        ConfigError: for an invalid configuration or output path (nothing is written);
        SimulationError: when the simulation diverged, produced a non-finite value or used up a gas volume.
    """
    json_target = None if json_path is None else output_target("--json", json_path)
    plot_target = None if plot_path is None else output_target("--plot", plot_path)
    if json_target is not None and plot_target is not None and same_file(json_target, plot_target):
        raise ConfigError(f"--json and --plot name the same file {str(json_target)!r}: give two files")
    outputs = {"--json": json_target, "--plot": plot_target}
    check_not_inputs(outputs, {"configuration file": path})
    spec = load_config(path)
    check_not_inputs(outputs, {"road profile file ([road] path)": road_file(spec)})
    trajectory, metrics = run(spec)
    payload = make_payload(spec, metrics, run_warnings(spec, metrics, trajectory), trajectory)
    write_outputs(spec, trajectory, payload, json_path=json_target, plot_path=plot_target)
    return payload


__all__ = [
    "METRIC_UNITS",
    "check_not_inputs",
    "check_trajectory",
    "make_payload",
    "metrics_table",
    "output_folder",
    "output_target",
    "road_file",
    "run",
    "run_config",
    "run_warnings",
    "same_file",
    "write_outputs",
]
