"""Tyre lateral force: the Pacejka Magic Formula (MF 5.2 / PAC2002, pure side slip) with a relaxation length.

Sign convention (read this first)
---------------------------------
Axes are ISO 8855 / TYDEX: x forward along the wheel heading, y to the left, z up. The *lateral slip velocity*
v_sy is the lateral (y) velocity of the contact point in those wheel axes, positive to the left. The library's
**slip angle** is

    α = −atan(v_sy / V_x)                                         (V_x > 0, the forward speed of the wheel)

so that a wheel steered to the left of its direction of travel (which slides to the right, v_sy < 0) has α > 0,
and the **lateral force** F_y (positive to the left, ISO y) has the sign of α: F_y ≈ C_α α with a *positive*
cornering stiffness C_α. This is the convention of Pacejka's book and of Chrono's `ChPac02Tire`
(`alpha = atan2(-vel.y, vx)`). The ISO 8855 slip angle itself is α_ISO = atan(v_sy/V_x) = −α.

The Magic Formula coefficients are stored **as they appear in a TYDEX `.tir` file** (MF-Tyre 5.2, the ISO-W
axis system), where PKY1 < 0: in that system a positive ISO slip angle gives a negative (rightward) force. The
model therefore evaluates the formula at α_ISO = −α:

    F_y(α, F_z) = F_y,MF(α_ISO = −α, F_z).

For a symmetric tyre (no shifts PHY, PVY) this is the odd function F_y = D sin(C atan(Bα − E(Bα − atan Bα)))
with B > 0; with shifts it reproduces the file's asymmetry for a tyre mounted as measured (TYRESIDE is not
read; Chrono instead mirrors the shifts by negating the formula's output).

Magic Formula, pure side slip (Pacejka 2012, "Tire and Vehicle Dynamics", 3rd ed., Sec. 4.3.2, MF 5.2 forms as
in the PAC2002 `.tir` format; camber γ in rad, user scaling factors λ folded into the coefficients by `read_tir`)
-----------------------------------------------------------------------------------------------------------------
    df_z   = (F_z − F_z0)/F_z0                                    F_z0 = FNOMIN
    S_Hy   = PHY1 + PHY2 df_z + PHY3 γ
    α_y    = α_ISO + S_Hy
    C_y    = PCY1
    μ_y    = (PDY1 + PDY2 df_z)(1 − PDY3 γ²)
    D_y    = μ_y F_z
    E_y    = min((PEY1 + PEY2 df_z)(1 − (PEY3 + PEY4 γ) sgn(α_y)), 1)
    K_yα   = PKY1 F_z0 sin(2 atan(F_z/(PKY2 F_z0))) (1 − PKY3 |γ|)
    B_y    = K_yα/(C_y D_y)
    S_Vy   = F_z (PVY1 + PVY2 df_z + (PVY3 + PVY4 df_z) γ)
    F_y,MF = D_y sin(C_y atan(B_y α_y − E_y (B_y α_y − atan(B_y α_y)))) + S_Vy

K_yα is written with sin(2 atan u) = 2u/(1 + u²), so that B_y = 2 PKY1 (1 − PKY3|γ|)/(PKY2 (1 + u²) C_y μ_y)
(u = F_z/(PKY2 F_z0)) holds no 0/0 at zero load. For F_z ≤ 0 (lift-off) the force is exactly 0: the load is
replaced by 0 before the formula (the first `where`), where every factor is finite, so the gradients are finite
too (0 with respect to the load).

Relaxation
----------
The lateral force lags the slip (the carcass deflects before the contact patch slides). With a relaxation
length σ_α (Pacejka 2012, Sec. 7.2.2, the single-contact-point transient model, first order):

    dα/dt = (V_x/σ_α)(α_kin − α),    α_kin = −atan(v_sy / V_x),

so after a step in the kinematic slip α reaches 1 − 1/e = 63 % of the step after a travelled distance σ_α.
The force is F_y(α, F_z) with the relaxed α. The relaxation length is a constant of the tyre here (in MF 5.2 it
depends on the load, σ_α = PTY1 sin(2 atan(F_z/(PTY2 F_z0))) R_0; `read_tir` evaluates that at F_z = F_z0).

Vertical properties (stiffness, damping, lift-off) stay on the vehicle models, as before; `read_tir` reads the
lateral subset only (and FNOMIN); `write_tir` writes it.
"""

from __future__ import annotations

import dataclasses
import math
import os
import re
import warnings
from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from hpsjax._checks import check_broadcast, check_positive, check_range, is_concrete


# ----- the Defender 110 tyre ----------------------------------------------------------------------------

#: Unloaded radius of a 235/85 R16 tyre: rim 16 in / 2 + 0.85 x 235 mm = 203.2 + 199.75 mm, m.
DEFENDER_TYRE_UNLOADED_RADIUS = 0.40295  # m

#: Cornering coefficient C_α/F_z of a radial tyre at its rated load: "approximately 15 % of the load on the tire"
#: per degree (range 11-19 %) (Gillespie, Fundamentals of Vehicle Dynamics, SAE 1992, pp. 347-355), 1/rad.
RADIAL_CORNERING_COEFFICIENT = 0.15 * 180.0 / math.pi  # 1/rad

#: PKY2 of the template (see `default_tyre`) and PKY1 fitted to `RADIAL_CORNERING_COEFFICIENT` at F_z0.
_DEFAULT_PKY2 = 1.7999  # -
_DEFAULT_PKY1 = -RADIAL_CORNERING_COEFFICIENT / math.sin(2.0 * math.atan(1.0 / _DEFAULT_PKY2))  # -

#: MF 5.2 relaxation length PTY1 sin(2 atan(F_z/(PTY2 F_z0))) R_0 at F_z = F_z0, template PTY1 = 1.9, PTY2 = 2.25.
_DEFAULT_RELAXATION_LENGTH = 1.9 * math.sin(2.0 * math.atan(1.0 / 2.25)) * DEFENDER_TYRE_UNLOADED_RADIUS  # m


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class MagicFormulaTyre:
    """Magic Formula (MF 5.2) lateral pure-slip coefficients, in the TYDEX `.tir` (ISO-W) sign convention.

    Every field is a float leaf (differentiable, vmappable). The coefficient names are the `.tir` keys; their
    meaning is in the module docstring. The defaults are the Defender 110's 235/85 R16 tyre (`default_tyre`).

    Attributes:
        FNOMIN: nominal wheel load F_z0, N (> 0).
        PCY1: shape factor C_y (-), in (0, 2).
        PDY1: lateral friction μ_y at F_z0 (-), > 0.
        PDY2: variation of friction with load (-).
        PDY3: variation of friction with squared camber, 1/rad^2.
        PEY1: lateral curvature E_y at F_z0 (-).
        PEY2: variation of curvature with load (-).
        PEY3: zero-order camber dependency of curvature (-).
        PEY4: variation of curvature with camber, 1/rad.
        PKY1: maximum of K_yα/F_z0 (-), < 0 in the ISO-W convention (cornering stiffness per nominal load).
        PKY2: load, as a multiple of F_z0, at which K_yα peaks (-), > 0.
        PKY3: variation of K_yα/F_z0 with camber, 1/rad.
        PHY1: horizontal shift S_Hy at F_z0, rad.
        PHY2: variation of the shift with load, rad.
        PHY3: variation of the shift with camber (-).
        PVY1: vertical shift S_Vy/F_z at F_z0 (-).
        PVY2: variation of S_Vy/F_z with load (-).
        PVY3: variation of S_Vy/F_z with camber, 1/rad.
        PVY4: variation of S_Vy/F_z with camber and load, 1/rad.
        relaxation_length: lateral relaxation length σ_α, m (> 0).
    """

    FNOMIN: float = 7000.0  # N
    PCY1: float = 1.3223  # -
    PDY1: float = 1.0141  # -
    PDY2: float = -0.12274  # -
    PDY3: float = 0.0  # 1/rad^2
    PEY1: float = -0.63772  # -
    PEY2: float = -0.050782  # -
    PEY3: float = 0.0  # -
    PEY4: float = 0.0  # 1/rad
    PKY1: float = _DEFAULT_PKY1  # -
    PKY2: float = _DEFAULT_PKY2  # -
    PKY3: float = 0.0  # 1/rad
    PHY1: float = 0.0  # rad
    PHY2: float = 0.0  # rad
    PHY3: float = 0.0  # -
    PVY1: float = 0.0  # -
    PVY2: float = 0.0  # -
    PVY3: float = 0.0  # 1/rad
    PVY4: float = 0.0  # 1/rad
    relaxation_length: float = _DEFAULT_RELAXATION_LENGTH  # m

    def validate(self) -> None:
        """Raise `ValueError` for coefficients outside the model's domain (concrete values only)."""
        check_positive("FNOMIN", self.FNOMIN, "N")
        check_range("PCY1", self.PCY1, "(-)", lower=0.0, upper=2.0, upper_inclusive=False)
        check_positive("PDY1", self.PDY1, "(-)")
        check_range(
            "PKY1",
            self.PKY1,
            "(-) (ISO-W .tir convention: the cornering stiffness is negative)",
            upper=0.0,
            upper_inclusive=False,
        )
        check_positive("PKY2", self.PKY2, "(-)")
        check_positive("relaxation_length", self.relaxation_length, "m")
        for name in ("PEY1", *_OPTIONAL_LATERAL):  # the coefficients of any sign (finite)
            check_range(name, getattr(self, name), "(-)")
        if is_concrete(self) and np.any(np.asarray(self.PDY1) + 2.0 * np.asarray(self.PDY2) <= 0.0):
            raise ValueError(
                f"PDY1 + 2 PDY2 = {float(np.max(np.asarray(self.PDY1) + 2.0 * np.asarray(self.PDY2)))!r} (-) "
                "makes the friction coefficient mu_y = PDY1 + PDY2 (Fz/FNOMIN - 1) vanish below 3 FNOMIN; "
                "the allowed range is (0, inf)"
            )

    def replace(self, **changes) -> MagicFormulaTyre:
        return dataclasses.replace(self, **changes)

    def _check_arguments(self, **arguments) -> None:
        """`validate()` the coefficients (their concrete values; a tyre used directly, outside a `FullVehicle`, is
        checked here, so that PKY2 = 0 or FNOMIN = 0 is refused instead of giving NaN forces), then each concrete
        argument (name=(value, unit)): a finite real number or array of them (`TypeError` for text), and all of
        them broadcasting together."""
        self.validate()
        for name, (value, unit) in arguments.items():
            check_range(name, value, unit)
        check_broadcast(**{name: value for name, (value, _) in arguments.items()})

    # ----- the Magic Formula ------------------------------------------------------------------------------
    def _coefficients(self, vertical_load, camber_angle):
        """B_y, C_y, D_y, E-factor pieces, S_Hy, S_Vy at a load (already clamped to >= 0) and camber."""
        load = vertical_load
        nominal = self.FNOMIN
        dfz = (load - nominal) / nominal
        gamma = camber_angle
        shift_h = self.PHY1 + self.PHY2 * dfz + self.PHY3 * gamma
        friction = (self.PDY1 + self.PDY2 * dfz) * (1.0 - self.PDY3 * gamma**2)
        # mu_y -> 0 only far above the loads a tyre carries (validate() checks 3 FNOMIN); the floor keeps
        # B_y finite there instead of dividing by zero.
        friction = jnp.where(friction > 1e-6, friction, 1e-6)
        peak = friction * load
        u = load / (self.PKY2 * nominal)
        # B_y = K_ya/(C_y D_y) with sin(2 atan u) = 2u/(1+u^2): the factor F_z cancels exactly.
        stiffness_factor = 2.0 * self.PKY1 * (1.0 - self.PKY3 * jnp.abs(gamma)) / (self.PKY2 * (1.0 + u**2))
        slope = stiffness_factor / (self.PCY1 * friction)
        shift_v = load * (self.PVY1 + self.PVY2 * dfz + (self.PVY3 + self.PVY4 * dfz) * gamma)
        curvature_base = self.PEY1 + self.PEY2 * dfz
        curvature_camber = self.PEY3 + self.PEY4 * gamma
        return slope, peak, shift_h, shift_v, curvature_base, curvature_camber

    def lateral_force(self, slip_angle_rad, vertical_load_N, camber_angle_rad=0.0):
        """Steady-state lateral force F_y in N (positive to the left, ISO y; sign of the slip angle).

        Args:
            slip_angle_rad: slip angle α in rad in the library's convention α = −atan(v_sy/V_x) (module
                docstring); any shape broadcasting with the load.
            vertical_load_N: vertical wheel load F_z in N; F_z <= 0 (lift-off) gives exactly 0.
            camber_angle_rad: inclination angle γ in rad (ISO-W, as in the `.tir` file); default 0.

        Returns:
            F_y in N, the broadcast shape of the arguments.

        Raises:
            ValueError, TypeError: for concrete values, coefficients outside the model's domain (`validate`), an
                argument that is not a finite real number (text is a `TypeError`), or shapes that do not broadcast.
        """
        self._check_arguments(
            slip_angle_rad=(slip_angle_rad, "rad"),
            vertical_load_N=(vertical_load_N, "N"),
            camber_angle_rad=(camber_angle_rad, "rad"),
        )
        alpha_iso = -jnp.asarray(slip_angle_rad, dtype=float)
        load = jnp.asarray(vertical_load_N, dtype=float)
        in_contact = load > 0.0
        load = jnp.where(in_contact, load, 0.0)
        slope, peak, shift_h, shift_v, curvature_base, curvature_camber = self._coefficients(
            load, jnp.asarray(camber_angle_rad, dtype=float)
        )
        alpha_y = alpha_iso + shift_h
        curvature = jnp.minimum(curvature_base * (1.0 - curvature_camber * jnp.sign(alpha_y)), 1.0)
        x = slope * alpha_y
        force_iso = peak * jnp.sin(self.PCY1 * jnp.arctan(x - curvature * (x - jnp.arctan(x)))) + shift_v
        return jnp.where(in_contact, force_iso, 0.0)

    def cornering_stiffness(self, vertical_load_N, camber_angle_rad=0.0):
        """Cornering stiffness C_α = dF_y/dα at α = 0 in N/rad (positive for a `.tir`-convention tyre).

        Closed form: with no horizontal shift (S_Hy = 0) this is the Magic Formula's B_y C_y D_y = −K_yα,
        −PKY1 F_z0 sin(2 atan(F_z/(PKY2 F_z0))) (1 − PKY3|γ|). With a shift the slope is taken at α_y = S_Hy:

            C_α = B_y C_y D_y cos(C_y atan Φ) (1 − E_y (1 − 1/(1 + (B_y S_Hy)²))) / (1 + Φ²),
            Φ = B_y S_Hy − E_y (B_y S_Hy − atan(B_y S_Hy)).

        Args:
            vertical_load_N: F_z in N (any shape); 0 for F_z <= 0.
            camber_angle_rad: γ in rad.

        Returns:
            C_α in N/rad.
        """
        self._check_arguments(vertical_load_N=(vertical_load_N, "N"), camber_angle_rad=(camber_angle_rad, "rad"))
        load = jnp.asarray(vertical_load_N, dtype=float)
        in_contact = load > 0.0
        load = jnp.where(in_contact, load, 0.0)
        slope, peak, shift_h, _, curvature_base, curvature_camber = self._coefficients(
            load, jnp.asarray(camber_angle_rad, dtype=float)
        )
        curvature = jnp.minimum(curvature_base * (1.0 - curvature_camber * jnp.sign(shift_h)), 1.0)
        x = slope * shift_h
        phi = x - curvature * (x - jnp.arctan(x))
        dphi_dx = 1.0 - curvature * (1.0 - 1.0 / (1.0 + x**2))
        # dF_y/dalpha = -dF_y,MF/dalpha_iso (alpha_iso = -alpha)
        stiffness = -peak * jnp.cos(self.PCY1 * jnp.arctan(phi)) * self.PCY1 * slope * dphi_dx / (1.0 + phi**2)
        return jnp.where(in_contact, stiffness, 0.0)

    def peak_force(self, vertical_load_N, camber_angle_rad=0.0):
        """Peak of the Magic Formula curve above its vertical shift, D_y = μ_y F_z, in N (0 for F_z <= 0)."""
        self._check_arguments(vertical_load_N=(vertical_load_N, "N"), camber_angle_rad=(camber_angle_rad, "rad"))
        load = jnp.asarray(vertical_load_N, dtype=float)
        in_contact = load > 0.0
        load = jnp.where(in_contact, load, 0.0)
        _, peak, _, _, _, _ = self._coefficients(load, jnp.asarray(camber_angle_rad, dtype=float))
        return jnp.where(in_contact, peak, 0.0)


def kinematic_slip_angle(lateral_slip_velocity, forward_speed):
    """Kinematic slip angle α_kin = −atan(v_sy/V_x) in rad (the library's sign: F_y has the sign of α).

    Args:
        lateral_slip_velocity: v_sy, lateral velocity of the contact point in wheel axes, m/s, positive left.
        forward_speed: V_x, forward speed of the wheel, m/s (> 0).
    """
    return -jnp.arctan2(jnp.asarray(lateral_slip_velocity, dtype=float), jnp.asarray(forward_speed, dtype=float))


def slip_angle_rate(slip_angle, lateral_slip_velocity, forward_speed, relaxation_length):
    """First-order relaxation of the slip angle, dα/dt = (V_x/σ_α)(α_kin − α), in rad/s.

    α_kin = −atan(v_sy/V_x) (`kinematic_slip_angle`); Pacejka 2012, Sec. 7.2.2. The time constant is σ_α/V_x:
    after a step in α_kin, α covers 63 % of it in a travelled distance σ_α.

    Args:
        slip_angle: the relaxed slip angle α, rad.
        lateral_slip_velocity: v_sy, contact-point lateral velocity in wheel axes, m/s, positive left.
        forward_speed: V_x, m/s (> 0; at V_x -> 0 the rate vanishes and α freezes).
        relaxation_length: σ_α, m (> 0), e.g. `tyre.relaxation_length`.

    Returns:
        dα/dt in rad/s.
    """
    # sigma = 0 would give an infinite rate (inf or NaN): refused when concrete
    check_positive("relaxation_length", relaxation_length, "m")
    speed = jnp.asarray(forward_speed, dtype=float)
    return speed / relaxation_length * (kinematic_slip_angle(lateral_slip_velocity, speed) - slip_angle)


def default_tyre() -> MagicFormulaTyre:
    """A 235/85 R16 off-road radial (the Land Rover Defender 110's size), MF 5.2 lateral coefficients.

    Sources and assumptions:

    - FNOMIN = 7000 N: about a quarter of the Defender 110's gross vehicle mass (3050 kg x g / 4 = 7.48 kN;
      Land Rover's specification, docs/references.md), rounded down (assumption).
    - Shape: PCY1 = 1.3223, PDY1 = 1.0141, PDY2 = −0.12274, PEY1 = −0.63772, PEY2 = −0.050782, PKY2 = 1.7999,
      PTY1 = 1.9, PTY2 = 2.25: Project Chrono's PAC2002 file for the UAZ 452 bus's 225/75 R16 off-road tyre
      (`data/vehicle/uaz/tire/UAZBUS_Pac02Tire.tir`, BSD-3; Chrono scales its passenger-car template to that
      size with LFZO). No measured MF set for a 235/85 R16 was found.
    - PKY1 = −10.12: fitted so that the cornering stiffness at F_z0 is Gillespie's radial-tyre cornering
      coefficient, 0.15 per degree of the load (8.59 /rad): −PKY1 sin(2 atan(1/PKY2)) = 8.59, i.e. C_α(F_z0)
      = 60.2 kN/rad. (Chrono's template, 19.8 x 0.85 = 16.8 /rad, is a passenger-car value.)
    - Shifts and camber terms zero: a symmetric tyre.
    - relaxation_length = 0.568 m: the MF 5.2 σ_α = PTY1 sin(2 atan(1/PTY2)) R_0 at F_z0 with the template's
      PTY1, PTY2 and the 235/85 R16's R_0 = 0.403 m.
    """
    tyre = MagicFormulaTyre()
    tyre.validate()
    return tyre


# ----- .tir tyre property files -------------------------------------------------------------------------

#: Lateral pure-slip keys read from [LATERAL_COEFFICIENTS]; the first five are required.
_REQUIRED_LATERAL = ("PCY1", "PDY1", "PEY1", "PKY1", "PKY2")
_OPTIONAL_LATERAL = (
    "PDY2",
    "PDY3",
    "PEY2",
    "PEY3",
    "PEY4",
    "PKY3",
    "PHY1",
    "PHY2",
    "PHY3",
    "PVY1",
    "PVY2",
    "PVY3",
    "PVY4",
)
#: MF 6.x lateral terms this model does not have: read, and a warning if they would change the force.
_UNMODELLED_LATERAL = {
    "PKY4": 2.0,
    "PKY5": 0.0,
    "PKY6": 0.0,
    "PKY7": 0.0,
    "PEY5": 0.0,
    "PPY1": 0.0,
    "PPY2": 0.0,
    "PPY3": 0.0,
    "PPY4": 0.0,
    "PPY5": 0.0,
}
#: MF 5.2 user scaling factors that act on the lateral pure-slip force (Pacejka 2012, Sec. 4.3.2), default 1.
_SCALING = ("LFZO", "LCY", "LMUY", "LEY", "LKY", "LHY", "LVY", "LGAY", "LSGAL")
#: Sections whose KEY = value lines are parsed strictly; every other section is skipped.
_READ_SECTIONS = ("UNITS", "MODEL", "DIMENSION", "VERTICAL", "SCALING_COEFFICIENTS", "LATERAL_COEFFICIENTS")
_LENGTH_UNITS = {
    "meter": 1.0,
    "metre": 1.0,
    "m": 1.0,
    "millimeter": 1e-3,
    "millimetre": 1e-3,
    "mm": 1e-3,
    "centimeter": 1e-2,
    "centimetre": 1e-2,
    "cm": 1e-2,
}
_FORCE_UNITS = {"newton": 1.0, "n": 1.0, "kilonewton": 1e3, "kn": 1e3}
_ANGLE_UNITS = ("radian", "radians", "rad")
#: Generous bounds on a road vehicle tyre's nominal load (N) and unloaded radius (m), after the [UNITS] conversion:
#: outside them the file's FORCE or LENGTH unit most likely does not match its numbers (a warning, not an error).
_PLAUSIBLE_NOMINAL_LOAD = (100.0, 1e6)  # N
_PLAUSIBLE_UNLOADED_RADIUS = (0.05, 5.0)  # m

_SECTION_LINE = re.compile(r"^\[\s*([A-Za-z0-9_]+)\s*\]\s*(?:[$!].*)?$")
_KEY_LINE = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)\s*=\s*(.*)$")
_CONTROL_BYTES = re.compile(rb"[\x00-\x08\x0b\x0e-\x1f\x7f]")
_FORTRAN_EXPONENT = re.compile(r"^([+-]?(?:\d+\.?\d*|\.\d+))[dD]([+-]?\d+)$")


class _Entry(NamedTuple):
    text: str  # the value without quotes or comment
    quoted: bool
    line: int
    section: str


def _split_value(raw: str) -> tuple[str, bool] | None:
    """The value of a `KEY = value $comment` line: (text, quoted), or None if it is malformed."""
    raw = raw.strip()
    if raw[:1] in ("'", '"'):
        end = raw.find(raw[0], 1)
        if end < 0:
            return None
        rest = raw[end + 1 :].strip()
        if rest and rest[0] not in "$!":
            return None
        return raw[1:end], True
    for marker in ("$", "!"):
        if marker in raw:
            raw = raw[: raw.index(marker)]
    text = raw.strip()
    return (text, False) if text else None


def _parse_tir(file: str) -> dict[str, _Entry]:
    if file == "None":
        raise TypeError("path = None is not a file name: expected the .tir file's path")
    data = Path(file).read_bytes()
    control = _CONTROL_BYTES.search(data)
    if control:
        raise ValueError(
            f"{file}: binary data (byte 0x{control.group()[0]:02x} at offset {control.start()}), not "
            "a .tir tyre property file"
        )
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        text = data.decode("latin-1")  # accented comments in older files
    entries: dict[str, _Entry] = {}
    section = None
    sections_seen = 0
    for number, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not stripped or stripped[0] in "$!#":
            continue
        header = _SECTION_LINE.match(stripped)
        if header:
            section = header.group(1).upper()
            sections_seen += 1
            continue
        if section not in _READ_SECTIONS:
            continue  # unknown sections (and their tables) are ignored
        match = _KEY_LINE.match(stripped)
        value = _split_value(match.group(2)) if match else None
        if value is None:
            raise ValueError(
                f"{file}, line {number}: malformed line in [{section}] (expected KEY = value "
                f"$comment): {stripped[:60]!r}"
            )
        key = match.group(1).upper()
        if key in entries:
            first = entries[key]
            raise ValueError(
                f"{file}, line {number}, key {key}: duplicate key (first given on line {first.line} "
                f"in [{first.section}])"
            )
        entries[key] = _Entry(value[0], value[1], number, section)
    if sections_seen == 0:
        raise ValueError(f"{file}: no [SECTION] header found, not a .tir tyre property file")
    return entries


def _number(file: str, entries: dict[str, _Entry], key: str, default: float | None = None) -> float:
    entry = entries.get(key)
    if entry is None:
        if default is None:
            raise ValueError(
                f"{file}: missing required key {key} (section [LATERAL_COEFFICIENTS] or "
                "[VERTICAL] of the MF 5.2 / PAC2002 format)"
            )
        return default
    text = entry.text
    fortran = _FORTRAN_EXPONENT.match(text)
    if fortran:
        text = f"{fortran.group(1)}e{fortran.group(2)}"
    try:
        value = float(text) if not entry.quoted else None
    except ValueError:
        value = None
    if value is None or not math.isfinite(value):
        raise ValueError(f"{file}, line {entry.line}, key {key}: value {entry.text!r} is not a finite number")
    return value


def _unit_factor(file: str, entries: dict[str, _Entry], key: str, table: dict[str, float] | tuple[str, ...]):
    entry = entries.get(key)
    if entry is None:
        return 1.0
    name = entry.text.strip().lower()
    if isinstance(table, tuple):
        if name in table:
            return 1.0
        allowed = ", ".join(repr(u) for u in table)
    else:
        if name in table:
            return table[name]
        allowed = ", ".join(repr(u) for u in table)
    raise ValueError(f"{file}, line {entry.line}, key {key}: unit {entry.text!r} is not supported (allowed: {allowed})")


def _warn_implausible(file, entries, key, value, unit_key, factor, si_unit, bounds) -> None:
    """Warn when a converted FNOMIN or UNLOADED_RADIUS is implausible for a road vehicle tyre: the [UNITS] entry
    `unit_key` most likely does not match the file's numbers."""
    converted = value * factor
    low, high = bounds
    if not converted > 0.0 or low <= converted <= high:
        return  # in the plausible range, or refused elsewhere (FNOMIN <= 0 by validate)
    unit = entries[unit_key].text if unit_key in entries else "not given (SI)"
    warnings.warn(
        f"{file}, line {entries[key].line}: {key} = {value!r} with [UNITS] {unit_key} = {unit!r} is "
        f"{converted:g} {si_unit}, implausible for a road vehicle tyre (expected {low:g} to {high:g} {si_unit}): "
        f"check that {unit_key} matches the file's numbers",
        stacklevel=3,
    )


def read_tir(path: str | os.PathLike, *, relaxation_length: float | None = None) -> MagicFormulaTyre:
    """Read the lateral pure-slip Magic Formula of a `.tir` tyre property file (MF 5.2 / PAC2002 subset).

    Format (the TYDEX / MF-Tyre property file of Adams, Chrono and MATLAB): `[SECTION]` headers, `KEY = value`
    lines with an optional `$comment`, quoted strings, comment lines starting with `$` or `!`. Read:

    - [UNITS] LENGTH (meter, mm, cm), FORCE (newton, kN), ANGLE (radian only); a warning when the converted FNOMIN
      (outside 100 N to 1e6 N) or UNLOADED_RADIUS (outside 0.05 m to 5 m) is implausible for a road vehicle tyre,
      the sign of a unit that does not match the numbers;
    - [VERTICAL] FNOMIN (required);
    - [DIMENSION] UNLOADED_RADIUS (for the relaxation length);
    - [LATERAL_COEFFICIENTS] PCY1, PDY1, PEY1, PKY1, PKY2 (required), PDY2, PDY3, PEY2..PEY4, PKY3, PHY1..PHY3,
      PVY1..PVY4 (default 0), PTY1, PTY2 (relaxation);
    - [SCALING_COEFFICIENTS] LFZO, LCY, LMUY, LEY, LKY, LHY, LVY, LGAY, LSGAL (default 1), folded into the
      coefficients: F_z0 = FNOMIN LFZO, PCY1 LCY, PDY1,2 LMUY, PEY1,2 LEY, PKY1 LKY, PHY1,2 LHY, PVY1,2 LVY LMUY,
      the camber terms with γ LGAY (Pacejka 2012, Sec. 4.3.2).

    Unknown sections and keys are ignored; MF 6.x terms the model lacks (PKY4 ≠ 2, PKY5..7, PEY5, PPY1..5)
    give a warning. TYRESIDE is not applied (the file is evaluated as measured).

    The relaxation length is σ_α = PTY1 sin(2 atan(1/PTY2)) R_0 LFZO LSGAL, the MF 5.2 value at F_z = F_z0;
    `relaxation_length` (m) overrides it (and is required if PTY1, PTY2 or UNLOADED_RADIUS are missing).

    Args:
        path: the `.tir` file.
        relaxation_length: σ_α in m, instead of the file's PTY1/PTY2.

    Returns:
        A validated `MagicFormulaTyre`.

    Raises:
        ValueError: naming the file, line and key for a binary file, a malformed line, a duplicate key, a
            missing required coefficient, a non-numeric value, an unsupported unit, or coefficients outside
            the model's domain.
    """
    if relaxation_length is not None:
        check_positive("relaxation_length", relaxation_length, "m", shape=())
    file = str(path)
    entries = _parse_tir(file)
    length = _unit_factor(file, entries, "LENGTH", _LENGTH_UNITS)
    force = _unit_factor(file, entries, "FORCE", _FORCE_UNITS)
    _unit_factor(file, entries, "ANGLE", _ANGLE_UNITS)

    def number(key, default=None):
        return _number(file, entries, key, default)

    scale = {key: number(key, 1.0) for key in _SCALING}
    # the scaling factors of the load, friction, shape, stiffness and relaxation length must be positive (a zero
    # would be reported later as the coefficient it multiplies); the shifts' and curvature's may be 0
    for key in ("LFZO", "LCY", "LMUY", "LKY", "LSGAL"):
        if not scale[key] > 0.0:
            raise ValueError(
                f"{file}, line {entries[key].line}, key {key}: value {scale[key]!r} is outside the allowed range "
                "(0, inf)"
            )
    coefficients = {key: number(key) for key in _REQUIRED_LATERAL}
    coefficients.update({key: number(key, 0.0) for key in _OPTIONAL_LATERAL})
    nominal = number("FNOMIN") * force
    _warn_implausible(file, entries, "FNOMIN", number("FNOMIN"), "FORCE", force, "N", _PLAUSIBLE_NOMINAL_LOAD)
    if "UNLOADED_RADIUS" in entries:
        try:  # read for the relaxation length only: malformed, it is reported there (if it is needed)
            unloaded_radius = number("UNLOADED_RADIUS")
        except ValueError:
            unloaded_radius = None
        if unloaded_radius is not None:
            _warn_implausible(
                file, entries, "UNLOADED_RADIUS", unloaded_radius, "LENGTH", length, "m", _PLAUSIBLE_UNLOADED_RADIUS
            )
    for key, neutral in _UNMODELLED_LATERAL.items():
        if key in entries and number(key) != neutral:
            warnings.warn(
                f"{file}, line {entries[key].line}: {key} = {number(key)!r} is an MF 6.x term that "
                f"hpsjax.tyre does not model (it is treated as {neutral!r})",
                stacklevel=2,
            )

    lateral = dict(coefficients)
    lateral["PCY1"] *= scale["LCY"]
    lateral["PDY1"] *= scale["LMUY"]
    lateral["PDY2"] *= scale["LMUY"]
    lateral["PEY1"] *= scale["LEY"]
    lateral["PEY2"] *= scale["LEY"]
    lateral["PKY1"] *= scale["LKY"]
    lateral["PHY1"] *= scale["LHY"]
    lateral["PHY2"] *= scale["LHY"]
    lateral["PVY1"] *= scale["LVY"] * scale["LMUY"]
    lateral["PVY2"] *= scale["LVY"] * scale["LMUY"]
    lateral["PDY3"] *= scale["LGAY"] ** 2
    for key in ("PEY4", "PKY3", "PHY3"):
        lateral[key] *= scale["LGAY"]
    lateral["PVY3"] *= scale["LGAY"] * scale["LMUY"]
    lateral["PVY4"] *= scale["LGAY"] * scale["LMUY"]

    if relaxation_length is None:
        missing = [key for key in ("PTY1", "PTY2", "UNLOADED_RADIUS") if key not in entries]
        if missing:
            raise ValueError(
                f"{file}: missing {', '.join(missing)} for the relaxation length; give "
                "read_tir(..., relaxation_length=...) in m instead"
            )
        pty1, pty2 = number("PTY1"), number("PTY2")
        radius = number("UNLOADED_RADIUS") * length
        if pty2 <= 0.0:
            raise ValueError(
                f"{file}, line {entries['PTY2'].line}, key PTY2: value {pty2!r} is outside the "
                "allowed range (0, inf); give read_tir(..., relaxation_length=...) in m instead"
            )
        relaxation_length = pty1 * math.sin(2.0 * math.atan(1.0 / pty2)) * radius * scale["LFZO"] * scale["LSGAL"]
        if not relaxation_length > 0.0:
            raise ValueError(
                f"{file}, line {entries['PTY1'].line}, key PTY1: relaxation length "
                f"{relaxation_length!r} m from PTY1, PTY2, UNLOADED_RADIUS is outside the allowed "
                "range (0, inf) m"
            )

    tyre = MagicFormulaTyre(
        FNOMIN=nominal * scale["LFZO"],
        relaxation_length=float(relaxation_length),
        **{key: float(value) for key, value in lateral.items()},
    )
    try:
        tyre.validate()
    except ValueError as error:
        name = str(error).split(" ", 1)[0]
        where = f", line {entries[name].line}, key {name}" if name in entries else ""
        raise ValueError(f"{file}{where}: {error}") from None
    return tyre


def write_tir(
    tyre: MagicFormulaTyre,
    path: str | os.PathLike,
    *,
    unloaded_radius: float = DEFENDER_TYRE_UNLOADED_RADIUS,
    comment: str = "written by hpsjax.tyre.write_tir",
) -> None:
    """Write the tyre as a minimal MF 5.2 (PAC2002) `.tir` file that `read_tir` reads back exactly.

    The relaxation length is written as PTY2 = 2.25 and PTY1 = σ_α/(sin(2 atan(1/PTY2)) R_0) with R_0 the
    given unloaded radius (m); scaling factors are all 1.
    """
    if not isinstance(tyre, MagicFormulaTyre):
        raise TypeError(f"tyre = {tyre!r:.60} is not an hpsjax.tyre.MagicFormulaTyre")
    tyre.validate()
    check_positive("unloaded_radius", unloaded_radius, "m")
    pty2 = 2.25
    pty1 = float(tyre.relaxation_length) / (math.sin(2.0 * math.atan(1.0 / pty2)) * unloaded_radius)
    descriptions = {
        "PCY1": "Shape factor Cfy for lateral forces",
        "PDY1": "Lateral friction Muy",
        "PDY2": "Variation of friction Muy with load",
        "PDY3": "Variation of friction Muy with squared camber",
        "PEY1": "Lateral curvature Efy at Fznom",
        "PEY2": "Variation of curvature Efy with load",
        "PEY3": "Zero order camber dependency of curvature Efy",
        "PEY4": "Variation of curvature Efy with camber",
        "PKY1": "Maximum value of stiffness Kfy/Fznom",
        "PKY2": "Load at which Kfy reaches maximum value",
        "PKY3": "Variation of Kfy/Fznom with camber",
        "PHY1": "Horizontal shift Shy at Fznom",
        "PHY2": "Variation of shift Shy with load",
        "PHY3": "Variation of shift Shy with camber",
        "PVY1": "Vertical shift in Svy/Fz at Fznom",
        "PVY2": "Variation of shift Svy/Fz with load",
        "PVY3": "Variation of shift Svy/Fz with camber",
        "PVY4": "Variation of shift Svy/Fz with camber and load",
    }
    lines = [
        "[MDI_HEADER]",
        "FILE_TYPE                = 'tir'",
        "FILE_VERSION             = 3.0",
        "FILE_FORMAT              = 'ASCII'",
        f"$ {comment}",
        "$-----------------------------------------------------------------units",
        "[UNITS]",
        "LENGTH                   = 'meter'",
        "FORCE                    = 'newton'",
        "ANGLE                    = 'radian'",
        "MASS                     = 'kg'",
        "TIME                     = 'second'",
        "$-----------------------------------------------------------------model",
        "[MODEL]",
        "PROPERTY_FILE_FORMAT     = 'PAC2002'",
        "$------------------------------------------------------------dimensions",
        "[DIMENSION]",
        f"UNLOADED_RADIUS          = {unloaded_radius!r:<20} $Free tyre radius",
        "$--------------------------------------------------------------vertical",
        "[VERTICAL]",
        f"FNOMIN                   = {float(tyre.FNOMIN)!r:<20} $Nominal wheel load",
        "$---------------------------------------------------------------lateral",
        "[LATERAL_COEFFICIENTS]",
    ]
    for key, text in descriptions.items():
        lines.append(f"{key:<24} = {float(getattr(tyre, key))!r:<20} ${text}")
    lines.append(f"{'PTY1':<24} = {pty1!r:<20} $Peak value of relaxation length SigAlp0/R0")
    lines.append(f"{'PTY2':<24} = {pty2!r:<20} $Value of Fz/Fznom where SigAlp0 is extreme")
    Path(path).write_text("\n".join(lines) + "\n", encoding="utf-8")


__all__ = ["MagicFormulaTyre", "default_tyre", "kinematic_slip_angle", "read_tir", "slip_angle_rate", "write_tir"]
