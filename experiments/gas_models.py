"""Five gas models side by side (after van der Westhuizen & Els 2015): lab-test inputs and the vehicle.

Lab test: a single accumulator (`hpsjax.spring.displacement_response`) from rest under x = X sin(2 pi f t),
X = 80 mm, f = 0.001 Hz and 0.1 Hz, two cycles. Each model is compared with `bwr-ee` and with a "truth" run:
the energy equation with CoolProp's reference nitrogen EOS (Span et al. 2000; c_v, (dP/dT)_v and P from CoolProp,
integrated with SciPy's `solve_ivp`, Radau, rtol 1e-10). CoolProp is a test extra: without it the truth column
is skipped with a message. Every model is charged to the same static pressure and gas volume at T_a with its own
equation of state (as a lab would charge the unit). Spring: 50 mm bore (A = 1.9635e-3 m^2), 0.32 L of gas at
7 MPa at rest, tau = 6 s, T_a = 293.15 K; the peak pressure is about 20 MPa at 0.1 Hz (14 MPa at 0.001 Hz).

Vehicle: `hpsjax.simulate` with the default 4S4 strut (both accumulators, valve 3 open) and each gas model:
the ISO 3888-1 double lane change at 45 km/h on the `RollPlane` (roll angle, left strut force), and the Belgian
paving proxy at 36 km/h for 10 s on the `QuarterCar` (body acceleration, strut force); compared with `bwr-ee`
(no truth run in the vehicle).

Error metric (the paper's modified mean percentage relative error, as defined here):

    m%RE = mean_k |y_k - y_ref,k| / (max_k y_ref - min_k y_ref) x 100,

the mean absolute deviation over the record as a percentage of the reference's range (a plain relative error
is ill-defined where the signal crosses zero, e.g. roll angle and acceleration).

Usage: python experiments/gas_models.py [--json OUT] [--plot DIR] [--quick]
"""

from __future__ import annotations

import math
import sys

import _common
import jax.numpy as jnp
import numpy as np

from hpsjax import spring as sp
from hpsjax.gas import GAS_MODELS, GasModel
from hpsjax.manoeuvre import double_lane_change, sample_lateral_acceleration
from hpsjax.road import belgian_paving, sample_road
from hpsjax.simulate import Excitation, simulate
from hpsjax.strut import Strut
from hpsjax.vehicle import QuarterCar, RollPlane

REFERENCE = "bwr-ee"
LAB_AMPLITUDE = 0.08  # m
LAB_FREQUENCIES = (0.001, 0.1)  # Hz
LAB_CYCLES = 2
LAB_SPRING = {"piston_area": 1.9635e-3, "static_volume": 3.2e-4, "static_pressure": 7.0e6}
TAU = _common.THERMAL_TIME_CONSTANT
PAVING_SPEED = 10.0  # m/s
PAVING_DURATION = 10.0  # s
VEHICLE_DT = 1e-3  # s


def modified_relative_error(value, reference) -> float:
    """m%RE = mean |y - y_ref| / (max y_ref - min y_ref) x 100 (module docstring)."""
    value, reference = np.asarray(value, float), np.asarray(reference, float)
    return float(np.mean(np.abs(value - reference)) / np.ptp(reference) * 100.0)


# ---------------------------------------------------------------------------------------------------------------
# Lab test


def lab_inputs(frequency: float, steps_per_cycle: int):
    dt = 1.0 / (frequency * steps_per_cycle)
    n = LAB_CYCLES * steps_per_cycle
    x, xdot = sp.sinusoid(LAB_AMPLITUDE, frequency, dt, n)
    return dt, n, x, xdot


def lab_run(model: str, frequency: float, steps_per_cycle: int) -> sp.SpringResponse:
    spring = sp.GasSpring(**LAB_SPRING, gas=GasModel(model, thermal_time_constant=TAU))
    dt, _, x, xdot = lab_inputs(frequency, steps_per_cycle)
    return sp.displacement_response(spring, x, xdot, dt)


def coolprop_truth(frequency: float, time: np.ndarray):
    """Strut force (N) of the energy-equation model with CoolProp's reference EOS at `time`, or None."""
    try:
        import CoolProp.CoolProp as CP
    except ImportError:
        return None
    from scipy.integrate import solve_ivp

    spring = sp.GasSpring(**LAB_SPRING)
    ambient = spring.gas.ambient_temperature
    state = CP.AbstractState("HEOS", "Nitrogen")
    state.update(CP.PT_INPUTS, spring.static_pressure, ambient)
    mass = spring.static_volume * state.rhomass()
    omega = 2 * math.pi * frequency
    area, amplitude = spring.piston_area, LAB_AMPLITUDE

    def rhs(t, y):
        volume = spring.static_volume - area * amplitude * math.sin(omega * t)
        volume_rate = -area * amplitude * omega * math.cos(omega * t)
        state.update(CP.DmassT_INPUTS, mass / volume, y[0])
        dpdt = state.first_partial_deriv(CP.iP, CP.iT, CP.iDmass)
        return [(ambient - y[0]) / TAU - y[0] / state.cvmass() * dpdt * volume_rate / mass]

    solution = solve_ivp(rhs, (0.0, float(time[-1])), [ambient], method="Radau", t_eval=time, rtol=1e-10,
                         atol=1e-8)
    if not solution.success:
        raise _common.ExperimentError(f"CoolProp truth run failed at {frequency} Hz: {solution.message}")
    pressure = []
    for t, temperature in zip(solution.t, solution.y[0]):
        state.update(CP.DmassT_INPUTS, mass / (spring.static_volume - area * amplitude * math.sin(omega * t)),
                     temperature)
        pressure.append(state.p())
    return (np.asarray(pressure) - spring.atmospheric_pressure) * area


def lab_comparison(steps_per_cycle: int) -> tuple[list, dict]:
    cases, histories = [], {}
    for f in LAB_FREQUENCIES:
        runs = {m: lab_run(m, f, steps_per_cycle) for m in GAS_MODELS}
        time = np.asarray(runs[REFERENCE].time)
        truth = coolprop_truth(f, time)
        if truth is None:
            sys.stderr.write("CoolProp is not installed (pip install CoolProp): skipping the truth column\n")
        forces = {m: np.asarray(r.force) for m, r in runs.items()}
        histories[f] = (np.asarray(runs[REFERENCE].displacement), forces, truth)
        cases.append({
            "case": f"lab {f:g} Hz, +/-{1e3 * LAB_AMPLITUDE:.0f} mm, {LAB_CYCLES} cycles",
            "signal": "strut force",
            "peak_pressure_MPa": {m: float(np.max(r.gas_pressure)) / 1e6 for m, r in runs.items()},
            "mre_vs_bwr_ee_percent": {m: modified_relative_error(forces[m], forces[REFERENCE]) for m in GAS_MODELS},
            "mre_vs_truth_percent": None if truth is None else {
                m: modified_relative_error(forces[m], truth) for m in GAS_MODELS},
            "model_differences_percent": model_differences(forces),
        })
    return cases, histories


def model_differences(signals: dict) -> dict:
    """The two effects as model-to-model m%RE: dropping the EE (at fixed EOS) and the ideal gas (at fixed EE)."""
    energy_equation = 0.5 * (modified_relative_error(signals["ideal-isothermal"], signals["ideal-ee"])
                             + modified_relative_error(signals["bwr"], signals["bwr-ee"]))
    real_gas = 0.5 * (modified_relative_error(signals["ideal-isothermal"], signals["bwr"])
                      + modified_relative_error(signals["ideal-ee"], signals["bwr-ee"]))
    return {"energy_equation": energy_equation, "real_gas_eos": real_gas,
            "energy_equation_matters_more": bool(energy_equation > real_gas)}


# ---------------------------------------------------------------------------------------------------------------
# Vehicle


def vehicle_runs(quick: bool) -> tuple[list, dict]:
    strut = Strut()
    dlc = double_lane_change()
    duration = 4.0 if quick else dlc.duration
    n_dlc = round(duration / VEHICLE_DT)
    roll_excitation = Excitation(jnp.zeros((2, 2 * n_dlc + 1)), jnp.zeros((2, 2 * n_dlc + 1)),
                                 sample_lateral_acceleration(dlc, VEHICLE_DT, n_dlc))
    paving_duration = 1.0 if quick else PAVING_DURATION
    n_pav = round(paving_duration / VEHICLE_DT)
    road = belgian_paving(PAVING_SPEED * paving_duration + 1.0, seed=0)
    height, rate = sample_road(road, PAVING_SPEED, VEHICLE_DT, n_pav)
    paving_excitation = Excitation(height[None], rate[None], jnp.zeros(2 * n_pav + 1))

    roll, roll_force, acc, pav_force = {}, {}, {}, {}
    for m in GAS_MODELS:
        s = strut.replace(gas=GasModel(m, thermal_time_constant=TAU))
        h = simulate(RollPlane(), s, roll_excitation, VEHICLE_DT,
                     outputs=("body_position", "strut_force")).history
        roll[m] = np.asarray(h["body_position"][1])
        roll_force[m] = np.asarray(h["strut_force"][0])
        h = simulate(QuarterCar(), s, paving_excitation, VEHICLE_DT,
                     outputs=("body_acceleration", "strut_force")).history
        acc[m] = np.asarray(h["body_acceleration"][0])
        pav_force[m] = np.asarray(h["strut_force"][0])

    def case(name, signal, signals, extra):
        return {"case": name, "signal": signal,
                "mre_vs_bwr_ee_percent": {m: modified_relative_error(signals[m], signals[REFERENCE])
                                          for m in GAS_MODELS},
                "mre_vs_truth_percent": None, "model_differences_percent": model_differences(signals), **extra}

    cases = [
        case("double lane change, RollPlane", "roll angle", roll,
             {"peak_roll_angle_deg": {m: float(np.degrees(np.max(np.abs(r)))) for m, r in roll.items()}}),
        case("double lane change, RollPlane", "left strut force", roll_force, {}),
        case("Belgian paving, QuarterCar", "body acceleration", acc,
             {"rms_body_acceleration_m_per_s2": {m: float(np.sqrt(np.mean(a**2))) for m, a in acc.items()}}),
        case("Belgian paving, QuarterCar", "strut force", pav_force, {}),
    ]
    return cases, {"roll": roll, "acceleration": acc, "dt": VEHICLE_DT}


def main(argv=None) -> int:
    p = _common.parser(__doc__.splitlines()[0])
    p.add_argument("--no-vehicle", action="store_true", help="skip the vehicle simulations")
    args = p.parse_args(argv)
    _common.check_outputs(args)
    lab_cases, histories = lab_comparison(256 if args.quick else 2048)
    vehicle_cases, vehicle = ([], None) if args.no_vehicle else vehicle_runs(args.quick)
    cases = lab_cases + vehicle_cases
    data = {
        "reference_model": REFERENCE,
        "truth": "energy equation with CoolProp's reference nitrogen EOS (Span et al. 2000), SciPy Radau",
        "metric": "m%RE = mean|y - y_ref| / (max y_ref - min y_ref) x 100",
        "thermal_time_constant": TAU,
        "lab_spring": {**LAB_SPRING, "amplitude_m": LAB_AMPLITUDE, "cycles": LAB_CYCLES},
        "cases": cases,
    }
    header = f"{'case':34s} {'signal':18s} {'vs':8s}" + "".join(f"{m:>17s}" for m in GAS_MODELS) + "    EE   EOS"
    sys.stderr.write("m%RE (%)\n" + header + "\n")
    for c in cases:
        for ref, label in (("mre_vs_truth_percent", "truth"), ("mre_vs_bwr_ee_percent", REFERENCE)):
            if c[ref] is None:
                continue
            d = c["model_differences_percent"]
            sys.stderr.write(f"{c['case'][:34]:34s} {c['signal'][:18]:18s} {label:8s}"
                             + "".join(f"{c[ref][m]:17.3f}" for m in GAS_MODELS)
                             + f" {d['energy_equation']:5.2f} {d['real_gas_eos']:5.2f}\n")
    _common.write_json(args.json, data)

    if args.plot is not None:
        fig, axes = _common.figure(ncols=2, nrows=2, width=5.0, height=3.4)
        for ax, (f, (x, forces, truth)) in zip(axes[:2], histories.items()):
            n = x.size // LAB_CYCLES
            for m in GAS_MODELS:
                ax.plot(1e3 * x[-n:], 1e-3 * forces[m][-n:], lw=1, label=m)
            if truth is not None:
                ax.plot(1e3 * x[-n:], 1e-3 * truth[-n:], "k:", lw=1.2, label="truth (CoolProp + EE)")
            ax.set(xlabel="compression x (mm)", ylabel="strut force (kN)", title=f"lab test, {f:g} Hz, 2nd cycle")
            ax.legend(fontsize=6)
            ax.grid(True, lw=0.3)
        if vehicle is not None:
            for m in GAS_MODELS:
                t = vehicle["dt"] * np.arange(vehicle["roll"][m].size)
                axes[2].plot(t, np.degrees(vehicle["roll"][m]), lw=1, label=m)
                t = vehicle["dt"] * np.arange(vehicle["acceleration"][m].size)
                axes[3].plot(t, vehicle["acceleration"][m], lw=0.6, label=m)
            axes[2].set(xlabel="time (s)", ylabel="roll angle (deg)", title="double lane change, 45 km/h")
            axes[3].set(xlabel="time (s)", ylabel="body acceleration (m/s^2)",
                        title="Belgian paving proxy, 36 km/h", xlim=(2.0, 3.0))
            for ax in axes[2:]:
                ax.legend(fontsize=6)
                ax.grid(True, lw=0.3)
        fig.tight_layout()
        _common.save_figure(fig, args.plot, "gas_models")
    return 0


if __name__ == "__main__":
    sys.exit(_common.run(main))
