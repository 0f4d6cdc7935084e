"""Warnings about a design that a user must know: each one a sentence with the numbers.

- tyre lift-off (which wheel, for how long) and end-stop contact (which stop, how long, peak force) in the
  study's run;
- an optimum at a bound of the box (the best design may lie outside it);
- a static damping ratio or body natural frequency outside the usual range;
- a setting that masks a design variable (valve 3 closed for accumulator 2 or damper 2; a bypass valve that
  carries most of a damper's flow, so that the damper's coefficient hardly changes the branch);
- Monte Carlo loads that leave the range in which the charge (fixed at the nominal load) gives a valid static
  state (static or full-stroke pressure above the limit, the static position beyond an end stop).

Usual ranges (Gillespie, *Fundamentals of Vehicle Dynamics*, SAE 1992, ch. 5-6: passenger cars have body bounce
frequencies of 1-1.5 Hz and damping ratios of 0.2-0.4; off-road and heavy vehicles lie somewhat outside): the
checks use the wider bands `USUAL_DAMPING_RATIO` and `USUAL_NATURAL_FREQUENCY`.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from hpsjax.design.loads import static_response
from hpsjax.design.study import Study, contact_statistics, full_stroke_pressure, strut_states
from hpsjax.full_vehicle import CORNERS, FullVehicle
from hpsjax.strut import equivalent_damping

USUAL_DAMPING_RATIO = (0.15, 0.6)
USUAL_NATURAL_FREQUENCY = (0.8, 2.5)  # Hz
BOUND_FRACTION = 0.01  # an optimum within 1 % of the box (on the variable's scale) of a bound is "at" it
#: a damper is masked when the strut's damping spans less than this fraction of its coefficient's span (log scale)
MASKED_SPAN = 1 / 3


def _wheels(vehicle) -> list[str]:
    names = getattr(vehicle, "wheel_names", None)
    if names is not None:
        return list(names)
    if isinstance(vehicle, FullVehicle):
        return [f"the {corner}" for corner in CORNERS]
    return {1: ["the"], 2: ["the left", "the right"]}.get(
        vehicle.n_struts, [f"wheel {i + 1}'s" for i in range(vehicle.n_struts)]
    )


def _contact_sentences(a: dict, duration: float, wheels: list[str]) -> list[str]:
    out = []
    for i, wheel in enumerate(wheels):
        total = float(a["liftoff_time"][i])
        if total > 0:
            out.append(
                f"tyre lift-off: {wheel} tyre leaves the ground for {total:.3g} s in all "
                f"({100 * total / duration:.1f} % of the {duration:.3g} s run, {int(a['liftoff_episodes'][i])} "
                f"time(s)); minimum tyre force {float(a['min_tyre_force_per_wheel'][i]):.0f} N"
            )
        for side in ("bump", "rebound"):
            total = float(a[f"{side}_stop_time"][i])
            if total > 0:
                out.append(
                    f"end-stop contact: the {side} stop of {wheel} strut is engaged for {total:.3g} s "
                    f"({100 * total / duration:.1f} % of the run), peak force "
                    f"{float(a[f'peak_{side}_stop_force'][i]) / 1e3:.3g} kN"
                )
    return out


_CONTACT_KEYS = (
    "liftoff_time",
    "liftoff_episodes",
    "min_tyre_force_per_wheel",
    "bump_stop_time",
    "rebound_stop_time",
    "peak_bump_stop_force",
    "peak_rebound_stop_force",
)


def run_warnings(study: Study, design: dict, aux: dict | None = None) -> list[str]:
    """Tyre lift-off and end-stop contact in the study's run of `design`, from `Study.evaluate`'s `aux` (evaluated
    here when not given)."""
    if aux is None:
        aux = jax.jit(study.evaluate)(design)[1]
    a = {k: np.atleast_1d(np.asarray(aux[k])) for k in _CONTACT_KEYS}
    return _contact_sentences(a, study.duration, _wheels(study.vehicle))


def trajectory_warnings(trajectory, dt: float, vehicle) -> list[str]:
    """Tyre lift-off and end-stop contact in a simulated trajectory of `vehicle` (one run, not a batch): the
    sentences of `run_warnings`, for `hpsjax simulate` and any user of `hpsjax.simulate`."""
    history = {k: np.asarray(trajectory.history[k]) for k in ("tyre_force", "end_stop_force")}
    a = {k: np.atleast_1d(np.asarray(v)) for k, v in contact_statistics(history, dt).items()}
    return _contact_sentences(a, dt * history["tyre_force"].shape[-1], _wheels(vehicle))


def bound_warnings(study: Study, design: dict) -> list[str]:
    """An optimum at (within `BOUND_FRACTION` of) a bound of the box."""
    out = []
    for v in study.variables:
        x = float(design[v.key])
        r = float(v.fraction(x))
        if r <= BOUND_FRACTION or r >= 1 - BOUND_FRACTION:
            side, bound = ("lower", v.lower) if r <= BOUND_FRACTION else ("upper", v.upper)
            advice = (
                f"the bound is physical ({v.reason})"
                if v.reason
                else "the best design may lie outside the box: widen it"
            )
            out.append(
                f"optimum at the {side} bound of {v.key}: {x:.4g} (bound {bound:.4g}, {v.scale} scale); {advice}"
            )
    return out


def static_warnings(study: Study, design: dict) -> list[str]:
    """A static damping ratio or body natural frequency outside the usual range, at the nominal load (on the full
    vehicle for the front and the rear struts, which carry different loads)."""
    struts = {"": 0} if study.vehicle.n_struts < 4 else {"front ": 0, "rear ": 2}
    out = []
    for axle, index in struts.items():
        s = {k: float(v) for k, v in jax.jit(lambda d, i=index: static_response(study, d, strut=i))(design).items()}
        lo, hi = USUAL_DAMPING_RATIO
        if not lo <= s["damping_ratio"] <= hi:
            out.append(
                f"{axle}static damping ratio {s['damping_ratio']:.3f} is outside the usual range {lo}-{hi} (damping "
                f"{s['damping']:.0f} N s/m on a spring of {s['spring_stiffness'] / 1e3:.1f} kN/m carrying "
                f"{s['sprung_mass_per_strut']:.0f} kg per strut)"
            )
        lo, hi = USUAL_NATURAL_FREQUENCY
        if not lo <= s["natural_frequency"] <= hi:
            out.append(
                f"{axle}body natural frequency {s['natural_frequency']:.2f} Hz is outside the usual range {lo}-{hi} "
                f"Hz (spring {s['spring_stiffness'] / 1e3:.1f} kN/m in series with the tyre, "
                f"{s['sprung_mass_per_strut']:.0f} kg per strut)"
            )
    return out


def masking_warnings(study: Study, design: dict) -> list[str]:
    """Settings that leave a design variable (nearly) without effect."""
    strut = study.apply(design)
    valve3 = 0.0 if strut.single_accumulator else float(strut.valve3_open)
    bypass = np.broadcast_to(np.asarray(strut.bypass_valves_open, dtype=float), (2,))
    bypass_c = np.broadcast_to(np.asarray(strut.bypass_coefficients, dtype=float), (2,))
    out = []
    for v in study.variables:
        segments = v.segments
        if segments[0] != "strut" or len(segments) != 3:
            continue
        _, field, index = segments
        if field in ("accumulator_volumes", "damper_coefficients") and index == 1 and valve3 == 0.0:
            what = "accumulator 2" if field == "accumulator_volumes" else "damper 2"
            out.append(
                f"{v.key} has no effect: valve 3 is closed in this setting (valve3_open = 0"
                f"{', one-accumulator strut' if strut.single_accumulator else ''}), which isolates {what}"
            )
        elif field == "damper_coefficients" and bypass[index] > 0:
            low, high = (float(equivalent_damping(study.apply({**design, v.key: x}))) for x in (v.lower, v.upper))
            span = np.log(high / low) / np.log(v.upper / v.lower)
            if span < MASKED_SPAN:
                out.append(
                    f"bypass valve {index + 1} (open {bypass[index]:.2g}, {bypass_c[index]:.0f} N s/m) is in "
                    f"parallel with damper {index + 1}: over {v.key}'s range {v.lower:.0f}-{v.upper:.0f} N s/m "
                    f"the strut's damping only changes from {low:.0f} to {high:.0f} N s/m, so damper "
                    f"{index + 1} has little effect (close the bypass valve in this setting or raise "
                    f"bypass_coefficients[{index}])"
                )
    return out


def load_warnings(study: Study, design: dict, sprung_masses) -> list[str]:
    """Loads at which the charge, fixed at the nominal load, gives no valid static state: the static or the
    full-stroke gas pressure above the limit, or the static position beyond an end stop (without levelling)."""
    masses = np.asarray(sprung_masses, dtype=float)
    c = study.constraints

    def statics(m):
        struts, ch = strut_states(*study.configure(design, m))
        return ch.static_pressure, jax.vmap(full_stroke_pressure)(struts, ch), ch.static_offset

    # every strut (the full vehicle's axles carry different loads): the worst one counts at each load
    p, p_stroke, offset = (np.asarray(x) for x in jax.jit(jax.vmap(statics))(jnp.asarray(masses)))
    p, p_stroke = p.max(axis=-1), p_stroke.max(axis=-1)
    sink, lift = offset.max(axis=-1), offset.min(axis=-1)
    strut = study.apply(design)
    margin = 0.0 if c.travel_margin is None else c.travel_margin
    checks = []
    if c.peak_gas_pressure is not None:
        limit = c.peak_gas_pressure
        checks.append(
            (p > limit, f"static gas pressure above the {limit / 1e6:.3g} MPa limit (up to {p.max() / 1e6:.3g} MPa)")
        )
        if c.full_stroke:
            # beyond 95 % of the gas volume swept `full_stroke_pressure` is a linear continuation, not a pressure
            worst = (
                "the gas is all but used up over the stroke"
                if p_stroke.max() > 10 * limit
                else f"up to {p_stroke.max() / 1e6:.3g} MPa"
            )
            checks.append(
                (p_stroke > limit, f"full-stroke gas pressure above the {limit / 1e6:.3g} MPa limit ({worst})")
            )
    checks.append(
        (
            sink > float(np.min(strut.bump_travel)) - margin,
            f"static position within {margin * 1e3:.3g} mm of the bump stop (offset up to {sink.max() * 1e3:.3g} mm)",
        )
    )
    checks.append(
        (
            -lift > float(np.min(strut.rebound_travel)) - margin,
            f"static position within {margin * 1e3:.3g} mm "
            f"of the rebound stop (offset down to {lift.min() * 1e3:.3g} mm)",
        )
    )
    out = []
    for bad, what in checks:
        if bad.any():
            out.append(
                f"{int(bad.sum())} of {masses.size} Monte Carlo loads (sprung mass {masses[bad].min():.0f}-"
                f"{masses[bad].max():.0f} kg) leave the charge's valid range: {what}; the charge was set at "
                f"the nominal {_nominal(study):.0f} kg"
            )
    return out


def _nominal(study: Study) -> float:
    v = study.vehicle
    return float(v.sprung_mass if v.nominal_sprung_mass is None else v.nominal_sprung_mass)


def design_warnings(study: Study, design: dict, aux: dict | None = None) -> list[str]:
    """All warnings about one design of a study except the load ones (`load_warnings` takes the loads); `aux`
    from `Study.evaluate` at the design saves a simulation."""
    return (
        run_warnings(study, design, aux)
        + bound_warnings(study, design)
        + static_warnings(study, design)
        + masking_warnings(study, design)
    )


__all__ = [
    "BOUND_FRACTION",
    "MASKED_SPAN",
    "USUAL_DAMPING_RATIO",
    "USUAL_NATURAL_FREQUENCY",
    "bound_warnings",
    "design_warnings",
    "load_warnings",
    "masking_warnings",
    "run_warnings",
    "static_warnings",
    "trajectory_warnings",
]
