"""Designs to and from files: the optimised strut as a TOML `[strut]` table, design results as JSON.

The `[strut]` table has the keys of `hpsjax simulate`'s configuration (the strut's fields, its gas model's name
and thermal parameters), so a design's strut runs as it is: paste it into a configuration, or give the design JSON
to `hpsjax simulate CONFIG.toml --design DESIGN.json`, which takes its strut from the JSON's `strut` table.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from hpsjax.strut import Strut

_PAIRS = ("accumulator_volumes", "damper_coefficients", "bypass_coefficients", "bypass_valves_open")
_NUMBERS = (
    "piston_area",
    "valve3_coefficient",
    "valve3_open",
    "valve_time_constant",
    "bump_travel",
    "rebound_travel",
    "bump_stop_stiffness",
    "bump_stop_transition",
    "orifice_reference_velocity",
    "atmospheric_pressure",
)
_UNITS = {
    "piston_area": "m^2",
    "accumulator_volumes": "m^3",
    "damper_coefficients": "N s/m",
    "bypass_coefficients": "N s/m",
    "valve3_coefficient": "N s/m",
    "bypass_valves_open": "fraction open",
    "valve3_open": "fraction open",
    "valve_time_constant": "s",
    "bump_travel": "m",
    "rebound_travel": "m",
    "bump_stop_stiffness": "N/m",
    "bump_stop_transition": "m",
    "orifice_reference_velocity": "m/s",
    "atmospheric_pressure": "Pa",
    "thermal_time_constant": "s",
    "ambient_temperature": "K",
    "polytropic_exponent": "-",
    "thermal_time_constant_reference_volume": "m^3",
}


def strut_table(strut: Strut) -> dict:
    """The strut as a `[strut]` table of `hpsjax simulate`'s configuration (plain Python values, SI units)."""
    table = {"piston_area": float(strut.piston_area), "gas_model": strut.gas.name}
    for key in _PAIRS:
        table[key] = [float(x) for x in np.broadcast_to(np.asarray(getattr(strut, key), dtype=float), (2,))]
    for key in _NUMBERS[1:]:
        table[key] = float(np.asarray(getattr(strut, key)))
    table["damper_law"] = strut.damper_law
    table["valve_law"] = strut.valve_law
    table["accumulators"] = int(strut.accumulators)
    table["levelling"] = bool(strut.levelling)
    if strut.thermal_time_constant_reference_volume is not None:
        table["thermal_time_constant_reference_volume"] = float(strut.thermal_time_constant_reference_volume)
    table["thermal_time_constant"] = float(strut.gas.thermal_time_constant)
    table["ambient_temperature"] = float(strut.gas.ambient_temperature)
    if strut.gas.polytropic_exponent is not None:
        table["polytropic_exponent"] = float(strut.gas.polytropic_exponent)
    return table


def _toml_value(value) -> str:
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, int):
        return str(value)
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"cannot write the non-finite value {value!r} to TOML")
    return repr(value)


def strut_toml(strut: Strut, comment: str | None = None) -> str:
    """The `[strut]` table of `strut_table` as TOML text (one key a line, units in comments)."""
    if not isinstance(strut, Strut):
        raise TypeError(f"strut = {strut!r:.60} is not an hpsjax.Strut")
    lines = [f"# {line}" for line in (comment or "").splitlines()]
    lines.append("[strut]")
    for key, value in strut_table(strut).items():
        unit = _UNITS.get(key)
        lines.append(f"{key} = {_toml_value(value)}" + (f"  # {unit}" if unit else ""))
    return "\n".join(lines) + "\n"


def result_json(result, *, loads: dict | None = None) -> dict:
    """A JSON-ready record of an `OptimisationResult`: the design, objective, metrics with their `units`, the
    static state, the optimised `strut` table, the `warnings` (and a load Monte Carlo's summary, if given)."""
    study = result.study
    aux = result.aux
    out = {
        "study": study.name,
        "objective_name": study.metric_name,
        "objective_unit": study.metric_unit,
        "design": result.design,
        "variables": {
            v.key: {"path": v.path, "lower": v.lower, "upper": v.upper, "scale": v.scale} for v in study.variables
        },
        "objective": result.objective,
        "metric": aux["metric"],
        "feasible": bool(aux["feasible"]),
        "metrics": aux["metrics"],
        "units": {k: study.metric_units[k] for k in aux["metrics"]},
        "constraint_values": aux["constraint_values"],
        "static_state": study.static_state(result.design),
        "gradient_mode": result.gradient,
        "evaluations": result.evaluations,
        "history": result.history,
        "strut": strut_table(result.strut),
        "warnings": list(result.warnings),
    }
    if loads is not None:
        out["loads"] = loads
        out["warnings"] += list(loads.get("warnings", []))
    return out


def read_design_strut(path: str | Path) -> dict:
    """The `[strut]` table of a design JSON (`hpsjax optimise --json`, or a section of
    `optimise/design_4s4.py --json`: the ride section's strut, which carries all four 4S4 variables)."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError) as error:
        raise ValueError(f"design file {path}: cannot be read as JSON ({error})") from None
    if isinstance(data, dict) and "strut" not in data and isinstance(data.get("ride"), dict):
        data = data["ride"]
    if not isinstance(data, dict) or not isinstance(data.get("strut"), dict):
        raise ValueError(
            f"design file {path}: no 'strut' table (expected the JSON of `hpsjax optimise --json` "
            f"or of optimise/design_4s4.py --json)"
        )
    # the table replaces the configuration's [strut] whole: every key `strut_table` writes must be there
    optional = {"thermal_time_constant_reference_volume", "polytropic_exponent"}
    missing = sorted(set(strut_table(Strut())) - optional - set(data["strut"]))
    if missing:
        raise ValueError(
            f"design file {path}: its 'strut' table lacks {', '.join(missing)} (it replaces the configuration's "
            "[strut] table whole: every key of `hpsjax optimise --json`'s strut table is needed)"
        )
    return data["strut"]


__all__ = ["read_design_strut", "result_json", "strut_table", "strut_toml"]
