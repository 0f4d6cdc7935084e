"""Loading a TOML run configuration into library objects: `load_config(path) -> Run`.

A configuration describes one simulation in SI units, in the sections `[vehicle]`, `[strut]`, `[road]`,
`[manoeuvre]` (roll plane; full vehicle, driven) and `[solver]`, declared in `hpsjax.config.schema`.

Semantics: the run starts at static equilibrium at t = 0 with the gas at the ambient temperature (g = 9.81 m/s^2);
compression is the unsprung minus the sprung displacement at the strut, from static, positive in bump;
n_steps = round(duration / dt).

Every problem with the input is found here, before anything is compiled or written, and raised as `ConfigError`,
whose message is one line naming the section and key (`[strut] accumulator_volumes = -0.0001 m^3 is outside
...`).
"""

from __future__ import annotations

import dataclasses
import os
import re
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from hpsjax import road as road_module
from hpsjax._checks import check_positive
from hpsjax.config.errors import ConfigError, cut, literal, quote_key
from hpsjax.config.schema import (
    ROAD_KIND_OPTIONS,
    SECTIONS,
    VEHICLE_MODELS,
    Option,
    all_keys,
    apply_alternatives,
    check_keys,
    read_value,
    resolve,
    suggestion,
)
from hpsjax import full_vehicle
from hpsjax.full_vehicle import FullExcitation, FullVehicle
from hpsjax.gas import GasModel
from hpsjax.manoeuvre import DEFAULT_DLC_SPEED, double_lane_change, sample_lateral_acceleration
from hpsjax.simulation import Excitation, make_setup
from hpsjax.strut import Strut, check_static_position
from hpsjax.vehicle import QuarterCar, RollPlane


def _table(raw: dict, section: str) -> dict:
    """The table of `section`, its engineering inputs (`speed_kmh`, ...) converted to SI keys."""
    table = raw.get(section, {})
    if not isinstance(table, dict):
        raise ConfigError(f"{section} = {literal(table)}: expected a section [{section}]")
    return apply_alternatives(section, table)


def _checked(section: str, check: Callable[[], Any]) -> Any:
    """Run a library constructor or validator; its ValueError (TypeError) names the key, so prefix the section."""
    try:
        return check()
    except (ValueError, TypeError) as error:
        raise ConfigError(f"[{section}] {error}") from None


# ---------------------------------------------------------------------------------------------------------
# The resolved run


@dataclasses.dataclass(frozen=True)
class Run:
    """A configuration resolved into library objects, ready for `simulate`.

    resolved: the echo of the configuration, every applicable key with its value (defaults filled in).
    """

    vehicle: QuarterCar | RollPlane | FullVehicle
    strut: Strut
    excitation: Excitation | FullExcitation
    dt: float  # s
    n_steps: int
    resolved: dict
    path: Path
    course: Any = None  # the cone course of a driven full vehicle (hpsjax.manoeuvre.Course), else None


def _offending_line(text: str, test: Callable[[str], bool]) -> str:
    """`[section] key` of the first `key = value` line whose value passes `test` ("" when none does)."""
    section = None
    for line in text.splitlines():
        header = re.match(r"\s*\[+\s*([^\]]*?)\s*\]", line)
        if header and "=" not in line.split("]", 1)[0]:
            section = header.group(1)
            continue
        key, sep, value = line.partition("=")
        if sep and test(value.strip()):
            where = f"[{cut(section)}] " if section else ""
            return f"{where}{cut(key.strip())}"
    return ""


def _read_toml(path: Path) -> dict:
    name = cut(repr(str(path)))
    try:
        with open(path, "rb") as handle:
            data = handle.read()
        return tomllib.loads(data.decode("utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"config file {name}: not found") from None
    except IsADirectoryError:
        raise ConfigError(f"config file {name}: is a directory") from None
    except OSError as error:
        raise ConfigError(f"config file {name}: cannot be read ({error.strerror})") from None
    except UnicodeDecodeError as error:
        raise ConfigError(
            f"config file {name}: not UTF-8 text (byte {data[error.start]:#04x} at offset {error.start})"
        ) from None
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(f"config file {name}: invalid TOML: {cut(str(error))}") from None
    except RecursionError:
        where = _offending_line(data.decode("utf-8"), lambda value: value.startswith("[" * 20))
        raise ConfigError(
            f"config file {name}: {where or 'a value'} = [[[...: arrays nested too deeply (a value is a number, "
            "a string or a list of them)"
        ) from None
    except ValueError as error:
        if "integer string conversion" not in str(error) and "null" not in str(error):
            raise
        if "null" in str(error):
            raise ConfigError(f"config file {name}: a file name cannot contain a NUL character") from None
        where = _offending_line(data.decode("utf-8"), lambda value: bool(re.match(r"[+-]?[0-9_]{4000}", value)))
        option = _option_at(where)
        if option is not None and option.range_text():
            unit = "" if option.unit == "-" else f" {option.unit}"
            raise ConfigError(
                f"{where} = <integer of more than 4000 digits>{unit} is outside the allowed range "
                f"{option.range_text()}{unit}"
            ) from None
        raise ConfigError(
            f"config file {name}: {where or 'a value'} = <integer of more than 4000 digits> is outside the "
            "allowed range of every key"
        ) from None


def _option_at(where: str) -> Option | None:
    """The schema option of `[section] key` (None when unknown)."""
    match = re.fullmatch(r"\[(\w+)\] (\w+)", where)
    if match is None:
        return None
    section, key = match.groups()
    options = list(SECTIONS.get(section, ()))
    if section == "road":
        options += [o for opts in ROAD_KIND_OPTIONS.values() for o in opts]
    return next((o for o in options if o.key == key), None)


def _check_sections(raw: dict) -> None:
    for name, value in raw.items():
        if name in SECTIONS or (name == "strut_rear" and isinstance(value, dict)):
            continue
        if not isinstance(value, dict):
            homes = [s for s in SECTIONS if name in all_keys(s)]
            hint = f"; it belongs in [{homes[0]}]" if homes else ""
            raise ConfigError(f"top-level key {quote_key(name)} = {literal(value)}: keys go in a section{hint}")
        raise ConfigError(f"unknown section [{cut(name)}]{suggestion(name, SECTIONS)}")


def _vehicle(raw: dict) -> tuple[QuarterCar | RollPlane | FullVehicle, dict]:
    table = _table(raw, "vehicle")
    options = {o.key: o for o in SECTIONS["vehicle"]}
    model = resolve("vehicle", table, (options["model"],))["model"]
    # a key may be declared once per model (a full vehicle's track_width is a number or a pair)
    applicable = {o.key: o for o in SECTIONS["vehicle"] if not o.models or model in o.models}
    check_keys(
        "vehicle",
        table,
        applicable,
        lambda key: f"applies only to model = {options[key].models[0]!r}" if key in options else None,
    )
    values = resolve("vehicle", table, tuple(applicable.values()))
    cls = VEHICLE_MODELS[model]
    vehicle = cls(**{k: v for k, v in values.items() if k not in ("model", "speed")})
    _checked("vehicle", vehicle.validate)
    return vehicle, values


def _strut(raw: dict, section: str = "strut") -> tuple[Strut, dict]:
    table = _table(raw, "strut")
    options = {o.key: o for o in SECTIONS["strut"]}
    check_keys("strut", table, options, lambda key: None)
    if section == "strut_rear":
        # [strut_rear] overrides any of [strut]'s keys for the rear axle of a full vehicle
        rear = _table(raw, "strut_rear")
        check_keys("strut_rear", rear, options, lambda key: None)
        for key, value in rear.items():
            read_value("strut_rear", options[key], value)
        table = table | rear
    values = resolve(section, table, tuple(options.values()))
    gas_keys = ("thermal_time_constant", "ambient_temperature", "polytropic_exponent")
    gas = _checked(section, lambda: GasModel(name=values["gas_model"], **{k: values[k] for k in gas_keys}))
    strut_values = {k: v for k, v in values.items() if k not in gas_keys and k != "gas_model"}
    strut = Strut(gas=gas, **strut_values)
    _checked(section, strut.validate)
    return strut, values


# jitted so that the static solve (a Newton iteration on the gas EOS) compiles once per model, not per run
_static_setup = jax.jit(make_setup)

# Upper end of the gas models' validated envelope (0.05-80 MPa, 200-500 K: the BWR fit against the Span et al.
# 2000 reference equation, docs/validation/gas-models.md); a static state beyond it is refused, a run that
# leaves it is warned about (`hpsjax.config.runner`).
STATIC_PRESSURE_MAX = 80e6  # Pa


def _check_charge(vehicle, vehicle_values: dict, strut: Strut, strut_values: dict) -> dict:
    """The static state at the actual load, and the checks that it can exist.

    The static gas pressure must lie in the gas model's validated envelope, the static position inside the
    stroke (`hpsjax.strut.check_static_position`), and the gas must not be used up within the stroke: from the
    static position the stroke to the bump stop is bump_travel - static_offset; the gas that takes it is
    accumulator 1 alone with valve 3 closed, both accumulators otherwise (a partly open valve 3 equalises the
    pressures in a quasi-static compression).
    """
    load = f"[vehicle] sprung_mass = {vehicle_values['sprung_mass']!r} kg"
    if vehicle_values.get("nominal_sprung_mass") is not None:
        load += f" (nominal_sprung_mass = {vehicle_values['nominal_sprung_mass']!r} kg)"
    pressure = float(np.max(np.asarray(vehicle.strut_load(vehicle.sprung_mass)))) / strut.piston_area
    nominal = vehicle.sprung_mass if vehicle.nominal_sprung_mass is None else vehicle.nominal_sprung_mass
    pressure = max(pressure, float(np.max(np.asarray(vehicle.strut_load(nominal)))) / strut.piston_area)
    if not pressure + strut.atmospheric_pressure <= STATIC_PRESSURE_MAX:
        raise ConfigError(
            f"{load} on [strut] piston_area = {strut.piston_area!r} m^2 gives a static gas pressure of "
            f"{pressure:.4g} Pa, above the {STATIC_PRESSURE_MAX:.3g} Pa to which the gas models are validated: "
            "lower the load or enlarge the piston"
        )
    setup = _checked("strut", lambda: _static_setup(vehicle, strut))
    pressure = np.asarray(setup.charge.static_pressure, dtype=float)
    volumes = np.asarray(setup.charge.static_volumes, dtype=float)
    offset = np.asarray(setup.charge.static_offset, dtype=float)
    if isinstance(vehicle, FullVehicle):
        # each corner with its axle's strut
        for axle in full_vehicle.axle_setups(setup):
            try:
                check_static_position(axle.strut, axle.charge, axle.vehicle.strut_load(axle.vehicle.sprung_mass))
            except ValueError as error:
                raise ConfigError(f"{load}: {error}") from None
        corner = setup.corner_strut
        area = np.asarray(corner.piston_area, dtype=float)
        stroke = area * np.maximum(np.asarray(corner.bump_travel, dtype=float) - offset, 0.0)
        closed = (np.asarray(corner.valve3_open, dtype=float) == 0.0) | np.asarray(
            [axle.strut.single_accumulator for axle in full_vehicle.axle_setups(setup) for _ in range(2)]
        )
        available = np.where(closed, volumes[:, 0], np.sum(volumes, axis=-1))
        if np.any(available <= stroke):
            i = int(np.argmin(available - stroke))
            section = "strut" if i < 2 else ("strut_rear" if vehicle.strut_rear is not None else "strut")
            raise ConfigError(
                f"[{section}] accumulator_volumes: at the {full_vehicle.CORNERS[i]} corner the gas holds "
                f"{available[i]:.4g} m^3 at the static load, not more than the volume {stroke[i]:.4g} m^3 swept "
                f"by the piston over the stroke to the bump stop: the gas would be used up before the bump stop"
            )
        return {
            "gas_pressure": pressure.tolist(),
            "gas_volumes": volumes.tolist(),
            "tyre_force": np.asarray(setup.static_tyre_force, dtype=float).tolist(),
        }
    if not (np.all(np.isfinite(volumes)) and np.all(volumes > 0)):
        raise ConfigError(
            f"[strut] piston_area = {strut.piston_area!r} m^2: the static load gives a gas pressure of "
            f"{float(np.max(pressure)):.4g} Pa at which the gas state cannot be found"
        )
    try:
        check_static_position(strut, setup.charge, vehicle.strut_load(vehicle.sprung_mass))
    except ValueError as error:
        raise ConfigError(f"{load}: {error}") from None
    stroke = strut.piston_area * np.maximum(strut.bump_travel - offset, 0.0)
    closed = strut.valve3_open == 0.0 or strut.single_accumulator
    available = volumes[:, 0] if closed else np.sum(volumes, axis=-1)
    if np.any(available <= stroke):
        i = int(np.argmin(available - stroke))
        alone = "accumulators = 1" if strut.single_accumulator else "valve3_open = false"
        what = f"with {alone} accumulator 1 alone holds" if closed else "the two accumulators together hold"
        raise ConfigError(
            f"[strut] accumulator_volumes = {literal(list(strut_values['accumulator_volumes']))}: {what} "
            f"{available[i]:.4g} m^3 of gas at the static load, not more than the volume "
            f"{stroke[i]:.4g} m^3 swept by the piston over the stroke to the bump stop (piston_area × "
            f"bump_travel): the gas would be used up before the bump stop"
        )
    return {
        "gas_pressure": float(np.max(pressure)),
        "gas_volumes": volumes.tolist(),
        "tyre_force": np.asarray(setup.static_tyre_force, dtype=float).tolist(),
    }


def _speed_and_duration(road_table: dict, kind: str, manoeuvre_table: dict | None, vehicle_speed=None):
    """The one forward speed (from [road], [manoeuvre] or, for the full vehicle, [vehicle]) and the duration."""
    options = {o.key: o for o in SECTIONS["road"]}
    mopts = {o.key: o for o in SECTIONS["manoeuvre"]}
    road_speed = read_value("road", options["speed"], road_table["speed"]) if "speed" in road_table else None
    man_speed = None
    if manoeuvre_table is not None and "speed" in manoeuvre_table:
        man_speed = read_value("manoeuvre", mopts["speed"], manoeuvre_table["speed"])
    if road_speed is not None:
        _checked("road", lambda: check_positive("speed", road_speed, "m/s"))
    if man_speed is not None:
        _checked("manoeuvre", lambda: check_positive("speed", man_speed, "m/s"))
    if road_speed is not None and man_speed is not None and road_speed != man_speed:
        raise ConfigError(
            f"[manoeuvre] speed = {man_speed!r} m/s differs from [road] speed = {road_speed!r} "
            "m/s: the vehicle has one speed (give it once)"
        )
    speed = road_speed if road_speed is not None else man_speed
    if vehicle_speed is not None:
        _checked("vehicle", lambda: check_positive("speed", vehicle_speed, "m/s"))
        if speed is not None and speed != vehicle_speed:
            where = "[road]" if road_speed is not None else "[manoeuvre]"
            raise ConfigError(
                f"[vehicle] speed = {vehicle_speed!r} m/s differs from {where} speed = {speed!r} m/s: the vehicle "
                "has one speed (give it once)"
            )
        speed = vehicle_speed
    if speed is None:
        if manoeuvre_table is not None:
            speed = DEFAULT_DLC_SPEED
        elif kind != "flat":
            raise ConfigError(f"[road] speed: missing required key ({options['speed'].meaning}, in m/s)")
    duration = None
    if "duration" in road_table:
        duration = read_value("road", options["duration"], road_table["duration"])
        _checked("road", lambda: check_positive("duration", duration, "s"))
    elif manoeuvre_table is None:
        raise ConfigError(f"[road] duration: missing required key ({options['duration'].meaning}, in s)")
    return speed, duration


def _road_options(kind: str, model: str) -> dict[str, Option]:
    common = {o.key: o for o in SECTIONS["road"] if not o.models or model in o.models}
    return common | {o.key: o for o in ROAD_KIND_OPTIONS[kind]}


def _road_context(kind: str, model: str) -> Callable[[str], str | None]:
    def context(key: str) -> str | None:
        if key == "tracks" and model not in ("roll-plane", "full-vehicle"):
            return "applies only to [vehicle] model = 'roll-plane' or 'full-vehicle'"
        if key in all_keys("road"):
            takes = ", ".join(o.key for o in ROAD_KIND_OPTIONS[kind]) or "no parameters"
            return f"is not a parameter of kind = {kind!r} (it takes {takes})"
        return None

    return context


def _step_count(duration: float, dt: float, max_steps: int) -> int:
    """n_steps = round(duration / dt), refused when < 1 or above `[solver] max_steps` (before any allocation)."""
    steps = duration / dt  # a float, inf for duration = 1e308 and dt = 1e-300: compared before rounding
    if not steps < max_steps + 0.5:
        raise ConfigError(
            f"[road] duration = {duration!r} s at [solver] dt = {dt!r} s is {steps:.3g} steps, more than "
            f"[solver] max_steps = {max_steps}: shorten the duration, raise dt, or raise max_steps deliberately"
        )
    if round(steps) < 1:  # round() halves to even: 0.5 steps is 0
        raise ConfigError(
            f"[road] duration = {duration!r} s at [solver] dt = {dt!r} s rounds to 0 steps (n_steps = "
            f"round(duration/dt)): the allowed range is duration > dt/2 = {dt / 2!r} s"
        )
    return round(steps)


# Bytes a run holds per step and per road sample, for `_check_memory`. Trajectory.history has at most
# 4 + 8 B + 18 W floats per step (B body coordinates, W struts): measured 24 for the quarter car (B = 1, W = 1),
# 44 for the roll plane (2, 2) and 100 for the full vehicle (3, 4, with its lateral outputs), so the bound is exact
# for the full vehicle and 25 % high for the others. It is held up to three times (the scan's output, the host copy,
# the metrics' temporaries); the excitation has 2 W + 1 inputs at two half steps per step, held up to four times
# (the half-step arrays and the three slices the scan reads); a random road holds about 16 floats per sample while
# it is synthesised (distances, phases, spectrum, FFT buffers).
_HISTORY_COPIES = 3
_INPUT_COPIES = 4
_ROAD_FLOATS_PER_SAMPLE = 16


def history_floats_per_step(vehicle) -> int:
    """An upper bound of the floats `simulate` keeps per step in `Trajectory.history` for `vehicle`."""
    w = vehicle.n_struts
    b = int(np.shape(vehicle.body_mass())[0])
    return 4 + 8 * b + 18 * w


def estimate_memory(vehicle, n_steps: int, road_samples: float = 0.0) -> float:
    """Estimated peak memory of a run, bytes (8-byte floats), before anything is allocated."""
    inputs = 2 * (2 * vehicle.n_struts + 1)
    per_step = 8 * (_HISTORY_COPIES * history_floats_per_step(vehicle) + _INPUT_COPIES * inputs)
    return per_step * float(n_steps) + 8 * _ROAD_FLOATS_PER_SAMPLE * float(road_samples)


def _check_memory(vehicle, n_steps: int, road_samples: float, max_memory: float) -> None:
    needed = estimate_memory(vehicle, n_steps, road_samples)
    if needed > max_memory:
        road = f" and {road_samples:.3g} road samples" if road_samples else ""
        raise ConfigError(
            f"[solver] max_memory = {max_memory:.4g} bytes: the run needs about {needed:.3g} bytes "
            f"({needed / 2**30:.3g} GiB for {n_steps} steps{road}); shorten [road] duration or length, raise "
            "[solver] dt or [road] spacing, or raise max_memory deliberately"
        )


def _profile_points(kind: str, values: dict, travelled: float, model: str) -> float:
    """Fill in the default length of a random road; the number of samples it will have (0 for other kinds)."""
    if kind not in ("iso8608", "belgian-paving"):
        if kind in ("bump", "sine", "step") and values["start"] >= travelled:
            raise ConfigError(
                f"[road] start = {values['start']!r} m is not less than the distance travelled, "
                f"speed × duration = {travelled:g} m: the vehicle never reaches the {kind}"
            )
        return 0.0
    if values["length"] is None:
        values["length"] = travelled + 1.0
    elif values["length"] < travelled:
        raise ConfigError(
            f"[road] length = {values['length']!r} m is shorter than the distance travelled, "
            f"speed × duration = {travelled:g} m"
        )
    tracks = 2 if ((kind == "iso8608" and model == "roll-plane") or model == "full-vehicle") else 1
    return tracks * (values["length"] / values["spacing"] + 1.0)


def _csv_profile(given: str, base: Path, two_track: bool = False):
    """The profile of a CSV road file (with `two_track`, the (left, right) profiles of a file with columns distance,
    left height, right height); every failure is one line naming `[road] path` and the file."""
    where = f"[road] path = {literal(given)}"
    try:
        file = (base / given).resolve()
        data = file.read_bytes()
    except OSError as error:
        raise ConfigError(f"{where}: cannot read the file ({error.strerror})") from None
    except ValueError as error:  # e.g. a NUL character
        raise ConfigError(f"{where}: not a file name ({error})") from None
    if b"\0" in data:
        raise ConfigError(f"{where}: the file is binary, not CSV text (columns distance m, height m)")
    try:
        data.decode("utf-8")
    except UnicodeDecodeError as error:
        raise ConfigError(
            f"{where}: the file is not UTF-8 text (byte {data[error.start]:#04x} at offset {error.start}); "
            "save it as UTF-8 CSV"
        ) from None
    try:
        return str(file), (road_module.csv_two_track if two_track else road_module.csv_profile)(file)
    except OSError as error:
        raise ConfigError(f"{where}: cannot read the file ({error.strerror})") from None
    except ValueError as error:
        raise ConfigError(f"{where}: {error}") from None


def _profile(kind: str, values: dict, vehicle, base: Path):
    """The road profile(s): one per wheel track, (left, right) for the roll plane."""
    params = {o.key: values[o.key] for o in ROAD_KIND_OPTIONS[kind]}
    if kind == "iso8608" and params["n_max"] is None:
        del params["n_max"]
    if kind == "csv":
        two_track = isinstance(vehicle, FullVehicle) and _csv_columns((base / params["path"]).resolve()) == 3
        values["path"], profile = _csv_profile(params["path"], base, two_track)
        return profile
    if kind == "iso8608" and isinstance(vehicle, (RollPlane, FullVehicle)):
        width = vehicle.track_width if isinstance(vehicle, RollPlane) else float(np.ravel(vehicle.track_width)[0])
        return _checked(
            "road",
            lambda: road_module.two_track_iso8608(params.pop("road_class"), params.pop("length"), width, **params),
        )
    if kind == "belgian-paving" and isinstance(vehicle, FullVehicle):
        width = float(np.ravel(vehicle.track_width)[0])
        return _checked("road", lambda: road_module.two_track_belgian_paving(params.pop("length"), width, **params))
    return _checked("road", lambda: road_module.make_road(kind, **params))


def _csv_columns(file: Path) -> int:
    """Number of comma-separated columns on the first data line of a CSV file (0 if it cannot be read)."""
    try:
        with open(file, encoding="utf-8") as handle:
            for raw in handle:
                text = raw.split("#", 1)[0].strip()
                if text:
                    fields = text.split(",")
                    try:
                        [float(f) for f in fields]
                    except ValueError:
                        continue  # header line
                    return len(fields)
    except (OSError, UnicodeDecodeError):
        return 0
    return 0


#: [manoeuvre] keys of the roll plane's prescribed lateral acceleration (not for the driven full vehicle).
_ROLL_PLANE_MANOEUVRE_KEYS = ("response_frequency", "response_damping")


def load_config(path: str | os.PathLike[str], *, strut: dict | None = None) -> Run:
    """Read and validate a configuration file; raise `ConfigError` (one line, naming the key) if it is wrong.

    `strut`, a `[strut]` table (e.g. of a design JSON, `hpsjax.design.read_design_strut`), replaces the file's."""
    path = Path(path)
    raw = _read_toml(path)
    if strut is not None:
        raw["strut"] = dict(strut)
    _check_sections(raw)
    vehicle, vehicle_values = _vehicle(raw)
    model = vehicle_values["model"]
    full = model == "full-vehicle"
    strut, strut_values = _strut(raw)
    if "strut_rear" in raw:
        if not full:
            raise ConfigError("[strut_rear] section applies only to [vehicle] model = 'full-vehicle'")
        rear, rear_values = _strut(raw, "strut_rear")
        _checked("strut_rear", lambda: full_vehicle.check_axle_struts(strut, rear))
        vehicle = vehicle.replace(strut_rear=rear)

    solver_table = _table(raw, "solver")
    solver_options = {o.key: o for o in SECTIONS["solver"]}
    check_keys("solver", solver_table, solver_options, lambda key: None)
    solver_values = resolve("solver", solver_table, tuple(solver_options.values()))
    dt = solver_values["dt"]
    _checked("solver", lambda: check_positive("dt", dt, "s"))

    manoeuvre_table = raw.get("manoeuvre")
    if manoeuvre_table is not None:
        manoeuvre_table = _table(raw, "manoeuvre")
        if model not in ("roll-plane", "full-vehicle"):
            raise ConfigError(
                "[manoeuvre] section applies only to [vehicle] model = 'roll-plane' (the quarter car has no roll)"
            )
        mopts = {o.key: o for o in SECTIONS["manoeuvre"]}
        if full:  # the driver steers: no prescribed lateral-acceleration filter
            mopts = {k: o for k, o in mopts.items() if k not in _ROLL_PLANE_MANOEUVRE_KEYS}
        check_keys(
            "manoeuvre",
            manoeuvre_table,
            mopts,
            lambda key: (
                "applies only to [vehicle] model = 'roll-plane' (the full vehicle is steered by the driver)"
                if key in _ROLL_PLANE_MANOEUVRE_KEYS
                else None
            ),
        )
        manoeuvre_values = resolve("manoeuvre", manoeuvre_table, tuple(mopts.values()))

    road_table = _table(raw, "road")
    kind = resolve("road", road_table, (next(o for o in SECTIONS["road"] if o.key == "kind"),))["kind"]
    road_options = _road_options(kind, model)
    check_keys("road", road_table, road_options, _road_context(kind, model))
    if full and vehicle_values["speed"] is None and "speed" not in road_table and manoeuvre_table is None:
        raise ConfigError(
            "[vehicle] speed: missing required key (forward speed of the full vehicle, where "
            "neither [road] nor [manoeuvre] gives it, in m/s)"
        )
    speed, duration = _speed_and_duration(
        road_table, kind, manoeuvre_table, vehicle_values.get("speed") if full else None
    )
    fixed = {"kind": kind, "speed": speed, "duration": duration}
    road_values = fixed | resolve("road", road_table, tuple(o for k, o in road_options.items() if k not in fixed))

    lateral = None
    course = None
    if manoeuvre_table is not None and full:
        from hpsjax.manoeuvre import double_lane_change_course

        manoeuvre_values["speed"] = speed
        course = _checked(
            "manoeuvre",
            lambda: double_lane_change_course(
                manoeuvre_values["vehicle_width"], lateral_offset=manoeuvre_values["lateral_offset"]
            ),
        )
        if duration is None:
            duration = manoeuvre_values["start_time"] + course.course_length / speed + manoeuvre_values["settle_time"]
            road_values["duration"] = duration
    elif manoeuvre_table is not None:
        manoeuvre_values["speed"] = speed
        arguments = {k: v for k, v in manoeuvre_values.items() if k != "kind"}
        manoeuvre = _checked("manoeuvre", lambda: double_lane_change(**arguments))
        if duration is None:
            duration = manoeuvre.duration
            road_values["duration"] = duration
    n_steps = _step_count(duration, dt, solver_values["max_steps"])
    if (
        kind in ("iso8608",) + (("belgian-paving",) if full else ())
        and model != "quarter-car"
        and road_values["tracks"] != "both"
    ):
        raise ConfigError(
            f"[road] tracks = {literal(road_values['tracks'])}: kind = 'iso8608' always "
            "gives two correlated tracks (omit tracks)"
        )
    travelled = (speed or 0.0) * n_steps * dt
    points = _profile_points(kind, road_values, travelled, model)
    _check_memory(vehicle, n_steps, points, solver_values["max_memory"])
    if manoeuvre_table is not None and not full:
        lateral = sample_lateral_acceleration(manoeuvre, dt, n_steps)
    static = _check_charge(vehicle, vehicle_values, strut, strut_values)
    profile = _profile(kind, road_values, vehicle, path.parent)
    profiles = profile if isinstance(profile, tuple) else (profile, profile)
    if full:
        if kind in ("bump", "sine", "step", "csv") and not isinstance(profile, tuple):
            tracks = road_values["tracks"]
            profiles = tuple(profile if tracks in ("both", side) else road_module.Flat() for side in ("left", "right"))
        driven = {}
        if course is not None:
            # the preview driver (defaults of hpsjax.driver.PreviewDriver) follows the course's centre line; the
            # run starts start_time before the entry, on the centre line of the first lane
            from hpsjax.driver import PreviewDriver

            driven = {
                "driver": PreviewDriver(),
                "path": course.path,
                "start": (-speed * manoeuvre_values["start_time"], 0.0, 0.0),
            }
        excitation = full_vehicle.road_excitation(vehicle, dt, n_steps, speed, *profiles, **driven)
    else:
        width = vehicle.n_struts
        heights, rates = [], []
        for track, track_profile in zip(("left", "right")[:width], profiles, strict=False):
            if width == 2 and road_values["tracks"] not in ("both", track):
                track_profile = road_module.Flat()
            height, rate = road_module.sample_road(track_profile, speed or 1.0, dt, n_steps)
            heights.append(height)
            rates.append(rate)
        if lateral is None:
            lateral = jnp.zeros(2 * n_steps + 1)
        excitation = Excitation(jnp.stack(heights), jnp.stack(rates), lateral)

    resolved = {"vehicle": vehicle_values, "strut": _plain(strut_values)}
    if full and vehicle.strut_rear is not None:
        resolved["strut_rear"] = _plain(rear_values)
    resolved["road"] = road_values
    if manoeuvre_table is not None:
        resolved["manoeuvre"] = manoeuvre_values
    resolved["solver"] = solver_values
    resolved = _plain(resolved)
    resolved["static"] = static
    return Run(
        vehicle=vehicle,
        strut=strut,
        excitation=excitation,
        dt=dt,
        n_steps=n_steps,
        resolved=resolved,
        path=path,
        course=course,
    )


def _plain(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (tuple, list)):
        return [_plain(v) for v in value]
    return value


__all__ = ["Run", "load_config"]
