"""Warnings a user must know, each a sentence with the numbers: oil cavitation, leaving the validated envelope
(the Python API says what the command line says), Monte Carlo loads beyond the time step's stability limit, a
static position beyond an end stop, runs that are not finite. (The time-step refusals, the valve faults and the
saturated controller commands are in tests/test_simulate.py.)

The quarter-car runs share one compilation (the same vehicle kind, gas model and number of steps)."""

import functools
import re
import warnings

import jax
import numpy as np
import pytest

from hpsjax import design
from hpsjax.config import runner
from hpsjax.design import diagnostics
from hpsjax.gas import GasModel
from hpsjax.road import HalfCosineBump
from hpsjax.simulation import Excitation, SimulationWarning, Trajectory, first_fault, simulate
from hpsjax.strut import Strut
from hpsjax.vehicle import QuarterCar, RollPlane

DT = 1e-3
DURATION = 0.3  # s

RUNS = {
    # stiff dampers, a tall bump: the rebound pulls the cylinder pressure below 0 Pa absolute
    "cavitation": (Strut(damper_coefficients=(15e3, 15e3)), HalfCosineBump(0.15, 1.0, start=0.1), 15.0),
    # small accumulators, valve 3 closed: the gas passes 80 MPa and 500 K
    "envelope": (
        Strut(accumulator_volumes=(0.1e-3, 0.25e-3), valve3_open=0.0),
        HalfCosineBump(0.2, 1.5, start=0.1),
        12.0,
    ),
    "sound": (Strut(), HalfCosineBump(0.03, 1.0, start=0.1), 5.0),
}


@functools.cache
def run(name: str) -> tuple[Trajectory, tuple[str, ...]]:
    """The quarter-car run `name` of `RUNS` and the messages of the warnings `simulate` gave."""
    strut, road, speed = RUNS[name]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        trajectory = simulate(QuarterCar(), strut, Excitation.from_road(road, speed, DURATION, DT), DT)
    return trajectory, tuple(str(w.message) for w in caught if issubclass(w.category, SimulationWarning))


def test_negative_cylinder_pressure_is_warned_with_its_numbers():
    trajectory, caught = run("cavitation")
    pc = np.asarray(trajectory.history["cylinder_pressure"][0])
    low, when = pc.min(), int(np.argmin(pc)) * DT
    assert low < 0.0
    (message,) = caught
    assert message.startswith(
        f"simulate: the oil pressure in the strut's cylinder fell to {low / 1e6:.3g} MPa absolute"
    )
    assert f"at t = {when:.4g} s" in message and "cavitate" in message
    (sentence,) = [w for w in design.trajectory_warnings(trajectory, DT, QuarterCar()) if "cavitation" in w]
    assert sentence.startswith(f"oil cavitation: the cylinder pressure of the strut falls to {low / 1e6:.3g} MPa")
    assert f"below 0 for {DT * np.sum(pc < 0):.3g} s in all" in sentence and "no cavitation" in sentence
    force = float(trajectory.history["strut_force"][0, int(np.argmin(pc))])
    assert f"({force / 1e3:.3g} kN at the minimum) is not physical" in sentence
    # a warning, not a fault: the command line does not refuse the run
    assert first_fault(trajectory) is None
    runner.check_trajectory(trajectory, DT)


def test_a_sound_run_gains_no_warning():
    trajectory, caught = run("sound")
    assert caught == ()
    assert design.trajectory_warnings(trajectory, DT, QuarterCar()) == []


def test_envelope_warnings_name_the_gas_range_with_the_runs_numbers():
    """Outside the gas models' validated 0.05-80 MPa and 200-500 K: the run's own extremes are quoted, and the
    command line says the same sentences (`runner.run_warnings` is `trajectory_warnings`)."""
    trajectory, _ = run("envelope")
    sentences = design.envelope_warnings(trajectory, DT, QuarterCar())
    peak_p = float(np.max(trajectory.history["gas_pressure"]))
    peak_t = float(np.max(trajectory.history["gas_temperature"]))
    assert peak_p > diagnostics.ENVELOPE_PRESSURE[1] and peak_t > diagnostics.ENVELOPE_TEMPERATURE[1]
    assert sentences == [
        f"the gas pressure reached {peak_p / 1e6:.4g} MPa, above the 80 MPa to which the gas models are validated: "
        "the results there are extrapolated",
        f"the gas temperature reached {peak_t:.4g} K, above the 500 K to which the gas models are validated: the "
        "results there are extrapolated",
    ]
    assert set(sentences) <= set(design.trajectory_warnings(trajectory, DT, QuarterCar()))
    assert design.envelope_warnings(run("sound")[0], DT, QuarterCar()) == []


def test_envelope_sentences_for_roll_pitch_and_low_gas_states():
    """The body's small-angle roll and pitch (1 % error in the sines at 0.245 rad) and the low ends of the gas
    range, from a synthetic full-vehicle history (heave, roll, pitch; four struts of two accumulators)."""
    n = 50
    t = np.linspace(0.0, 1.0, n)
    body = np.stack([0.01 * t, 0.3 * np.sin(3 * t), -0.26 * t])
    pressure = np.broadcast_to(np.linspace(0.04e6, 5e6, n), (4, 2, n))
    temperature = np.broadcast_to(np.linspace(190.0, 300.0, n), (4, 2, n))
    history = {"body_position": body, "gas_pressure": pressure, "gas_temperature": temperature}
    sentences = design.envelope_warnings(Trajectory(history=history, final_state=None, setup=None), DT, None)
    assert len(sentences) == 4
    assert "rolled to 17.2 degrees (0.3 rad)" in sentences[0] and "pitched to 14.9 degrees" in sentences[1]
    assert "near rollover" in sentences[0]
    assert sentences[2].startswith("the gas pressure fell to 0.04 MPa, below the 0.05 MPa")
    assert sentences[3].startswith("the gas temperature fell to 190 K, below the 200 K")
    inside = {"body_position": 0.2 * body / 0.3, "gas_pressure": pressure + 0.02e6, "gas_temperature": temperature + 20}
    assert design.envelope_warnings(Trajectory(history=inside, final_state=None, setup=None), DT, None) == []


@pytest.mark.slow  # 6 s of CPU: one roll-plane study compiled
def test_a_roll_plane_study_warns_of_rolling_beyond_the_small_angle_limit():
    # a 12 m/s^2 lateral acceleration rolls the default roll plane past 0.245 rad within 0.3 s
    n = round(DURATION / DT)
    excitation = Excitation.from_road(
        HalfCosineBump(0.0, 1.0), 10.0, DURATION, DT, RollPlane(), lateral_acceleration=np.full(2 * n + 1, 12.0)
    )
    study = design.Study(
        vehicle=RollPlane(),
        strut=Strut(),
        excitation=excitation,
        dt=DT,
        variables=design.handling_variables(),
        metric="rms_roll_angle",
    )
    point = study.box.centre()
    _, aux = jax.jit(study.evaluate)(point)
    roll = float(aux["peak_body_angle"][0])
    assert roll > diagnostics.ENVELOPE_BODY_ANGLE
    (sentence,) = [w for w in diagnostics.run_warnings(study, point, aux) if "rolled" in w]
    assert f"({roll:.3g} rad)" in sentence and "near rollover" in sentence
    assert sentence in design.design_warnings(study, point, aux)


def test_study_run_warnings_include_the_envelope_from_aux():
    # `Study.evaluate`'s aux holds the envelope statistics (`contact_statistics`): a 0.81 rad roll, both tyres off
    study = load_study(Strut(), vehicle=RollPlane())
    aux = {k: np.zeros(2) for k in diagnostics._CONTACT_KEYS} | {
        "liftoff_time": np.array([1.75, 3.73]),
        "liftoff_episodes": np.array([4, 6]),
        "peak_body_angle": np.array([0.809]),
        "peak_gas_pressure_per_strut": np.array([20e6, 30e6]),
        "min_gas_pressure_per_strut": np.array([3e6, 2e6]),
        "peak_gas_temperature_per_strut": np.array([350.0, 360.0]),
        "min_gas_temperature_per_strut": np.array([290.0, 280.0]),
    }
    said = diagnostics.run_warnings(study, study.box.centre(), aux)
    assert said[0].startswith("the body rolled to 46.4 degrees (0.809 rad), beyond the 14 degrees")
    assert [s.split(":")[0] for s in said[1:]] == ["tyre lift-off", "tyre lift-off"]


LOAD_MASSES = np.array([500.0, 600.0, 800.0, 1000.0])
LOAD_DESIGN = {"accumulator_2_volume": 0.1e-3, "damper_2_coefficient": 300.0}


def load_study(strut: Strut, dt: float = DT, constraints=None, vehicle=None) -> design.Study:
    """A ride study of `strut` for the warnings that read its statics and time step (or a given aux), not its run."""
    vehicle = vehicle or QuarterCar()
    tracks = vehicle.n_struts
    excitation = Excitation(np.zeros((tracks, 3)), np.zeros((tracks, 3)), np.zeros(3))
    variables = design.ride_variables(volume=(0.05e-3, 0.5e-3), damping=(100.0, 3000.0))
    return design.Study(
        vehicle=vehicle,
        strut=strut,
        excitation=excitation,
        dt=dt,
        variables=variables,
        constraints=constraints or design.Constraints(),
    )


@pytest.fixture(scope="module")
def coarse_study():
    """dt = 11 ms, stable at the nominal 600 kg but not at 800 kg and above: the pressure equalisation through
    the 300 N s/m dampers stiffens with the load (the review's case: at 1000 kg its Wk RMS was 1253 m/s^2)."""
    strut = Strut(
        levelling=True,
        damper_coefficients=(300.0, 300.0),
        accumulator_volumes=(0.15e-3, 0.1e-3),
        bypass_valves_open=(0.0, 0.0),
        gas=GasModel("bwr"),
    )
    return load_study(strut, dt=0.011)


def test_load_warnings_name_the_loads_beyond_the_time_step_limit(coarse_study):
    found = [w for w in design.load_warnings(coarse_study, LOAD_DESIGN, LOAD_MASSES) if "time step" in w]
    (sentence,) = found
    assert sentence.startswith(
        "2 of 4 Monte Carlo loads (sprung mass 800-1000 kg) are beyond the time step's stability limit: at the "
        "study's dt = 0.011 s RK4 is unstable for the pressure equalisation"
    )
    limit = float(re.search(r"down to dt <= ([0-9.e-]+) s \(at 1000 kg\)", sentence).group(1))
    assert limit < 0.011
    with pytest.raises(ValueError, match="pressure equalisation"):  # what `simulate` says at that load
        coarse_study.simulate(LOAD_DESIGN, sprung_mass=1000.0)


def test_load_warnings_name_the_loads_whose_run_diverged(coarse_study):
    sweep = {"metric": np.array([0.6, np.nan, 0.7, 0.8]), "objective": np.array([0.6, 0.7, np.inf, 0.8])}
    found = [w for w in design.load_warnings(coarse_study, LOAD_DESIGN, LOAD_MASSES, sweep=sweep) if "diverged" in w]
    assert found == [
        "2 of 4 Monte Carlo loads (sprung mass 600-800 kg) diverged: the metric or the objective of their run is "
        "not finite"
    ]


def test_load_warnings_say_beyond_an_end_stop_not_within_its_margin():
    study = load_study(Strut(), constraints=design.Constraints(travel_margin=5e-3))
    point = study.box.centre()
    (sentence,) = [w for w in design.load_warnings(study, point, [600.0, 1500.0]) if "bump stop" in w]
    assert "1 of 2 Monte Carlo loads (sprung mass 1500-1500 kg)" in sentence
    assert "static position beyond the bump stop at 100 mm" in sentence and "within" not in sentence


def test_trajectory_warnings_of_a_run_that_is_not_finite_name_no_nan():
    trajectory, _ = run("cavitation")
    k = 200  # after the lift-off and the end-stop contact
    history = {name: np.array(values, dtype=float) for name, values in trajectory.history.items()}
    for name in ("tyre_force", "end_stop_force", "cylinder_pressure"):
        history[name][..., k:] = np.nan
    sentences = design.trajectory_warnings(trajectory._replace(history=history), DT, QuarterCar())
    assert sentences[0].startswith(f"the run is not finite from t = {k * DT:.4g} s on (step {k} of 300)")
    lifted = [s for s in sentences if s.startswith("tyre lift-off")]
    assert lifted and "minimum tyre force 0 N" in lifted[0]  # of the steps before the fault
    assert not any("nan" in s for s in sentences)
