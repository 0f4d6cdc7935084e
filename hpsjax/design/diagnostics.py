"""Warnings about a design that a user must know: each one a sentence with the numbers.

- tyre lift-off (which wheel, for how long) and end-stop contact (which stop, how long, peak force) in the
  study's run or any trajectory;
- leaving the models' validated envelope (gas pressure and temperature outside the gas models' validated range,
  body roll or pitch beyond the small-angle kinematics: near rollover), and, in a trajectory that keeps the
  cylinder pressure, a negative absolute oil pressure (cavitation, which the model does not represent);
- a run that is not finite or not physical from some step on (`hpsjax.simulation.first_fault`);
- an optimum at a bound of the box (the best design may lie outside it);
- a static damping ratio or body natural frequency outside the usual range;
- a setting that masks a design variable (valve 3 closed for accumulator 2 or damper 2; a bypass valve that
  carries most of a damper's flow, so that the damper's coefficient hardly changes the branch);
- Monte Carlo loads that leave the range in which the charge (fixed at the nominal load) gives a valid static
  state (static or full-stroke pressure above the limit, the static position near or beyond an end stop), loads
  at which the study's time step is beyond RK4's stability limit (`hpsjax.simulation.time_step_limits`), and
  loads whose run diverged (a non-finite metric).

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
from hpsjax.design.variables import physical_limit
from hpsjax.full_vehicle import CORNERS, FullVehicle
from hpsjax.simulation import FAST_MODES, first_fault, time_step_limits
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


_NOT_FINITE = "not finite (the run is not finite)"


def _number(value: float, scale: float, spec: str, unit: str) -> str:
    """`value / scale` formatted with its unit, or that it is not finite (a run that went NaN or inf)."""
    return f"{value / scale:{spec}} {unit}" if np.isfinite(value) else _NOT_FINITE


def _contact_sentences(a: dict, duration: float, wheels: list[str]) -> list[str]:
    out = []
    for i, wheel in enumerate(wheels):
        total = float(a["liftoff_time"][i]) if "liftoff_time" in a else 0.0
        if total > 0:
            out.append(
                f"tyre lift-off: {wheel} tyre leaves the ground for {total:.3g} s in all "
                f"({100 * total / duration:.1f} % of the {duration:.3g} s run, {int(a['liftoff_episodes'][i])} "
                f"time(s)); minimum tyre force {_number(float(a['min_tyre_force_per_wheel'][i]), 1.0, '.0f', 'N')}"
            )
        for side in ("bump", "rebound"):
            total = float(a[f"{side}_stop_time"][i]) if f"{side}_stop_time" in a else 0.0
            if total > 0:
                out.append(
                    f"end-stop contact: the {side} stop of {wheel} strut is engaged for {total:.3g} s "
                    f"({100 * total / duration:.1f} % of the run), peak force "
                    f"{_number(float(a[f'peak_{side}_stop_force'][i]), 1e3, '.3g', 'kN')}"
                )
    return out


def _cavitation_sentences(a: dict, duration: float, wheels: list[str]) -> list[str]:
    """A negative absolute cylinder pressure per strut (`contact_statistics`' cavitation keys, where given)."""
    if "cavitation_time" not in a:
        return []
    out = []
    for i, wheel in enumerate(wheels):
        total = float(a["cavitation_time"][i])
        if total > 0:
            force = a.get("strut_force_at_min_cylinder_pressure")
            there = "" if force is None else f" ({_number(float(force[i]), 1e3, '.3g', 'kN')} at the minimum)"
            out.append(
                f"oil cavitation: the cylinder pressure of {wheel} strut falls to "
                f"{_number(float(a['min_cylinder_pressure'][i]), 1e6, '.3g', 'MPa')} absolute at "
                f"t = {float(a['min_cylinder_pressure_time'][i]):.4g} s, below 0 for {total:.3g} s in all "
                f"({100 * total / duration:.1f} % of the run, {int(a['cavitation_episodes'][i])} time(s)): the "
                f"model has no cavitation, so the strut force there{there} is not physical (lower the rebound "
                "damping, a milder input or a higher static pressure)"
            )
    return out


def _envelope_sentences(a: dict) -> list[str]:
    """The envelope sentences (`ENVELOPE_*` thresholds, the command line's too): roll and pitch beyond the
    small-angle kinematics, gas pressure and temperature outside the gas models' validated range, from
    `contact_statistics`' envelope keys (those given)."""
    import math

    out = []
    angles = np.ravel(a.get("peak_body_angle", ()))
    for angle, motion in zip(angles, ("rolled", "pitched"), strict=False):
        angle = abs(float(angle))
        if angle > ENVELOPE_BODY_ANGLE:
            out.append(
                f"the body {motion} to {math.degrees(angle):.3g} degrees ({angle:.3g} rad), beyond the "
                f"{math.degrees(ENVELOPE_BODY_ANGLE):.3g} degrees to which the model's small-angle kinematics "
                "hold to 1 %: the results there are not physical (a vehicle rolling so far is near rollover)"
            )

    def extreme(key, reduce):
        return float(reduce(a[key])) if key in a else math.nan

    for quantity, (lower, upper), scale, unit in (
        ("pressure", ENVELOPE_PRESSURE, 1e6, "MPa"),
        ("temperature", ENVELOPE_TEMPERATURE, 1.0, "K"),
    ):
        peak = extreme(f"peak_gas_{quantity}_per_strut", np.max)
        low = extreme(f"min_gas_{quantity}_per_strut", np.min)
        if peak > upper:
            out.append(
                f"the gas {quantity} reached {peak / scale:.4g} {unit}, above the {upper / scale:g} {unit} to "
                "which the gas models are validated: the results there are extrapolated"
            )
        if low < lower:
            out.append(
                f"the gas {quantity} fell to {low / scale:.4g} {unit}, below the {lower / scale:g} {unit} to "
                "which the gas models are validated"
            )
    return out


# The gas models' validated envelope (BWR against the Span et al. 2000 reference equation; the gas engineer's
# docs/validation/gas-models.md): a run that leaves it gets a warning with the numbers.
ENVELOPE_PRESSURE = (0.05e6, 80e6)  # Pa
ENVELOPE_TEMPERATURE = (200.0, 500.0)  # K
# The roll plane and the full vehicle linearise the body's roll and pitch (sin x = x, cos x = 1): the error in the
# sines is about x^2/6, 1 % at 0.245 rad (14 degrees); a body that rolls further is also near rollover.
ENVELOPE_BODY_ANGLE = 0.245  # rad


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
    """The warnings of the study's run of `design`, from `Study.evaluate`'s `aux` (evaluated here when not given):
    leaving the models' validated envelope (`envelope_warnings`' sentences), tyre lift-off and end-stop contact.
    (The study keeps no cylinder pressure, so cavitation is `trajectory_warnings`' alone: simulate the design.)"""
    if aux is None:
        aux = jax.jit(study.evaluate)(design)[1]
    a = {k: np.atleast_1d(np.asarray(aux[k])) for k in _CONTACT_KEYS + _ENVELOPE_KEYS if k in aux}
    return _envelope_sentences(a) + _contact_sentences(a, study.duration, _wheels(study.vehicle))


#: the output histories the trajectory warnings read (those a trajectory keeps)
_HISTORY_KEYS = (
    "tyre_force",
    "end_stop_force",
    "cylinder_pressure",
    "strut_force",
    "gas_pressure",
    "gas_temperature",
    "body_position",
)
_ENVELOPE_KEYS = (
    "peak_body_angle",
    "min_gas_pressure_per_strut",
    "peak_gas_pressure_per_strut",
    "min_gas_temperature_per_strut",
    "peak_gas_temperature_per_strut",
)


def _sound_part(trajectory, dt: float) -> tuple[dict, list[str]]:
    """The kept histories up to the run's first fault (`first_fault`: a non-finite value, a gas volume <= 0, a
    valve opening outside [0, 1]), and a sentence naming the fault (none for a sound run)."""
    h = trajectory.history
    history = {k: np.asarray(h[k]) for k in _HISTORY_KEYS if k in h}
    if "commands" not in h:
        return history, []
    fault = first_fault(trajectory)
    if fault is None:
        return history, []
    step, what = fault
    steps = int(np.shape(h["commands"])[-1])
    kind = "not finite" if "non-finite" in what else "not physical"
    where = "at its end" if step >= steps else f"from t = {step * dt:.4g} s on (step {step} of {steps})"
    sentence = (
        f"the run is {kind} {where} ({what}): the warnings of this run are of its {step} steps before that, "
        "and its results after it are meaningless (a used-up gas charge: larger accumulator_volumes or a milder "
        "input; values growing from step to step: a smaller dt)"
    )
    return {k: v[..., :step] for k, v in history.items()}, [sentence]


def envelope_warnings(trajectory, dt: float, vehicle) -> list[str]:
    """Sentences with the numbers, one per way in which a run left the models' validated envelope: the gas
    models' pressure and temperature range and the small-angle kinematics of the body's roll and pitch (near
    rollover), with the thresholds `ENVELOPE_PRESSURE`, `ENVELOPE_TEMPERATURE`, `ENVELOPE_BODY_ANGLE`
    (the command line's too). From the histories the trajectory keeps (of its steps before a
    fault); one run, not a batch."""
    history, _ = _sound_part(trajectory, dt)
    history = {k: v for k, v in history.items() if k in ("gas_pressure", "gas_temperature", "body_position")}
    if any(v.shape[-1] == 0 for v in history.values()):  # a fault at the first step
        return []
    stats = contact_statistics(history, dt)
    return _envelope_sentences({k: np.atleast_1d(np.asarray(v)) for k, v in stats.items()})


def trajectory_warnings(trajectory, dt: float, vehicle) -> list[str]:
    """Every warning of a simulated trajectory of `vehicle` (one run, not a batch), each a sentence with the
    numbers: a fault (the run not finite or not physical from some step on: the others are then of the steps
    before it), leaving the validated envelope (`envelope_warnings`), tyre lift-off and end-stop contact (the
    sentences of `run_warnings`) and oil cavitation (a negative absolute cylinder pressure, where the trajectory
    keeps it): for `hpsjax simulate` and any user of `hpsjax.simulate`."""
    history, fault = _sound_part(trajectory, dt)
    if not history or any(v.shape[-1] == 0 for v in history.values()):  # nothing kept, or a fault at the start
        return fault
    a = {k: np.atleast_1d(np.asarray(v)) for k, v in contact_statistics(history, dt).items()}
    duration = dt * np.shape(trajectory.history["commands" if "commands" in trajectory.history else "tyre_force"])[-1]
    wheels = _wheels(vehicle)
    return (
        fault
        + _envelope_sentences(a)
        + _contact_sentences(a, duration, wheels)
        + _cavitation_sentences(a, duration, wheels)
    )


def bound_warnings(study: Study, design: dict) -> list[str]:
    """An optimum at (within `BOUND_FRACTION` of) a bound of the box."""
    out = []
    for v in study.variables:
        x = float(design[v.key])
        r = float(v.fraction(x))
        if r <= BOUND_FRACTION or r >= 1 - BOUND_FRACTION:
            side, bound = ("lower", v.lower) if r <= BOUND_FRACTION else ("upper", v.upper)
            limit = physical_limit(v, side)
            if limit is not None:  # e.g. a valve fully open: there is nothing beyond it
                advice = f"the optimum is at the physical limit ({limit}): no wider box holds a better design"
            elif v.reason:
                advice = f"the bound is physical ({v.reason})"
            else:
                advice = "the best design may lie outside the box: widen it"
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


def load_warnings(study: Study, design: dict, sprung_masses, sweep: dict | None = None) -> list[str]:
    """Loads at which the charge, fixed at the nominal load, gives no valid static state: the static or the
    full-stroke gas pressure above the limit, or the static position near or beyond an end stop (without
    levelling); loads at which the study's time step is beyond RK4's stability limit of a fast mode
    (`hpsjax.simulation.time_step_limits` at each load: `simulate` refuses such a run, but the vmapped study
    cannot, so its results there are numerical divergence); and, given `sweep` (`load_sweep`'s result at these
    loads), the loads whose run diverged (a non-finite metric or objective)."""
    masses = np.asarray(sprung_masses, dtype=float)
    c = study.constraints

    def statics(m):
        vehicle, strut = study.configure(design, m)
        struts, ch = strut_states(vehicle, strut)
        limits = time_step_limits(vehicle, strut)
        return ch.static_pressure, jax.vmap(full_stroke_pressure)(struts, ch), ch.static_offset, limits

    # every strut (the full vehicle's axles carry different loads): the worst one counts at each load
    p, p_stroke, offset, limits = jax.tree_util.tree_map(np.asarray, jax.jit(jax.vmap(statics))(jnp.asarray(masses)))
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
    bump, rebound = float(np.min(strut.bump_travel)), float(np.min(strut.rebound_travel))
    for side, travel, offsets in (("bump", bump, sink), ("rebound", rebound, -lift)):
        beyond = offsets > travel
        near = (offsets > travel - margin) & ~beyond
        direction = "up to" if side == "bump" else "down to"
        sign = 1.0 if side == "bump" else -1.0
        checks.append(
            (
                beyond,
                f"static position beyond the {side} stop at {travel * 1e3:.3g} mm from the nominal position "
                f"(offset {direction} {sign * offsets[beyond].max(initial=0.0) * 1e3:.3g} mm)",
            )
        )
        if margin > 0:
            checks.append(
                (
                    near,
                    f"static position within {margin * 1e3:.3g} mm of the {side} stop (offset {direction} "
                    f"{sign * offsets[near].max(initial=0.0) * 1e3:.3g} mm)",
                )
            )
    out = []
    for bad, what in checks:
        if bad.any():
            out.append(
                f"{int(bad.sum())} of {masses.size} Monte Carlo loads ({_masses(masses[bad])}) leave the "
                f"charge's valid range: {what}; the charge was set at the nominal {_nominal(study):.0f} kg"
            )
    for mode, limit in limits.items():
        bad = ~(study.dt <= limit)  # NaN-safe: a limit that overflowed is `simulate`'s refusal too
        if bad.any():
            worst = int(np.argmin(np.where(bad & np.isfinite(limit), limit, np.inf)))
            shown = f"{float(limit[worst]):.3g} s" if np.isfinite(limit[worst]) else "not finite"
            out.append(
                f"{int(bad.sum())} of {masses.size} Monte Carlo loads ({_masses(masses[bad])}) are beyond the time "
                f"step's stability limit: at the study's dt = {study.dt:g} s RK4 is unstable for "
                f"{FAST_MODES[mode]}, whose limit at those loads is down to dt <= {shown} (at "
                f"{masses[worst]:.0f} kg): their results are numerical divergence, not the design's (reduce dt "
                "below that; `simulate` refuses such a run)"
            )
    if sweep is not None:
        values = np.stack([np.asarray(sweep[k], dtype=float).reshape(masses.size) for k in ("metric", "objective")])
        bad = ~np.isfinite(values).all(axis=0)
        if bad.any():
            out.append(
                f"{int(bad.sum())} of {masses.size} Monte Carlo loads ({_masses(masses[bad])}) diverged: the "
                "metric or the objective of their run is not finite"
            )
    return out


def _masses(masses) -> str:
    return f"sprung mass {masses.min():.0f}-{masses.max():.0f} kg"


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
    "envelope_warnings",
    "load_warnings",
    "masking_warnings",
    "run_warnings",
    "static_warnings",
    "trajectory_warnings",
]
