"""The `[design]` table of a run configuration: `hpsjax optimise CONFIG.toml --json OUT [--plot DIR]`.

The run's `[vehicle]`, `[strut]`, `[road]`, `[manoeuvre]` and `[solver]` tables (read by `load_config`, as for
`hpsjax simulate`) give the study's vehicle, base strut, excitation and time step; `[design]` (keys in
`hpsjax.config.schema.SECTIONS["design"]`) names the objective, the variables with their bounds, the constraints,
the optimiser's settings and the loads of a Monte Carlo at the optimum.
"""

from __future__ import annotations

import dataclasses
import os
import tomllib
from pathlib import Path

import numpy as np

from hpsjax.config.errors import ConfigError, cut, quote_key
from hpsjax.config.load import Run, _check_charge, load_config
from hpsjax.config.schema import SECTIONS, Option, check_keys, resolve
from hpsjax.design import Constraints, LoadDistribution, Study, Variable
from hpsjax.design.variables import parse_path


@dataclasses.dataclass(frozen=True)
class DesignRun:
    """A loaded design configuration: the run (`Run`), the `Study`, the resolved `[design]` values, the loads."""

    run: Run
    study: Study
    values: dict
    loads: LoadDistribution | None


def _field_option(path: str, model: str) -> tuple[str, Option] | None:
    """The configuration key (section, `Option`) whose value a design variable's path sets, None if it has none:
    `strut.accumulator_volumes[1]` -> [strut] accumulator_volumes, `strut.gas.thermal_time_constant` -> [strut]
    thermal_time_constant, `vehicle.tyre_stiffness` -> [vehicle] tyre_stiffness (of the vehicle's model)."""
    segments = parse_path(path)
    key = next(s for s in reversed(segments) if isinstance(s, str))
    section = "strut" if segments[0] == "strut" or "strut_rear" in segments else "vehicle"
    options = [o for o in SECTIONS[section] if o.key == key and (not o.models or model in o.models)]
    return (section, options[0]) if options else None


def _check_bounds(variables: tuple[Variable, ...], model: str) -> None:
    """Both bounds of every design variable inside the allowed range of the configuration key it sets (a box
    reaching 1e300 N/m or 1e-9 m^3 would run, fail and leave a non-finite optimum)."""
    for v in variables:
        found = _field_option(v.path, model)
        if found is None or not found[1].range_text():
            continue
        section, option = found
        unit = "" if option.unit == "-" else f" {option.unit}"
        for name, bound in (("lower", v.lower), ("upper", v.upper)):
            if not option.inside(bound):
                raise ConfigError(
                    f"[design] variables.{quote_key(v.path)} = [{v.lower!r}, {v.upper!r}]: the {name} bound "
                    f"{bound!r}{unit} is outside the allowed range of [{section}] {option.key}, "
                    f"{option.range_text()}{unit}"
                )


def _check_start(study: Study, spec: Run) -> None:
    """The start design (the centre of the box) must have the static state `load_config` requires of a run (a gas
    that carries the load inside the stroke), or every evaluation of the optimiser would fail."""
    centre = study.box.centre()
    vehicle, strut = study.configure(centre)
    at = ", ".join(f"{key} = {float(value):.4g}" for key, value in centre.items())
    vehicle_values = spec.resolved["vehicle"] | {"sprung_mass": float(vehicle.sprung_mass)}
    volumes = [float(v) for v in np.ravel(strut.accumulator_volumes)]
    try:
        for check in (vehicle.validate, strut.validate):
            check()
        _check_charge(vehicle, vehicle_values, strut, {"accumulator_volumes": volumes})
    except (ValueError, TypeError) as error:
        raise ConfigError(
            f"[design] variables: the start design (the box centre, {cut(at)}) cannot run: {error}"
        ) from None


def load_design(path: str | os.PathLike[str]) -> DesignRun:
    """Read a configuration with a `[design]` table; raise `ConfigError` (one line naming the key) if it is wrong."""
    spec = load_config(path)
    raw = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    table = raw.get("design")
    if not isinstance(table, dict):
        raise ConfigError("[design]: missing section (hpsjax optimise needs the design variables and objective)")
    options = {o.key: o for o in SECTIONS["design"]}
    check_keys("design", table, options, lambda key: None)
    values = resolve("design", table, tuple(options.values()))
    try:
        variables = tuple(Variable(p, lo, hi, scale=scale) for p, lo, hi, scale in values["variables"])
        constraints = Constraints(
            peak_gas_pressure=values["peak_gas_pressure"],
            travel_margin=values["travel_margin"],
            liftoff_margin=values["liftoff_margin"],
        )
        study = Study(
            vehicle=spec.vehicle,
            strut=spec.strut,
            excitation=spec.excitation,
            dt=spec.dt,
            variables=variables,
            metric=values["objective"],
            constraints=constraints,
            name=Path(path).stem,
            gradient=values["gradient"],
            course=spec.course,  # the driven full vehicle's cones (None for the other models and for roads)
        )
        loads = None
        if values["loads"] > 0:
            mass = float(spec.vehicle.sprung_mass)
            empty = values["empty_sprung_mass"] or 0.8 * mass
            gross = values["gross_sprung_mass"] or 1.2 * mass
            if not gross > empty:  # named by the configuration's keys, not LoadDistribution's fields
                raise ValueError(
                    f"gross_sprung_mass = {gross!r} kg is outside the allowed range (empty_sprung_mass = {empty!r}, "
                    "inf) kg"
                )
            loads = LoadDistribution(empty=empty, gross=gross)
    except ValueError as error:
        raise ConfigError(f"[design] {error}") from None
    _check_bounds(study.variables, spec.resolved["vehicle"]["model"])
    _check_start(study, spec)
    return DesignRun(run=spec, study=study, values=values, loads=loads)


__all__ = ["DesignRun", "load_design"]
