"""The configuration schema, declared once: every section, key, type, unit, default, allowed range and meaning.

The same tables check a configuration (`read_value`), word its error messages and generate the configuration
reference (`hpsjax.config.reference`, docs/reference/configuration.md). Defaults are read from the library's own
dataclasses and constructors, so they cannot drift from them. The allowed ranges are what the physics admits
(a mass > 0) bounded by what a road vehicle can be (a sprung mass <= 1e6 kg), so that an absurd value is named
by its key before any computation; cross-checks between keys (a rebound stop that the static load reaches, a
time step beyond a mode's stability limit) follow in `hpsjax.config.load` and in the library.

Why tables and not pydantic: the contract is one line naming `[section] key`, value, unit and range, with
suggestions for misspelt keys and keys that depend on the vehicle model and road kind; pydantic v2 would need a
translation layer for all of that (its ValidationError is multi-line and names locations, not units), and it
would be the core's fourth dependency. Its import (~0.15 s) is not the reason: `import jax` costs 2 s.
"""

from __future__ import annotations

import dataclasses
import difflib
import inspect
import math
from collections.abc import Callable
from typing import Any

from hpsjax import road as road_module
from hpsjax.config.errors import ConfigError, literal, quote_key
from hpsjax.full_vehicle import METRIC_UNITS as FULL_VEHICLE_METRIC_UNITS
from hpsjax.full_vehicle import FullVehicle
from hpsjax.gas import GAS_MODELS, GasModel
from hpsjax.design.study import GRADIENT_MODES
from hpsjax.manoeuvre import DEFAULT_DLC_SPEED, double_lane_change
from hpsjax.simulation import METRIC_UNITS
from hpsjax.strut import DAMPER_LAWS, VALVE_LAWS, Strut
from hpsjax.vehicle import QuarterCar, RollPlane

REQUIRED = "required"  # marker default of a key that must be given
VEHICLE_MODELS = {"quarter-car": QuarterCar, "roll-plane": RollPlane, "full-vehicle": FullVehicle}
TRACKS = ("both", "left", "right")
MANOEUVRE_KINDS = ("double-lane-change",)
MAX_STEPS = 5_000_000  # default [solver] max_steps: 2500 s at dt = 0.5 ms
MAX_MEMORY = 4.0 * 2**30  # bytes, default [solver] max_memory
KIND_NAMES = ("number", "pair", "axle", "opening", "openings", "choice", "integer", "boolean", "path", "variables")


@dataclasses.dataclass(frozen=True)
class Option:
    """One configuration key.

    kind: "number", "pair" (list of 2 numbers), "axle" (a number, or [front, rear]), "opening" (true/false or
    a number in [0, 1]), "openings" (list
    of 2 openings), "choice" (a string from `choices`), "integer", "boolean" (true/false) or "path" (a file name).
    default: a value, `None` (documented in `default_text`), or `REQUIRED`.
    lower, upper: the allowed range of a number (of each entry of a pair; of an integer), `None` for unbounded;
    `lower_inclusive`, `upper_inclusive` say whether the ends are allowed.
    models: the vehicle models the key applies to (empty: all).
    converts_to: for an engineering input (`piston_diameter`, `speed_kmh`), the SI key it stands for; exactly one
    of the pair may be given, converted once here at the boundary (`CONVERSIONS`).
    """

    key: str
    kind: str
    unit: str
    default: Any
    meaning: str
    lower: float | None = None
    upper: float | None = None
    lower_inclusive: bool = False
    upper_inclusive: bool = True
    choices: tuple[str, ...] = ()
    models: tuple[str, ...] = ()
    default_text: str | None = None
    converts_to: str | None = None

    def __post_init__(self) -> None:
        assert self.kind in KIND_NAMES, self.kind
        if self.kind in ("opening", "openings"):
            object.__setattr__(self, "lower", 0.0)
            object.__setattr__(self, "upper", 1.0)
            object.__setattr__(self, "lower_inclusive", True)

    def range_text(self) -> str:
        """The allowed range in interval notation, e.g. `(0, 1e6]`, or "" for an unbounded key."""
        if self.kind not in ("number", "pair", "axle", "opening", "openings", "integer"):
            return ""
        if self.lower is None and self.upper is None:
            return ""
        lo = "-inf" if self.lower is None else _number(self.lower)
        hi = "inf" if self.upper is None else _number(self.upper)
        left = "[" if (self.lower is not None and self.lower_inclusive) else "("
        right = "]" if (self.upper is not None and self.upper_inclusive) else ")"
        return f"{left}{lo}, {hi}{right}"

    def inside(self, value: float) -> bool:
        """Whether a finite `value` lies in the allowed range."""
        if self.lower is not None and (value < self.lower or (value == self.lower and not self.lower_inclusive)):
            return False
        return not (
            self.upper is not None and (value > self.upper or (value == self.upper and not self.upper_inclusive))
        )


def _number(value: float) -> str:
    if isinstance(value, int) or (isinstance(value, float) and value.is_integer() and abs(value) < 1e6):
        return str(int(value))
    return f"{value:g}".replace("e+0", "e").replace("e-0", "e-").replace("e+", "e")


def _field_default(cls: type, name: str) -> Any:
    return next(f.default for f in dataclasses.fields(cls) if f.name == name)


def _parameter_default(function: Callable[..., Any], name: str) -> Any:
    default = inspect.signature(function).parameters[name].default
    return REQUIRED if default is inspect.Parameter.empty else default


def _speed_kmh(models: tuple[str, ...] = ()) -> Option:
    """The engineering input `speed_kmh`, declared once for the tables that take a speed."""
    return Option(
        "speed_kmh",
        "number",
        "km/h",
        None,
        "the forward speed in km/h instead of `speed` (m/s = km/h / 3.6)",
        lower=0.0,
        upper=540.0,
        models=models,
        converts_to="speed",
        default_text="-",
    )


_ROLL = ("roll-plane",)
_FULL = ("full-vehicle",)
_ONE_AXLE = ("quarter-car", "roll-plane")
_DISTANCE_DEFAULT = "speed × duration + 1 m"
_SEED_MAX = 2**63 - 1
# Bounds of a road vehicle, generous on purpose: they catch absurd values (1e308 kg), not unusual designs.
_MASS_MAX = 1e6  # kg
_LENGTH_MAX = 1e3  # m, a road feature or a bump/rebound travel (a strut travel is < 1 m)
_ROAD_MAX = 1e8  # m, a distance along the road (40,000 km is 4e7 m)
_DAMPING_MAX = 1e9  # N s/m
_STIFFNESS_MAX = 1e12  # N/m
_HEIGHT = {"lower": -10.0, "upper": 10.0, "lower_inclusive": True}  # m, a road height or amplitude
_POSITIVE_LENGTH = {"lower": 0.0, "upper": _LENGTH_MAX}
_DISTANCE = {"lower": 0.0, "upper": _ROAD_MAX, "lower_inclusive": True}
_FREQUENCY = {"lower": 0.0, "upper": 1e4}  # cycles/m


def _road_param(function: Callable[..., Any], name: str, unit: str, meaning: str, **extra: Any) -> Option:
    return Option(name, "number", unit, _parameter_default(function, name), meaning, **extra)


# the random profiles' length: one declaration for every kind that synthesises one
_PROFILE_LENGTH = Option(
    "length",
    "number",
    "m",
    None,
    "profile length (at least the distance travelled)",
    lower=0.0,
    upper=_ROAD_MAX,
    default_text=_DISTANCE_DEFAULT,
)

ROAD_KIND_OPTIONS: dict[str, tuple[Option, ...]] = {
    "flat": (),
    "bump": (
        _road_param(
            road_module.HalfCosineBump,
            "height",
            "m",
            "peak height h of the half-cosine bump h/2 (1 - cos(2 pi s/L)), 0 <= s <= L (negative: a dip)",
            **_HEIGHT,
        ),
        _road_param(road_module.HalfCosineBump, "length", "m", "bump length L", **_POSITIVE_LENGTH),
        _road_param(road_module.HalfCosineBump, "start", "m", "distance travelled before the bump begins", **_DISTANCE),
    ),
    "sine": (
        _road_param(road_module.Sine, "amplitude", "m", "amplitude A of z = A sin(2 pi s/wavelength)", **_HEIGHT),
        _road_param(road_module.Sine, "wavelength", "m", "wavelength", lower=0.0, upper=_ROAD_MAX),
        _road_param(road_module.Sine, "start", "m", "distance travelled before the sine begins", **_DISTANCE),
    ),
    "step": (
        _road_param(road_module.Step, "height", "m", "step height", **_HEIGHT),
        _road_param(road_module.Step, "start", "m", "distance travelled before the step", **_DISTANCE),
    ),
    "csv": (
        Option(
            "path",
            "path",
            "-",
            REQUIRED,
            "CSV file with columns distance (m), height (m), relative to the config file's folder; "
            "the end heights hold beyond the data",
        ),
    ),
    "iso8608": (
        Option(
            "road_class",
            "choice",
            "-",
            REQUIRED,
            "ISO 8608 roughness class",
            choices=tuple(road_module.ISO8608_CLASS_PSD),
        ),
        Option(
            "seed",
            "integer",
            "-",
            0,
            "seed of the random phases (same seed, same road)",
            lower=0,
            upper=_SEED_MAX,
            lower_inclusive=True,
        ),
        _PROFILE_LENGTH,
        _road_param(road_module.iso8608_profile, "spacing", "m", "sample spacing", **_POSITIVE_LENGTH),
        _road_param(road_module.iso8608_profile, "n_min", "cycles/m", "lowest spatial frequency", **_FREQUENCY),
        Option(
            "n_max",
            "number",
            "cycles/m",
            None,
            "highest spatial frequency",
            default_text="Nyquist, 1/(2 spacing)",
            **_FREQUENCY,
        ),
        _road_param(
            road_module.iso8608_profile,
            "ramp_length",
            "m",
            "length of the initial cosine ramp from flat ground (0 disables it)",
            **_DISTANCE,
        ),
    ),
    "belgian-paving": (
        Option("seed", "integer", "-", 0, "seed of the random phases", lower=0, upper=_SEED_MAX, lower_inclusive=True),
        _PROFILE_LENGTH,
        _road_param(road_module.belgian_paving, "spacing", "m", "sample spacing", **_POSITIVE_LENGTH),
        _road_param(road_module.belgian_paving, "stone_length", "m", "cobblestone length", **_POSITIVE_LENGTH),
        _road_param(
            road_module.belgian_paving,
            "crown_height",
            "m",
            "cobblestone crown height",
            lower=0.0,
            upper=1.0,
            lower_inclusive=True,
        ),
        _road_param(
            road_module.belgian_paving, "n_min", "cycles/m", "lowest spatial frequency of the random part", **_FREQUENCY
        ),
        _road_param(
            road_module.belgian_paving,
            "ramp_length",
            "m",
            "length of the initial cosine ramp from flat ground",
            **_DISTANCE,
        ),
    ),
}


SECTIONS: dict[str, tuple[Option, ...]] = {
    "vehicle": (
        Option("model", "choice", "-", REQUIRED, "vehicle model", choices=tuple(VEHICLE_MODELS)),
        Option(
            "sprung_mass",
            "number",
            "kg",
            REQUIRED,
            "sprung mass carried by the strut(s): the corner's share (quarter car), the axle's share "
            "(roll plane, half on each strut) or the whole body (full vehicle)",
            lower=0.0,
            upper=_MASS_MAX,
        ),
        Option(
            "unsprung_mass",
            "number",
            "kg",
            REQUIRED,
            "unsprung mass per wheel",
            lower=0.0,
            upper=_MASS_MAX,
            models=_ONE_AXLE,
        ),
        Option(
            "tyre_stiffness",
            "number",
            "N/m",
            REQUIRED,
            "vertical tyre stiffness per tyre",
            lower=1.0,
            upper=_STIFFNESS_MAX,
            lower_inclusive=True,
            models=_ONE_AXLE,
        ),
        Option(
            "unsprung_mass",
            "axle",
            "kg",
            REQUIRED,
            "unsprung mass per wheel: a number, or [front, rear]",
            lower=0.0,
            upper=_MASS_MAX,
            models=_FULL,
        ),
        Option(
            "tyre_stiffness",
            "axle",
            "N/m",
            REQUIRED,
            "vertical tyre stiffness per tyre: a number, or [front, rear]",
            lower=1.0,
            upper=_STIFFNESS_MAX,
            lower_inclusive=True,
            models=_FULL,
        ),
        Option(
            "tyre_damping",
            "number",
            "N s/m",
            _field_default(QuarterCar, "tyre_damping"),
            "vertical tyre damping per tyre",
            lower=0.0,
            upper=_DAMPING_MAX,
            lower_inclusive=True,
        ),
        Option(
            "nominal_sprung_mass",
            "number",
            "kg",
            None,
            "sprung mass at which the accumulators were charged (`accumulator_volumes` hold at this load)",
            lower=0.0,
            upper=_MASS_MAX,
            default_text="`sprung_mass`",
        ),
        Option(
            "roll_inertia",
            "number",
            "kg m^2",
            _field_default(RollPlane, "roll_inertia"),
            "roll moment of inertia of the sprung mass about its centre of gravity (the model adds m h'^2 for "
            "the roll about the roll centre)",
            lower=0.0,
            upper=1e8,
            models=_ROLL,
        ),
        Option(
            "track_width",
            "number",
            "m",
            _field_default(RollPlane, "track_width"),
            "lateral distance between the tyres (also the ISO 8608 track spacing)",
            lower=0.0,
            upper=20.0,
            models=_ROLL,
        ),
        Option(
            "strut_spacing",
            "number",
            "m",
            None,
            "lateral distance between the struts (motion ratio strut_spacing/track_width on travel and force)",
            lower=0.0,
            upper=20.0,
            models=_ROLL,
            default_text="`track_width`",
        ),
        Option(
            "cg_height_above_roll_axis",
            "number",
            "m",
            _field_default(RollPlane, "cg_height_above_roll_axis"),
            "height of the sprung centre of gravity above the roll centre",
            lower=0.0,
            upper=5.0,
            lower_inclusive=True,
            models=_ROLL,
        ),
        Option(
            "roll_centre_height",
            "number",
            "m",
            _field_default(RollPlane, "roll_centre_height"),
            "height of the roll centre above the ground (the links carry m a_y h_rc/track to the tyres)",
            lower=-1.0,
            upper=3.0,
            models=_ROLL,
        ),
        Option(
            "wheel_centre_height",
            "number",
            "m",
            _field_default(RollPlane, "wheel_centre_height"),
            "height of the unsprung masses' centre of gravity (the wheel centre) above the ground",
            lower=0.0,
            upper=2.0,
            lower_inclusive=True,
            models=_ROLL,
        ),
        Option(
            "roll_inertia",
            "number",
            "kg m^2",
            _field_default(FullVehicle, "roll_inertia"),
            "roll moment of inertia of the sprung body about its centre of gravity",
            lower=0.0,
            upper=1e8,
            models=_FULL,
        ),
        Option(
            "pitch_inertia",
            "number",
            "kg m^2",
            _field_default(FullVehicle, "pitch_inertia"),
            "pitch moment of inertia of the sprung body about its centre of gravity (`sprung_mass` × a × b "
            "decouples the axles)",
            lower=0.0,
            upper=1e8,
            models=_FULL,
        ),
        Option(
            "yaw_inertia",
            "number",
            "kg m^2",
            _field_default(FullVehicle, "yaw_inertia"),
            "yaw moment of inertia of the sprung body about its centre of gravity",
            lower=0.0,
            upper=1e8,
            models=_FULL,
        ),
        Option(
            "wheelbase",
            "number",
            "m",
            _field_default(FullVehicle, "wheelbase"),
            "wheelbase L",
            lower=0.0,
            upper=50.0,
            models=_FULL,
        ),
        Option(
            "cg_to_front_axle",
            "number",
            "m",
            _field_default(FullVehicle, "cg_to_front_axle"),
            "horizontal distance a from the front axle to the sprung centre of gravity (0 < a < wheelbase)",
            lower=0.0,
            upper=50.0,
            models=_FULL,
        ),
        Option(
            "cg_height",
            "number",
            "m",
            _field_default(FullVehicle, "cg_height"),
            "height of the sprung centre of gravity above the ground",
            lower=0.0,
            upper=5.0,
            models=_FULL,
        ),
        Option(
            "track_width",
            "axle",
            "m",
            _field_default(FullVehicle, "track_width"),
            "lateral distance between the tyres: a number, or [front, rear] (the front one is also the "
            "ISO 8608 track spacing)",
            lower=0.0,
            upper=20.0,
            models=_FULL,
        ),
        Option(
            "wheel_centre_height",
            "axle",
            "m",
            _field_default(FullVehicle, "wheel_centre_height"),
            "height of the unsprung masses' centre of gravity (the wheel centre) above the ground: a number, or "
            "[front, rear] (their lateral inertia moves 2 m_u a_y h_u/track to the tyres)",
            lower=0.0,
            upper=2.0,
            lower_inclusive=True,
            models=_FULL,
        ),
        Option(
            "speed",
            "number",
            "m/s",
            None,
            "forward speed, where neither [road] nor [manoeuvre] gives it",
            lower=0.0,
            upper=150.0,
            models=_FULL,
            default_text="`[road] speed` or `[manoeuvre] speed`",
        ),
        _speed_kmh(models=_FULL),
    ),
    "strut": (
        Option(
            "piston_area",
            "number",
            "m^2",
            REQUIRED,
            "piston area A",
            lower=1e-6,
            upper=1.0,
            lower_inclusive=True,
            default_text="**required** (or `piston_diameter`)",
        ),
        Option(
            "piston_diameter",
            "number",
            "m",
            None,
            "piston diameter d instead of `piston_area` (A = pi d²/4)",
            lower=1.2e-3,
            upper=1.1,
            lower_inclusive=True,
            converts_to="piston_area",
            default_text="-",
        ),
        Option(
            "gas_model",
            "choice",
            "-",
            REQUIRED,
            "gas spring model (`-ee`: energy equation with heat transfer)",
            choices=GAS_MODELS,
        ),
        Option(
            "accumulator_volumes",
            "pair",
            "m^3",
            REQUIRED,
            "static gas volumes of accumulators 1 and 2 at the ambient temperature under the nominal load",
            lower=1e-7,
            upper=10.0,
            lower_inclusive=True,
        ),
        Option(
            "damper_coefficients",
            "pair",
            "N s/m",
            _field_default(Strut, "damper_coefficients"),
            "equivalent linear wheel damping of dampers 1 and 2",
            lower=1.0,
            upper=_DAMPING_MAX,
            lower_inclusive=True,
        ),
        Option(
            "bypass_coefficients",
            "pair",
            "N s/m",
            _field_default(Strut, "bypass_coefficients"),
            "equivalent wheel damping of bypass valves 1 and 2 when fully open",
            lower=1.0,
            upper=_DAMPING_MAX,
            lower_inclusive=True,
        ),
        Option(
            "valve3_coefficient",
            "number",
            "N s/m",
            _field_default(Strut, "valve3_coefficient"),
            "equivalent wheel damping of valve 3 when fully open",
            lower=1.0,
            upper=_DAMPING_MAX,
            lower_inclusive=True,
        ),
        Option(
            "bypass_valves_open",
            "openings",
            "-",
            _field_default(Strut, "bypass_valves_open"),
            "bypass valves 1 and 2: `true`/`false` or openings in [0, 1]",
        ),
        Option(
            "valve3_open",
            "opening",
            "-",
            _field_default(Strut, "valve3_open"),
            "valve 3 (connects accumulator 2; `false` is the stiff setting): `true`/`false` or [0, 1]",
        ),
        Option(
            "valve_time_constant",
            "number",
            "s",
            _field_default(Strut, "valve_time_constant"),
            "first-order lag of the valve openings",
            lower=0.0,
            upper=1e3,
        ),
        Option(
            "bump_travel",
            "number",
            "m",
            _field_default(Strut, "bump_travel"),
            "compression from the nominal static position to the bump stop",
            lower=0.0,
            upper=10.0,
        ),
        Option(
            "rebound_travel",
            "number",
            "m",
            _field_default(Strut, "rebound_travel"),
            "extension from the nominal static position to the rebound stop",
            lower=0.0,
            upper=10.0,
        ),
        Option(
            "bump_stop_stiffness",
            "number",
            "N/m",
            _field_default(Strut, "bump_stop_stiffness"),
            "stiffness of the end stops once engaged",
            lower=0.0,
            upper=_STIFFNESS_MAX,
        ),
        Option(
            "bump_stop_transition",
            "number",
            "m",
            _field_default(Strut, "bump_stop_transition"),
            "length over which the end stops stiffen smoothly",
            lower=0.0,
            upper=1.0,
        ),
        Option(
            "damper_law",
            "choice",
            "-",
            _field_default(Strut, "damper_law"),
            "`linear` dampers, or `orifice` (laminar bleed + square-law orifice)",
            choices=DAMPER_LAWS,
        ),
        Option(
            "valve_law",
            "choice",
            "-",
            _field_default(Strut, "valve_law"),
            "conductance of a valve against its opening s: `linear` (s) or `quadratic` (s², an orifice's area law)",
            choices=VALVE_LAWS,
        ),
        Option(
            "accumulators",
            "integer",
            "-",
            _field_default(Strut, "accumulators"),
            "topology: 2, the 4S4 network with valve 3; 1, valve 3 permanently closed and accumulator 2 isolated "
            "at its static charge",
            lower=1,
            upper=2,
            lower_inclusive=True,
        ),
        Option(
            "levelling",
            "boolean",
            "-",
            _field_default(Strut, "levelling"),
            "ride-height levelling: oil added or removed at rest so that the strut sits at its nominal static "
            "position at any load (the gas charges stay fixed)",
        ),
        Option(
            "orifice_reference_velocity",
            "number",
            "m/s",
            _field_default(Strut, "orifice_reference_velocity"),
            "wheel velocity at which an `orifice` damper gives `damper_coefficients` (orifice law only)",
            lower=0.0,
            upper=100.0,
        ),
        Option(
            "thermal_time_constant",
            "number",
            "s",
            _field_default(GasModel, "thermal_time_constant"),
            "gas-to-wall thermal time constant (`-ee` models only)",
            lower=0.0,
            upper=1e6,
        ),
        Option(
            "thermal_time_constant_reference_volume",
            "number",
            "m^3",
            None,
            "accumulator gas volume at which `thermal_time_constant` holds; each accumulator then gets "
            "tau (V_i/V_ref)^(1/3) (`-ee` models only)",
            lower=0.0,
            upper=10.0,
            default_text="none (both accumulators at `thermal_time_constant`)",
        ),
        Option(
            "ambient_temperature",
            "number",
            "K",
            _field_default(GasModel, "ambient_temperature"),
            "wall and charging temperature; the gas starts at it",
            lower=150.0,
            upper=600.0,
        ),
        Option(
            "atmospheric_pressure",
            "number",
            "Pa",
            _field_default(Strut, "atmospheric_pressure"),
            "pressure on the rod side",
            lower=0.0,
            upper=1e6,
            lower_inclusive=True,
        ),
        Option(
            "polytropic_exponent",
            "number",
            "-",
            None,
            "polytropic exponent n (`ideal-adiabatic` only)",
            lower=1.0,
            upper=2.0,
            lower_inclusive=True,
            default_text="c_p/c_v at the ambient temperature (1.40)",
        ),
    ),
    "road": (
        Option(
            "kind",
            "choice",
            "-",
            REQUIRED,
            "road profile; its parameters are listed per kind below",
            choices=tuple(ROAD_KIND_OPTIONS),
        ),
        Option(
            "speed",
            "number",
            "m/s",
            REQUIRED,
            "constant forward speed",
            lower=0.0,
            upper=150.0,
            default_text='`[manoeuvre] speed` if given; required unless `kind = "flat"` (or `speed_kmh`)',
        ),
        _speed_kmh(),
        Option(
            "duration",
            "number",
            "s",
            REQUIRED,
            "simulated time; n_steps = round(duration / dt)",
            lower=0.0,
            upper=1e7,
            default_text="the manoeuvre's duration if `[manoeuvre]` is given, else required",
        ),
        Option(
            "tracks",
            "choice",
            "-",
            "both",
            "roll plane and full vehicle: the wheel track(s) the profile lies under, the other track flat "
            "(not for `iso8608`, which always gives two correlated tracks)",
            choices=TRACKS,
            models=("roll-plane", "full-vehicle"),
        ),
    ),
    "manoeuvre": (
        Option("kind", "choice", "-", REQUIRED, "manoeuvre (ISO 3888-1 double lane change)", choices=MANOEUVRE_KINDS),
        Option(
            "speed",
            "number",
            "m/s",
            None,
            "constant speed along the path",
            lower=0.0,
            upper=150.0,
            default_text=f"`[road] speed`, else {DEFAULT_DLC_SPEED:g} (45 km/h)",
        ),
        Option(
            "speed_kmh",
            "number",
            "km/h",
            None,
            "the speed in km/h instead of `speed` (m/s = km/h / 3.6)",
            lower=0.0,
            upper=540.0,
            converts_to="speed",
            default_text="-",
        ),
        Option(
            "start_time",
            "number",
            "s",
            _parameter_default(double_lane_change, "start_time"),
            "lead-in time before the course entry",
            lower=0.0,
            upper=1e4,
            lower_inclusive=True,
        ),
        Option(
            "settle_time",
            "number",
            "s",
            _parameter_default(double_lane_change, "settle_time"),
            "time after the course exit included in the duration",
            lower=0.0,
            upper=1e4,
            lower_inclusive=True,
        ),
        Option(
            "vehicle_width",
            "number",
            "m",
            _parameter_default(double_lane_change, "vehicle_width"),
            "vehicle width b, which sets the lane widths",
            lower=0.0,
            upper=3.0,
        ),
        Option(
            "lateral_offset",
            "number",
            "m",
            _parameter_default(double_lane_change, "lateral_offset"),
            "section-1 centre line to the right cone line of section 3",
            lower=0.0,
            upper=100.0,
        ),
        Option(
            "response_frequency",
            "number",
            "Hz",
            None,
            "natural frequency of an optional second-order low-pass on the lateral acceleration",
            lower=0.0,
            upper=1e3,
            default_text="none (unfiltered)",
        ),
        Option(
            "response_damping",
            "number",
            "-",
            _parameter_default(double_lane_change, "response_damping"),
            "damping ratio of that low-pass",
            lower=0.0,
            upper=100.0,
        ),
    ),
    # read by `hpsjax optimise` (hpsjax.config.design); `hpsjax simulate` runs the same file and ignores it
    "design": (
        Option(
            "variables",
            "variables",
            "SI",
            REQUIRED,
            "the design variables: a table of path = [lower, upper] (log scale) or path = {lower = .., upper = "
            '..., scale = "linear"}, each path a float field of the strut or the vehicle, e.g. '
            '"strut.accumulator_volumes[1]", "strut.damper_coefficients[0]", "vehicle.tyre_stiffness"',
        ),
        Option(
            "objective",
            "choice",
            "-",
            "wk_rms_sprung_acceleration",
            "the metric to minimise (a `summary_metrics` name; the roll metrics need the roll plane or the full "
            "vehicle, the full vehicle's own metrics (seat, pitch, yaw) the full vehicle, the course metrics "
            "(`rms_roll_on_course`, `cone_strikes`, ...) its `[manoeuvre]`)",
            choices=tuple(METRIC_UNITS | FULL_VEHICLE_METRIC_UNITS),
        ),
        Option("steps", "integer", "-", 25, "most L-BFGS iterations", lower=1, upper=10_000, lower_inclusive=True),
        Option(
            "grid",
            "integer",
            "-",
            0,
            "grid points per variable for the brute-force cross-check (0: none)",
            lower=0,
            upper=201,
            lower_inclusive=True,
        ),
        Option(
            "gradient",
            "choice",
            "-",
            "auto",
            "forward or reverse mode (auto: by the number of variables)",
            choices=GRADIENT_MODES,
        ),
        Option(
            "peak_gas_pressure",
            "number",
            "Pa",
            40e6,
            "limit on the gas pressure in the run and after a full bump stroke from rest",
            lower=0.0,
            upper=1e9,
        ),
        Option("travel_margin", "number", "m", 0.005, "clearance kept from each end stop", lower=0.0, upper=1.0),
        Option(
            "liftoff_margin",
            "number",
            "-",
            0.05,
            "smallest tyre force allowed, as a fraction of the static one",
            lower=0.0,
            upper=1.0,
        ),
        Option(
            "loads",
            "integer",
            "-",
            0,
            "sprung masses sampled for the Monte Carlo at the optimum (0: none)",
            lower=0,
            upper=100_000,
            lower_inclusive=True,
        ),
        Option(
            "empty_sprung_mass",
            "number",
            "kg",
            None,
            "lightest sprung mass of the Monte Carlo",
            lower=0.0,
            upper=_MASS_MAX,
            default_text="0.8 × `[vehicle] sprung_mass`",
        ),
        Option(
            "gross_sprung_mass",
            "number",
            "kg",
            None,
            "heaviest sprung mass of the Monte Carlo",
            lower=0.0,
            upper=_MASS_MAX,
            default_text="1.2 × `[vehicle] sprung_mass`",
        ),
        Option(
            "load_seed",
            "integer",
            "-",
            0,
            "seed of the sampled loads (payload fraction Beta(2, 2))",
            lower=0,
            upper=_SEED_MAX,
            lower_inclusive=True,
        ),
    ),
    "solver": (
        Option(
            "dt",
            "number",
            "s",
            5e-4,
            "RK4 time step (0.5-1 ms resolves the tyre and valve dynamics)",
            lower=0.0,
            upper=1.0,
        ),
        Option(
            "max_steps",
            "integer",
            "-",
            MAX_STEPS,
            "most time steps a run may take (round(duration / dt)); a longer run is refused before it starts: "
            "raise this deliberately",
            lower=1,
            upper=10**12,
            lower_inclusive=True,
        ),
        Option(
            "max_memory",
            "number",
            "bytes",
            MAX_MEMORY,
            "most memory a run may need, as estimated before it starts (history, inputs, road synthesis; "
            "default 4 GiB); a larger run is refused: raise this deliberately",
            lower=0.0,
            upper=1e15,
        ),
    ),
}


# ---------------------------------------------------------------------------------------------------------
# Reading values


def suggestion(word: str, candidates: Any) -> str:
    """` (did you mean 'x'?)` for a close match of a misspelt `word` among `candidates`, else ""."""
    if not isinstance(word, str) or len(word) > 100:
        return ""
    close = difflib.get_close_matches(word, list(candidates), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _unit(option: Option) -> str:
    return "" if option.unit == "-" else f" {option.unit}"


def _float(section: str, option: Option, value: int | float, where: str) -> float:
    """`value` as a float in the allowed range, or a `ConfigError` with the key, value, unit and range."""
    try:
        number = float(value)
    except OverflowError:  # an integer beyond 1.8e308
        number = math.inf if value > 0 else -math.inf
    if not math.isfinite(number) or not option.inside(number):
        allowed = option.range_text() or "(-inf, inf)"
        raise ConfigError(f"{where}{_unit(option)} is outside the allowed range {allowed}{_unit(option)}")
    return number


def read_value(section: str, option: Option, value: Any) -> Any:
    """Convert a TOML value to the option's type and check its range, or raise `ConfigError` naming the key."""
    where = f"[{section}] {option.key} = {literal(value)}"
    unit = "" if option.unit == "-" else f" ({option.unit})"
    kind = option.kind
    if kind == "number":
        if not is_number(value):
            raise ConfigError(f"{where}: expected a number{unit}")
        return _float(section, option, value, where)
    if kind == "opening":
        if isinstance(value, bool):
            return float(value)
        if not is_number(value):
            raise ConfigError(f"{where}: expected true, false or an opening in [0, 1]")
        return _float(section, option, value, where)
    if kind == "axle":
        if is_number(value):
            return _float(section, option, value, where)
        if not isinstance(value, list) or len(value) != 2 or not all(is_number(v) for v in value):
            raise ConfigError(f"{where}: expected a number{unit} or a list [front, rear] of 2 numbers")
        return tuple(_float(section, option, v, where) for v in value)
    if kind in ("pair", "openings"):
        if not isinstance(value, list) or len(value) != 2:
            raise ConfigError(f"{where}: expected a list of 2 values{unit} (one per accumulator branch)")
        ok = all(is_number(v) or (kind == "openings" and isinstance(v, bool)) for v in value)
        if not ok:
            expected = "true, false or openings in [0, 1]" if kind == "openings" else f"numbers{unit}"
            raise ConfigError(f"{where}: expected a list of 2 {expected}")
        return tuple(float(v) if isinstance(v, bool) else _float(section, option, v, where) for v in value)
    if kind == "choice":
        if not isinstance(value, str) or value not in option.choices:
            raise ConfigError(
                f"{where}: expected one of {', '.join(map(repr, option.choices))}{suggestion(value, option.choices)}"
            )
        return value
    if kind == "integer":
        if not isinstance(value, int) or isinstance(value, bool):
            raise ConfigError(f"{where}: expected an integer")
        if not option.inside(value):
            raise ConfigError(f"{where} is outside the allowed range {option.range_text()}")
        return value
    if kind == "boolean":
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: expected true or false")
        return value
    if kind == "variables":
        return _variables(section, option, value, where)
    if kind == "path":
        if not isinstance(value, str) or not value:
            raise ConfigError(f"{where}: expected a file name (a string)")
        if "\0" in value:
            raise ConfigError(f"{where}: a file name cannot contain a NUL character")
        return value
    raise AssertionError(kind)


def _variables(section: str, option: Option, value: Any, where: str) -> tuple:
    """`{path: [lower, upper]}` or `{path: {lower, upper, scale}}` -> ((path, lower, upper, scale), ...)."""
    if not isinstance(value, dict) or not value:
        raise ConfigError(f"{where}: expected a table of design variables, path = [lower, upper]")
    out = []
    for path, spec in value.items():
        at = f"[{section}] {option.key}.{quote_key(path)} = {literal(spec)}"
        scale = "log"
        if isinstance(spec, dict):
            unknown = set(spec) - {"lower", "upper", "scale"}
            if unknown or not {"lower", "upper"} <= set(spec):
                raise ConfigError(f"{at}: expected the keys lower, upper and optionally scale")
            scale = spec.get("scale", "log")
            if scale not in ("log", "linear"):
                raise ConfigError(f"{at}: scale must be 'log' or 'linear'")
            spec = [spec["lower"], spec["upper"]]
        if not isinstance(spec, list) or len(spec) != 2 or not all(is_number(v) for v in spec):
            raise ConfigError(f"{at}: expected [lower, upper] (two numbers, SI units)")
        lower, upper = (float(v) for v in spec)
        if not (math.isfinite(lower) and math.isfinite(upper) and upper > lower):
            raise ConfigError(f"{at}: the bounds must be finite with upper > lower")
        if scale == "log" and lower <= 0:
            raise ConfigError(f"{at}: a log-scaled variable needs lower > 0 (or scale = 'linear')")
        out.append((path, lower, upper, scale))
    return tuple(out)


def all_keys(section: str) -> set[str]:
    """Every key `section` can hold (for the road: the keys of every kind)."""
    keys = {o.key for o in SECTIONS[section]}
    if section == "road":
        keys |= {o.key for options in ROAD_KIND_OPTIONS.values() for o in options}
    return keys


def check_keys(section: str, table: dict, allowed: dict[str, Option], context: Callable[[str], str | None]):
    """Reject unknown keys; `context(key)` explains a key that is known elsewhere but not here."""
    for key in table:
        if key in allowed:
            continue
        reason = context(key)
        if reason is not None:
            raise ConfigError(f"[{section}] {key} {reason}")
        raise ConfigError(f"[{section}] unknown key {quote_key(key)}{suggestion(key, allowed)}")


# Engineering inputs, converted once to the SI key they stand for (`Option.converts_to`).
CONVERSIONS: dict[str, Callable[[float], float]] = {
    "piston_diameter": lambda diameter: math.pi * diameter**2 / 4.0,  # m -> m^2
    "speed_kmh": lambda speed: speed / 3.6,  # km/h -> m/s
}


def apply_alternatives(section: str, table: dict) -> dict:
    """`table` with its engineering inputs (`speed_kmh`, ...) converted to their SI keys; exactly one of a pair."""
    out = dict(table)
    for option in SECTIONS.get(section, ()):
        if option.converts_to is None or option.key not in table:
            continue
        if option.converts_to in table:
            raise ConfigError(
                f"[{section}] {option.key} and {option.converts_to} are both given: they are the same quantity "
                "in other units, give exactly one"
            )
        value = read_value(section, option, out.pop(option.key))
        out[option.converts_to] = CONVERSIONS[option.key](value)
    return out


def resolve(section: str, table: dict, options: tuple[Option, ...]) -> dict[str, Any]:
    """Values of `options` from `table` (already checked for unknown keys), defaults filled in."""
    values: dict[str, Any] = {}
    for option in options:
        if option.converts_to is not None:
            continue  # converted to its SI key by `apply_alternatives`
        if option.key in table:
            values[option.key] = read_value(section, option, table[option.key])
        elif option.default == REQUIRED:
            unit = "" if option.unit == "-" else f", in {option.unit}"
            alternative = next((o for o in SECTIONS.get(section, ()) if o.converts_to == option.key), None)
            other = "" if alternative is None else f"; or give {alternative.key} in {alternative.unit}"
            raise ConfigError(f"[{section}] {option.key}: missing required key ({option.meaning}{unit}{other})")
        else:
            values[option.key] = option.default
    return values


__all__ = [
    "CONVERSIONS",
    "REQUIRED",
    "ROAD_KIND_OPTIONS",
    "SECTIONS",
    "VEHICLE_MODELS",
    "Option",
    "all_keys",
    "apply_alternatives",
    "check_keys",
    "read_value",
    "resolve",
    "suggestion",
]
