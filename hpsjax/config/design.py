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

from hpsjax.config.errors import ConfigError
from hpsjax.config.load import Run, load_config
from hpsjax.config.schema import SECTIONS, check_keys, resolve
from hpsjax.design import Constraints, LoadDistribution, Study, Variable


@dataclasses.dataclass(frozen=True)
class DesignRun:
    """A loaded design configuration: the run (`Run`), the `Study`, the resolved `[design]` values, the loads."""

    run: Run
    study: Study
    values: dict
    loads: LoadDistribution | None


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
    return DesignRun(run=spec, study=study, values=values, loads=loads)


__all__ = ["DesignRun", "load_design"]
