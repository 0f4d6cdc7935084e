"""Bad and hostile input: every case is refused with one short line naming the key, before any compilation of the
simulation, and leaves no file behind; signals end the command promptly and cleanly (issue 18).

Each class of the independent bad-input review has cases here: huge integers, values near the float limits,
deep nesting, bad file names and files, huge strings, runs too long or too large, static states that cannot
exist, time steps beyond a fast mode's stability limit, bad outputs, and non-finite inputs to the Python API.
"""

import functools
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest
from helpers import BUMP, ROOT, edited

from hpsjax.cli import main
from hpsjax.config import ConfigError, load_config
from hpsjax.config.errors import literal
from hpsjax import control, design, full_vehicle, gas, integrate, manoeuvre, metrics, parallel, plot, spring, tyre
from hpsjax import driver as driver_module
from hpsjax import strut as strut_module
from hpsjax import road as road_module
from hpsjax.design import Bound, LoadDistribution, Variable, load_statistics, optimise, ride_study
from hpsjax.driver import PreviewDriver
from hpsjax.gas import GasModel
from hpsjax.road import HalfCosineBump, iso8608_profile
from hpsjax.simulation import Excitation, simulate
from hpsjax.strut import Strut
from hpsjax.vehicle import QuarterCar, RollPlane

MAX_MESSAGE = 400  # characters: "one short line"


def road(**changes) -> str:
    return edited(BUMP, "road", **({"height": None, "length": None, "start": None} | changes))


CSV = road(kind='"csv"', path='"profile.csv"')
ISO = road(kind='"iso8608"', road_class='"C"')
HEAVY = edited(BUMP, "vehicle", sprung_mass="3000.0", nominal_sprung_mass="600.0")

# name: (configuration text, CSV file bytes or None, text the message must contain)
CASES = {
    # integers with hundreds or thousands of digits
    "integer of 400 digits": (edited(BUMP, "vehicle", sprung_mass="1" + "0" * 400), None, "[vehicle] sprung_mass"),
    "integer of 5000 digits": (edited(BUMP, "vehicle", sprung_mass="9" * 5000), None, "[vehicle] sprung_mass"),
    "negative integer of 5000 digits": (edited(BUMP, "road", start="-" + "9" * 5000), None, "[road] start"),
    "huge integer seed": (road(kind='"iso8608"', road_class='"C"', seed="1" + "0" * 30), None, "[road] seed"),
    # values near the float limits
    "duration 1e308": (edited(BUMP, "road", duration="1e308"), None, "[road] duration"),
    # half a time step rounds to no step at all (round() halves to even)
    "duration dt/2": (edited(edited(BUMP, "road", duration="2.5e-4"), "solver", dt="5e-4"), None, "rounds to 0 steps"),
    "dt 1e-300": (edited(BUMP, "solver", dt="1e-300"), None, "max_steps"),
    "dt 1e308": (edited(BUMP, "solver", dt="1e308"), None, "[solver] dt"),
    "sprung mass 1e308": (edited(BUMP, "vehicle", sprung_mass="1e308"), None, "[vehicle] sprung_mass"),
    "tyre stiffness -1e308": (edited(BUMP, "vehicle", tyre_stiffness="-1e308"), None, "[vehicle] tyre_stiffness"),
    "piston area inf": (edited(BUMP, "strut", piston_area="inf"), None, "[strut] piston_area"),
    "speed nan": (edited(BUMP, "road", speed="nan"), None, "[road] speed"),
    "volume 1e-320": (edited(BUMP, "strut", accumulator_volumes="[1e-320, 4e-4]"), None, "accumulator_volumes"),
    "piston area 1e-300": (edited(BUMP, "strut", piston_area="1e-300"), None, "[strut] piston_area"),
    # absurd values that are finite and positive
    "sprung mass 1e5 on a 50 mm piston": (edited(BUMP, "vehicle", sprung_mass="1e5"), None, "sprung_mass"),
    "unsprung mass 1e-300": (edited(BUMP, "vehicle", unsprung_mass="1e-300"), None, "[solver] dt"),
    "tyre stiffness 1e-300": (edited(BUMP, "vehicle", tyre_stiffness="1e-300"), None, "[vehicle] tyre_stiffness"),
    "damper coefficients 1e-300": (
        edited(BUMP, "strut", damper_coefficients="[1e-300, 1e-300]"),
        None,
        "[strut] damper_coefficients",
    ),
    # deep nesting
    "nested list": (edited(BUMP, "strut", accumulator_volumes="[" * 3000 + "]" * 3000), None, "accumulator_volumes"),
    "nested inline table": (BUMP + "x = " + "{a = " * 3000 + "1" + "}" * 3000 + "\n", None, "nested"),
    "shallow nesting": (edited(BUMP, "strut", accumulator_volumes="[[1e-4], [4e-4]]"), None, "accumulator_volumes"),
    # file names and files
    "NUL in the CSV path": (road(kind='"csv"', path='"a\\u0000b.csv"'), None, "[road] path"),
    "CSV name too long": (road(kind='"csv"', path='"' + "a" * 5000 + '.csv"'), None, "[road] path"),
    "binary CSV": (CSV, bytes(range(256)) * 8, "profile.csv"),
    "latin-1 CSV": (CSV, "distance,höhe\n0,0\n1,0.01\n".encode("latin-1"), "profile.csv"),
    "CSV with a huge field": (CSV, b"0,0\n1," + b"x" * 100_000 + b"\n", "[road] path"),
    "CSV is a folder": (road(kind='"csv"', path='"."'), None, "[road] path"),
    # huge strings
    "1 MB gas model name": (edited(BUMP, "strut", gas_model='"' + "x" * 1_000_000 + '"'), None, "[strut] gas_model"),
    "100 kB unknown key": (edited(BUMP, "strut", **{"k" * 100_000: "1"}), None, "[strut] unknown key"),
    "100 kB section name": (BUMP + "[" + "s" * 100_000 + "]\n", None, "unknown section"),
    "100 kB top-level key": ("q" * 100_000 + " = 1\n" + BUMP, None, "top-level key"),
    # runs bounded before they start
    "10-hour record": (edited(BUMP, "road", duration="36000.0"), None, "max_steps"),
    "10-hour record, max_steps raised": (
        edited(edited(BUMP, "road", duration="36000.0"), "solver", max_steps="100_000_000"),
        None,
        "max_memory",
    ),
    "ISO road of 1e12 m": (road(kind='"iso8608"', road_class='"C"', length="1e12"), None, "[road] length"),
    "ISO road spacing 1e-9 m": (road(kind='"iso8608"', road_class='"C"', spacing="1e-9"), None, "max_memory"),
    "Belgian paving spacing 1e-9 m": (road(kind='"belgian-paving"', spacing="1e-9"), None, "max_memory"),
    "max_steps of 0": (edited(BUMP, "solver", max_steps="0"), None, "[solver] max_steps"),
    "max_memory negative": (edited(BUMP, "solver", max_memory="-1.0"), None, "[solver] max_memory"),
    # static states that cannot exist
    "static strut beyond the bump stop": (HEAVY, None, "bump_travel"),
    "static strut beyond the rebound stop": (
        edited(BUMP, "vehicle", sprung_mass="150.0", nominal_sprung_mass="600.0"),
        None,
        "rebound_travel",
    ),
    "static pressure above the envelope": (edited(BUMP, "strut", piston_area="1e-5"), None, "piston_area"),
    # time steps beyond a fast mode's stability limit (the runs would diverge, not use up the charge)
    "thermal mode": (edited(BUMP, "strut", thermal_time_constant="1e-4"), None, "thermal_time_constant"),
    "wheel hop": (edited(BUMP, "solver", dt="0.05"), None, "wheel-hop"),
    "end stop much stiffer": (edited(BUMP, "strut", bump_stop_stiffness="1e11"), None, "[solver] dt"),
    # the file itself
    "not UTF-8": (BUMP.replace("# Quarter", "# Qu\udce4rter"), None, "not UTF-8"),
}


def write_case(tmp_path: Path, text: str, csv: bytes | None) -> Path:
    path = tmp_path / "run.toml"
    path.write_bytes(text.encode("utf-8", "surrogateescape"))
    if csv is not None:
        (tmp_path / "profile.csv").write_bytes(csv)
    return path


def assert_one_short_line(message: str, key: str) -> None:
    lines = message.strip().splitlines()
    assert len(lines) == 1, message[:2000]
    assert len(lines[0]) < MAX_MESSAGE, lines[0][:2000]
    assert key in lines[0], lines[0]
    assert "Traceback" not in message


@pytest.mark.parametrize("case", list(CASES))
def test_bad_input_exits_2_with_one_short_line(case, tmp_path, capsys):
    text, csv, key = CASES[case]
    config = write_case(tmp_path, text, csv)
    before = sorted(p.name for p in tmp_path.iterdir())
    code = main(["simulate", str(config), "--json", str(tmp_path / "out.json"), "--plot", str(tmp_path / "o.png")])
    err = capsys.readouterr().err
    assert code == 2, err
    assert_one_short_line(err, key)
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing written, no temporaries


def test_messages_quote_values_short():
    assert len(literal("x" * 1_000_000)) < 70
    assert len(literal(10**5000)) < 70
    assert literal(-(10**300)).startswith("-<integer of about 301 digits")
    nested: list = []
    for _ in range(5000):
        nested = [nested]
    assert literal(nested).startswith("[[[[")  # no RecursionError
    assert literal([1.0, True, "a"]) == '[1.0, true, "a"]'


def test_limits_can_be_raised(tmp_path):
    # 4000 s at 0.5 ms is 8e6 steps, over the default 5e6; raised, the step count passes and the memory check
    # (about 7.3 GB for the quarter car) is next, raised too the configuration loads (no run here)
    text = edited(BUMP, "road", duration="4000.0")
    with pytest.raises(ConfigError, match=r"max_steps = 5000000"):
        load_config(write_case(tmp_path, text, None))
    text = edited(text, "solver", max_steps="10_000_000")
    with pytest.raises(ConfigError, match=r"max_memory"):
        load_config(write_case(tmp_path, text, None))
    text = edited(text, "solver", max_steps="10_000_000", max_memory="1e10")
    assert load_config(write_case(tmp_path, text, None)).n_steps == 8_000_000


# ----- the command line's own arguments ----------------------------------------------------------------------

BUMP_CONFIG = str(ROOT / "configs" / "bump.toml")


@pytest.mark.parametrize(
    ("arguments", "key"),
    [
        (["--json", "same.out", "--plot", "same.out"], "same file"),
        (["--json", "a\0b.json"], "NUL"),
        (["--plot", "x" * 300 + ".png"], "longer than the system"),
        (["--json", "run.toml/out.json"], "is not a folder"),
        (["--json", "."], "is a directory"),
    ],
)
def test_bad_outputs_are_refused_before_the_run(arguments, key, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "run.toml").write_text(BUMP)
    assert main(["simulate", "run.toml", *arguments]) == 2
    assert_one_short_line(capsys.readouterr().err, key)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.toml"]


@pytest.mark.parametrize(
    ("plot", "key"), [("taken", "exists and is not a folder"), ("taken/figures", "'taken' is not a folder")]
)
def test_optimise_refuses_a_plot_folder_that_is_a_file_before_the_run(plot, key, tmp_path, capsys, monkeypatch):
    # checked before the study is even read: the run would otherwise end with nothing written, or a JSON alone
    monkeypatch.chdir(tmp_path)
    (tmp_path / "taken").write_text("a file")
    config = str(ROOT / "configs" / "design_ride.toml")
    assert main(["optimise", config, "--json", "out.json", "--plot", plot]) == 2
    assert_one_short_line(capsys.readouterr().err, key)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["taken"]


@pytest.mark.parametrize(("config", "key"), [("a\0b.toml", "NUL"), ("c" * 5000 + ".toml", "too long")])
def test_bad_config_paths(config, key, capsys):
    assert main(["simulate", config]) == 2
    assert_one_short_line(capsys.readouterr().err, key)


def test_failed_write_replaces_neither_output(tmp_path, monkeypatch):
    # the figure is written first; when the JSON then cannot be written, the old figure must stay as it was
    from hpsjax.config import runner

    out, png = tmp_path / "o.json", tmp_path / "o.png"
    out.write_text("old json")
    png.write_bytes(b"old png")
    real_dump = json.dump

    def failing_dump(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(runner.json, "dump", failing_dump)
    try:
        assert main(["simulate", BUMP_CONFIG, "--json", str(out), "--plot", str(png)]) == 2
    finally:
        monkeypatch.setattr(runner.json, "dump", real_dump)
    assert out.read_text() == "old json" and png.read_bytes() == b"old png"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o.json", "o.png"]


# ----- the Python API -----------------------------------------------------------------------------------------


@pytest.mark.parametrize("field", ["road_height", "road_rate", "lateral_acceleration"])
@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_excitation_is_refused(field, bad):
    n = 10
    arrays = {
        "road_height": np.zeros((1, 2 * n + 1)),
        "road_rate": np.zeros((1, 2 * n + 1)),
        "lateral_acceleration": np.zeros(2 * n + 1),
    }
    arrays[field][..., 3] = bad
    excitation = Excitation(**{k: jnp.asarray(v) for k, v in arrays.items()})
    with pytest.raises(ValueError, match=rf"excitation\.{field} = {bad!r}"):
        simulate(QuarterCar(), Strut(), excitation, 1e-3)


def test_api_refuses_a_static_state_beyond_the_bump_stop():
    n = 10
    excitation = Excitation(jnp.zeros((1, 2 * n + 1)), jnp.zeros((1, 2 * n + 1)), jnp.zeros(2 * n + 1))
    vehicle = QuarterCar(sprung_mass=3000.0, nominal_sprung_mass=600.0)
    with pytest.raises(ValueError, match=r"beyond the bump stop at bump_travel = 0.1 m"):
        simulate(vehicle, Strut(), excitation, 1e-3)


def test_api_refuses_dt_beyond_the_thermal_limit():
    n = 10
    excitation = Excitation(jnp.zeros((1, 2 * n + 1)), jnp.zeros((1, 2 * n + 1)), jnp.zeros(2 * n + 1))
    strut = Strut(gas=GasModel("bwr-ee", thermal_time_constant=1e-4))
    with pytest.raises(ValueError, match=r"dt = 0.001 s is outside the allowed range \(0, 0.000279\] s"):
        simulate(QuarterCar(), strut, excitation, 1e-3)


@pytest.mark.parametrize(
    "window", [(5.0, 6.0), (0.015, 0.005), (float("nan"), 0.01), (0.0, 0.01, 0.02), "ab", (0.0101, 0.0102)]
)
def test_summary_metrics_refuse_a_window_that_holds_no_sample(window):
    # a window beyond the run, reversed, NaN, of three times, or between two samples would average nothing (NaN)
    from hpsjax.simulation import summary_metrics
    from hpsjax.vehicle import RollPlane

    n = 20
    excitation = Excitation(jnp.zeros((2, 2 * n + 1)), jnp.zeros((2, 2 * n + 1)), jnp.full(2 * n + 1, 2.0))
    trajectory = simulate(RollPlane(), Strut(), excitation, 1e-3)
    assert np.isfinite(float(summary_metrics(trajectory, 1e-3, window=(0.005, 0.015))["rms_roll_angle"]))
    with pytest.raises(ValueError, match=r"window = .*(allowed range|must be two times)"):
        summary_metrics(trajectory, 1e-3, window=window)


def _steps(n: int = 10, tracks: int = 1) -> Excitation:
    return Excitation(jnp.zeros((tracks, 2 * n + 1)), jnp.zeros((tracks, 2 * n + 1)), jnp.zeros(2 * n + 1))


@functools.cache
def _ride_study():
    return ride_study()


def _fixed_control(params):
    """The default quarter car at dt = 1 ms under `control.fixed` with `params`."""
    return simulate(QuarterCar(), Strut(), _steps(), 1e-3, controller=control.fixed, controller_params=params)


LANE_CHANGE_PATH = manoeuvre.double_lane_change_course().path
LANE_CHANGE = manoeuvre.double_lane_change()
RULE_JSON = control.rule_json(control.SwitchingRule())


def _history(n: int = 10, body: int = 3, x: float = 0.0, **arrays) -> dict:
    """A full vehicle's history of `n` samples (zeros; the CG's X at `x`), `body` body coordinates."""
    planar = np.zeros((3, n))
    planar[0] = x
    base = {
        "body_position": np.zeros((body, n)),
        "body_acceleration": np.zeros((body, n)),
        "planar_position": planar,
        "yaw_rate": np.zeros(n),
        "lateral_acceleration": np.zeros(n),
        "steering_angle": np.zeros(n),
    }
    return base | arrays


def _full_trajectory(**history):
    """A full-vehicle `Trajectory` built by hand (no simulation: the metrics' checks come first)."""
    from hpsjax.simulation import Trajectory

    setup = full_vehicle.FullSetup(full_vehicle.FullVehicle(), Strut(), *([None] * 8), 10.0)
    return Trajectory(_history(**history), None, setup)


def _bare_trajectory(**history):
    from hpsjax.simulation import Trajectory

    return Trajectory(history, None, None)


# (what is wrong, the call, the exception, a regular expression its message must match): each must be refused
# before any tracing, naming the parameter (and its unit, range or expected shape)
API_CASES = {
    "three accumulator volumes": (
        lambda: simulate(QuarterCar(), Strut(accumulator_volumes=[1e-4, 2e-4, 3e-4]), _steps(), 1e-3),
        ValueError,
        r"accumulator_volumes = \[0.0001, 0.0002, 0.0003\] m\^3 has shape \(3,\): expected a number or 2 numbers",
    ),
    "a 2 x 2 accumulator volume": (
        lambda: simulate(QuarterCar(), Strut(accumulator_volumes=[[1e-4, 2e-4]] * 2), _steps(), 1e-3),
        ValueError,
        r"accumulator_volumes = .* has shape \(2, 2\)",
    ),
    "three bypass openings": (
        lambda: simulate(QuarterCar(), Strut(bypass_valves_open=[0.5, 0.5, 0.5]), _steps(), 1e-3),
        ValueError,
        r"bypass_valves_open = .* has shape \(3,\)",
    ),
    "dt as an array": (
        lambda: simulate(QuarterCar(), Strut(), _steps(), np.array([1e-3])),
        ValueError,
        r"dt = .* s has shape \(1,\): expected a single number",
    ),
    "dt as text": (
        lambda: simulate(QuarterCar(), Strut(), _steps(), "1e-3"),
        TypeError,
        r"dt = '1e-3' is not a number",
    ),
    "piston area as text": (
        lambda: simulate(QuarterCar(), Strut(piston_area="8e-4"), _steps(), 1e-3),
        TypeError,
        r"piston_area = '8e-4' is not a number: expected a value in \(0, inf\) m\^2",
    ),
    "piston area True": (
        lambda: simulate(QuarterCar(), Strut(piston_area=True), _steps(), 1e-3),
        TypeError,
        r"piston_area = True is not a number",
    ),
    "sprung mass as text": (
        lambda: simulate(QuarterCar(sprung_mass="600"), Strut(), _steps(), 1e-3),
        TypeError,
        r"sprung_mass = '600' is not a number: expected a value in \(0, inf\) kg",
    ),
    "gas model by name": (
        lambda: simulate(QuarterCar(), Strut(gas="bwr"), _steps(), 1e-3),
        TypeError,
        r"gas = 'bwr' is not an hpsjax.gas.GasModel",
    ),
    "thermal time constant as text": (
        lambda: GasModel(thermal_time_constant="6"),
        TypeError,
        r"thermal_time_constant = '6' is not a number",
    ),
    "levelling as text": (
        lambda: simulate(QuarterCar(), Strut(levelling="no"), _steps(), 1e-3),
        TypeError,
        r"levelling = 'no' is not a boolean",
    ),
    "2.0 accumulators": (
        lambda: simulate(QuarterCar(), Strut(accumulators=2.0), _steps(), 1e-3),
        TypeError,
        r"accumulators = 2.0 is not an integer",
    ),
    "no vehicle": (lambda: simulate(None, Strut(), _steps(), 1e-3), TypeError, r"vehicle = None is not a vehicle"),
    "two road tracks for a quarter car": (
        lambda: simulate(QuarterCar(), Strut(), _steps(tracks=2), 1e-3),
        ValueError,
        r"road_height has shape \(2, 21\): expected \(1, 2N \+ 1\)",
    ),
    "an even number of half-step samples": (
        lambda: simulate(
            QuarterCar(), Strut(), Excitation(jnp.zeros((1, 20)), jnp.zeros((1, 20)), jnp.zeros(20)), 1e-3
        ),
        ValueError,
        r"road_height has shape \(1, 20\)",
    ),
    "a lateral acceleration of another length": (
        lambda: simulate(
            QuarterCar(), Strut(), Excitation(jnp.zeros((1, 21)), jnp.zeros((1, 21)), jnp.zeros(19)), 1e-3
        ),
        ValueError,
        r"lateral_acceleration has shape \(19,\): expected \(21,\)",
    ),
    "an unknown output": (
        lambda: simulate(QuarterCar(), Strut(), _steps(), 1e-3, outputs=("bogus",)),
        ValueError,
        r"outputs \['bogus'\] of a QuarterCar are not among its outputs: body_acceleration, ",
    ),
    "outputs as one string": (
        lambda: simulate(QuarterCar(), Strut(), _steps(), 1e-3, outputs="compression"),
        TypeError,
        r"outputs = 'compression' must be a sequence of output names",
    ),
    "no road": (lambda: Excitation.from_road(None, 5.0, 1.0, 1e-3), TypeError, r"road = None is not a road profile"),
    "a run larger than the machine": (
        lambda: Excitation.from_road(HalfCosineBump(0.03, 1.0), 5.0, 1e12, 1e-3),
        ValueError,
        r"duration = 1e\+12 s at dt = 0.001 s \(1e\+15 steps\) needs .* GiB, more than this machine's",
    ),
    "a random road larger than the machine": (
        lambda: iso8608_profile("C", 1e12, seed=0),
        ValueError,
        r"length = 1e\+12 m at spacing = 0.05 m needs .* GiB",
    ),
    "a negative seed": (lambda: iso8608_profile("C", 10.0, seed=-1), ValueError, r"seed = -1 is outside"),
    "a seed of 1.5": (lambda: iso8608_profile("C", 10.0, seed=1.5), TypeError, r"seed = 1.5 is not an integer"),
    "no seed": (lambda: iso8608_profile("C", 10.0, seed=None), TypeError, r"seed = None is not an integer"),
    "a metric bound with lower above upper": (
        lambda: Bound("max_compression", lower=0.2, upper=0.1),
        ValueError,
        r"lower = 0.2 m is not below upper = 0.1 m",
    ),
    "a negative number of loads": (
        lambda: LoadDistribution(500.0, 700.0).sample(-3),
        ValueError,
        r"n = -3 loads is outside the allowed range",
    ),
    "statistics of no loads": (lambda: load_statistics(np.array([])), ValueError, r"no loads given"),
    # manoeuvres and roads whose tables would not fit in memory, or never finish
    "cones 0.1 mm apart": (
        lambda: manoeuvre.double_lane_change_course(cone_spacing=1e-4),
        ValueError,
        r"cone_spacing = 0.0001 m is outside the allowed range \[0.1, 1000\] m",
    ),
    "a lane-change table at 1e-12 m": (
        lambda: manoeuvre.double_lane_change(station_step=1e-12),
        ValueError,
        r"station_step = 1e-12 m is outside the allowed range \[0.0001, 1\] m",
    ),
    "a lane change at 1e6 m/s": (
        lambda: manoeuvre.double_lane_change(1e6),
        ValueError,
        r"speed = 1000000.0 m/s is outside the allowed range \(0, 100\] m/s",
    ),
    "a step steer of 1e8 s": (
        lambda: manoeuvre.step_steer(0.1, duration=1e8),
        ValueError,
        r"a steering table of duration = 1e\+08 s needs .* GiB",
    ),
    "a contact patch longer than the road": (
        lambda: road_module.enveloped(road_module.SampledProfile([0.0, 1.0, 2.0], [0.0, 1.0, 0.0]), 1e9),
        ValueError,
        r"contact_length = 1000000000.0 m is outside the allowed range \(0, 2\] m",
    ),
    # the full vehicle's driver and start
    "a driver with a negative lag": (
        lambda: full_vehicle.road_excitation(
            full_vehicle.FullVehicle(), 1e-3, 10, 10.0, driver=PreviewDriver(lag_time=-1e-3), path=LANE_CHANGE_PATH
        ),
        ValueError,
        r"lag_time = -0.001 s is outside the allowed range \(0, inf\) s",
    ),
    "a driver without a path": (
        lambda: full_vehicle.road_excitation(full_vehicle.FullVehicle(), 1e-3, 10, 10.0, driver=PreviewDriver()),
        TypeError,
        r"path = None is not a path: a driver needs the path it follows",
    ),
    "a start of two numbers": (
        lambda: full_vehicle.road_excitation(full_vehicle.FullVehicle(), 1e-3, 10, 10.0, start=(0.0, 0.3)),
        ValueError,
        r"start = \(0.0, 0.3\) m, m, rad has shape \(2,\)",
    ),
    # semi-active controllers
    "valve commands above fully open": (
        lambda: control.parameters(RollPlane(), 1e-3, settings=control.ValveSettings(ride=(2.0, 2.0, 2.0))),
        ValueError,
        r"settings.ride = .* \(fraction open\) is outside the allowed range \[0, 1\]",
    ),
    "switching thresholds the wrong way round": (
        lambda: control.parameters(
            RollPlane(), 1e-3, switching=control.SwitchingRule(upper_threshold=0.5, lower_threshold=5.0)
        ),
        ValueError,
        r"switching.lower_threshold = 5.0 m/s\^2 is above switching.upper_threshold = 0.5 m/s\^2",
    ),
    "a negative noise seed": (
        lambda: control.parameters(RollPlane(), 1e-3, seed=-1),
        ValueError,
        r"seed = -1 is outside the allowed range",
    ),
    "controller parameters of a roll plane on a quarter car": (
        lambda: _fixed_control(control.parameters(RollPlane(), 1e-3)),
        ValueError,
        r"controller_params are for a vehicle of 2 strut\(s\), not this QuarterCar's 1",
    ),
    "controller parameters of another time step": (
        lambda: _fixed_control(control.parameters(QuarterCar(), 0.1)),
        ValueError,
        r"controller_params.time_step = 0.1 s is not the run's dt = 0.001 s",
    ),
    "a boolean bound": (
        lambda: Variable("strut.damper_coefficients[0]", True, 15000.0),
        TypeError,
        r"lower bound of .* = True is not a number",
    ),
    "a steering input that is not a function of time": (
        lambda: full_vehicle.road_excitation(
            full_vehicle.FullVehicle(), 1e-3, 10, 10.0, steering=manoeuvre.step_steer(0.1)
        ),
        TypeError,
        r"steering = .* is not a function of time t \(s\) -> road-wheel angle \(rad\): pass lambda t",
    ),
    "a tyre file named None": (lambda: tyre.read_tir(None), TypeError, r"path = None is not a file name"),
    "a steering file named None": (
        lambda: manoeuvre.steering_from_csv(None),
        TypeError,
        r"path = None is not a file name",
    ),
    "a controller state of -1 struts": (
        lambda: control.initial_state(-1),
        ValueError,
        r"n_struts = -1 is outside the allowed range",
    ),
    "a spring cycle of 1.5 steps": (
        lambda: spring.periodic_response(spring.GasSpring(), 0.01, 1.0, n_steps=1.5),
        ValueError,
        r"n_steps = 1.5 is outside the allowed range: an integer >= 1",
    ),
    "a 4S4 design without its dampers": (
        lambda: control.design_strut({"accumulator_1_volume": 1e-3, "accumulator_2_volume": 2e-3}),
        ValueError,
        r"design: \['damper_1_coefficient', 'damper_2_coefficient'\] missing",
    ),
    "a switching rule with a zero threshold": (
        lambda: control.from_rule(control.SwitchingRule(upper_threshold=0.0)),
        ValueError,
        r"switching.upper_threshold = 0.0 m/s\^2 is outside the allowed range",
    ),
    "a rule without its thresholds": (
        lambda: control.rule_from_json({"hold_time_s": 0.5}),
        ValueError,
        r"rule: \['upper_threshold_m_s2', 'lower_threshold_m_s2', 'roll_rate_gain_m_s2_per_rad_s'\] missing",
    ),
    "a switching time at dt = -1 s": (
        lambda: control.switching_time(np.linspace(0.0, 1.0, 5), -1.0),
        ValueError,
        r"dt = -1.0 s is outside the allowed range",
    ),
    "the steering channel at dt = 0": (
        lambda: control.steering_signal(np.ones(5), 0.0),
        ValueError,
        r"dt = 0.0 s is outside the allowed range",
    ),
    "a ride weight of 2": (
        lambda: control.scenario_objective({}, {}, 2.0),
        ValueError,
        r"ride_weight = 2.0 \(-\) is outside the allowed range \[0, 1\]",
    ),
    "a spring cycle that sweeps the whole gas volume": (
        lambda: spring.periodic_response(spring.GasSpring(), 0.3, 1.0, n_steps=16),
        ValueError,
        r"displacement = 0.3 m is outside the allowed range \(-inf, V_s/A = 0.2037\) m",
    ),
    "a spring history of two lengths": (
        lambda: spring.displacement_response(spring.GasSpring(), jnp.zeros(5), jnp.zeros(7), 1e-3),
        ValueError,
        r"displacement of shape \(5,\) and displacement_rate of shape \(7,\)",
    ),
    "a circle of zero radius": (lambda: manoeuvre.CircularPath(0.0), ValueError, r"radius = 0.0 m is outside"),
    "a circle turning by half": (
        lambda: manoeuvre.CircularPath(40.0, turn=0.5),
        ValueError,
        r"turn = 0.5 is not one of 1.0 \(left\), -1.0 \(right\)",
    ),
    "a path whose stations go back": (
        lambda: manoeuvre.Path((15.0, 15.0, 70.0, 70.0, 110.0), (0.0, 3.0, 0.0)),
        ValueError,
        r"section_ends = .* m: expected the five stations of the sections' ends, positive and increasing",
    ),
    "a lane change by name": (
        lambda: manoeuvre.sample_lateral_acceleration("dlc", 1e-3, 3),
        TypeError,
        r"manoeuvre = 'dlc' is not an hpsjax.manoeuvre.DoubleLaneChange",
    ),
    "an envelope of a name": (lambda: road_module.enveloped("x"), TypeError, r"profile = 'x' is not"),
    "a gas model by name in isentrope": (
        lambda: gas.isentrope("bwr-ee", 3e6, 300.0, 2.0),
        TypeError,
        r"model = 'bwr-ee' is not an hpsjax.gas.GasModel",
    ),
    "a spring by name": (
        lambda: spring.periodic_response("sp", 0.01, 1.0),
        TypeError,
        r"spring = 'sp' is not an hpsjax.spring.GasSpring",
    ),
    # the design optimiser's start and steps
    "a start outside the box": (
        lambda: optimise(_ride_study(), {"accumulator_2_volume": 1.0}),
        ValueError,
        r"start\['accumulator_2_volume'\] = 1.0 .* is outside the allowed range",
    ),
    "a start of another study": (
        lambda: optimise(_ride_study(), {"volume": 1e-3}),
        ValueError,
        r"start: \['volume'\] are not variables of the study",
    ),
    "1.5 optimiser steps": (lambda: optimise(_ride_study(), steps=1.5), TypeError, r"steps = 1.5 is not an integer"),
    # metrics and batches
    "the RMS of no samples": (
        lambda: metrics.rms(jnp.ones(0)),
        ValueError,
        r"x has shape \(0,\): expected \(..., N\), N >= 1 samples",
    ),
    "the Wk RMS of a number": (
        lambda: metrics.wk_weighted_rms(3.0, 1e-3),
        ValueError,
        r"acceleration has shape \(\): expected",
    ),
    "a batch of a scalar": (
        lambda: parallel.batch_map(lambda x: 2 * x, chunk=2)(jnp.float64(3.0)),
        ValueError,
        r"a mapped argument is a scalar",
    ),
    "a chunk of 1.5": (lambda: parallel.chunked_vmap(lambda x: x, 1.5), ValueError, r"chunk = 1.5 \(elements\)"),
    "a gas spring of negative volume": (
        lambda: gas.polytropic_spring_rate(1.4, 3e6, -1e-4, 8e-4),
        ValueError,
        r"volume = -0.0001 m\^3 is outside the allowed range",
    ),
    # a wrong kind of vehicle, strut or record: a TypeError naming it, not an AttributeError from inside
    "a handling study of a quarter car": (
        lambda: design.handling_study(vehicle=QuarterCar()),
        TypeError,
        r"vehicle = QuarterCar\(.* is not a vehicle with roll: expected an hpsjax RollPlane or FullVehicle",
    ),
    "a handling study of a name": (
        lambda: design.handling_study(vehicle="defender"),
        TypeError,
        r"vehicle = 'defender' is not a vehicle with roll",
    ),
    "a handling study of a strut by name": (
        lambda: design.handling_study(strut="4s4"),
        TypeError,
        r"strut = '4s4' is not an hpsjax.Strut",
    ),
    "a ride study of a name": (
        lambda: design.ride_study(vehicle="defender"),
        TypeError,
        r"vehicle = 'defender' is not a vehicle: expected an hpsjax QuarterCar, RollPlane or FullVehicle",
    ),
    "a scenario of a quarter car": (
        lambda: control.scenario(vehicle=QuarterCar()),
        TypeError,
        r"vehicle = QuarterCar\(.* is not a roll plane: expected an hpsjax RollPlane",
    ),
    "a full-vehicle scenario of a roll plane": (
        lambda: control.full_vehicle_scenario(vehicle=RollPlane()),
        TypeError,
        r"vehicle = RollPlane\(.* is not a full vehicle: expected an hpsjax FullVehicle",
    ),
    "the ride roll stability of a quarter car": (
        lambda: control.ride_roll_stability(QuarterCar(), Strut()),
        TypeError,
        r"vehicle = QuarterCar\(.* is not a roll plane: expected an hpsjax RollPlane",
    ),
    "a controller without its parameters": (
        lambda: _fixed_control(None),
        TypeError,
        r"controller_params = None: controller_params is required with a controller; .*control.parameters\(vehicle, ",
    ),
    # arrays where a number is expected
    "a lane change sampled at two time steps": (
        lambda: manoeuvre.sample_lateral_acceleration(LANE_CHANGE, np.array([1e-3, 2e-3]), 3),
        ValueError,
        r"dt = .* s has shape \(2,\): expected a single number",
    ),
    "two ISO road tracks of two track widths": (
        lambda: road_module.two_track_iso8608("C", 10.0, np.array([1.486, 1.6]), seed=0),
        ValueError,
        r"track_width = .* m has shape \(2,\): expected a single number",
    ),
    "two paving tracks of two track widths": (
        lambda: road_module.two_track_belgian_paving(10.0, [1.486, 1.6], seed=0),
        ValueError,
        r"track_width = \[1.486, 1.6\] m has shape \(2,\): expected a single number",
    ),
    # text where a number is expected
    "a rule threshold as text": (
        lambda: control.rule_from_json(RULE_JSON | {"upper_threshold_m_s2": "1.0"}),
        TypeError,
        r"rule\['upper_threshold_m_s2'\] = '1.0' is not a number: expected a value in \(0, inf\) m/s\^2",
    ),
    "a rule hold time of None": (
        lambda: control.rule_from_json(RULE_JSON | {"hold_time_s": None}),
        TypeError,
        r"rule\['hold_time_s'\] = None is not a number",
    ),
    "a road profile of text": (
        lambda: road_module.SampledProfile(["a", "b"], [0.0, 0.0]),
        TypeError,
        r"distance = \['a', 'b'\] is not a number: expected a value in \(-inf, inf\) m",
    ),
    "a speed history of text": (
        lambda: manoeuvre.SpeedHistory(["a", "b"], [10.0, 12.0]),
        TypeError,
        r"SpeedHistory: times = \['a', 'b'\] is not a number",
    ),
    "a speed history of ragged speeds": (
        lambda: manoeuvre.SpeedHistory([0.0, 1.0], [[10.0], [12.0, 13.0]]),
        TypeError,
        r"SpeedHistory: speeds = .* is not a number: expected a value in \(0, inf\) m/s",
    ),
    # records checked when they are used
    "a relaxed rule of 'no'": (
        lambda: control.parameters(RollPlane(), 1e-3, switching=control.SwitchingRule(relaxed="no")),
        TypeError,
        r"switching.relaxed = 'no' is not a boolean: expected True or False",
    ),
    "a relaxed rule of 'no' in a run": (
        lambda: _fixed_control(
            control.parameters(QuarterCar(), 1e-3).replace(switching=control.SwitchingRule(relaxed="no"))
        ),
        TypeError,
        r"switching.relaxed = 'no' is not a boolean",
    ),
    "tilt compensation of 'no'": (
        lambda: control.parameters(RollPlane(), 1e-3, sensors=control.SensorModel(tilt_compensation="no")),
        TypeError,
        r"sensors.tilt_compensation = 'no' is not a boolean: expected True or False",
    ),
    "a NaN steering table": (
        lambda: control.parameters(RollPlane(), 1e-3, steering=np.full((10, 2), np.nan)),
        ValueError,
        r"steering = .*nan.* \(m/s\^2, m/s\^3\) is outside the allowed range",
    ),
    "a NaN steering table in a run": (
        lambda: _fixed_control(control.parameters(QuarterCar(), 1e-3).replace(steering=jnp.full((10, 2), jnp.nan))),
        ValueError,
        r"steering = .*nan.* \(m/s\^2, m/s\^3\) is outside the allowed range",
    ),
    # metrics: signals and options of the wrong kind
    "the RMS of text": (lambda: metrics.rms("abc"), TypeError, r"x = 'abc' is not a number"),
    "the Wk RMS of a complex signal": (
        lambda: metrics.wk_weighted_rms(jnp.ones(8) * 1j, 1e-3),
        TypeError,
        r"acceleration = .* is not a number: expected real values \(dtype complex128 given\) m/s\^2",
    ),
    "a VDV weighted 'no'": (
        lambda: metrics.vdv(jnp.ones(8), 1e-3, weighted="no"),
        TypeError,
        r"weighted = 'no' is not a boolean: expected True or False",
    ),
    "an FFT length of 300.7": (
        lambda: metrics.wk_weighted(jnp.ones(100), 1e-3, fft_length=300.7),
        TypeError,
        r"fft_length = 300.7 \(samples\) is not an integer",
    ),
    "an FFT length larger than the machine": (
        lambda: metrics.wk_weighted(jnp.ones(100), 1e-3, fft_length=10**12),
        ValueError,
        r"fft_length = 1000000000000 \(samples\) for 1 record\(s\) needs .* GiB, more than this machine's",
    ),
    "a static tyre load of another batch": (
        lambda: metrics.tyre_load_metrics(jnp.ones(10), jnp.ones(3)),
        ValueError,
        r"static_tyre_force has shape \(3,\): expected a shape that broadcasts to the tyre force's batch shape \(\)",
    ),
    # batches and meshes
    "a batch map on a mesh named by text": (
        lambda: parallel.batch_map(lambda x: x, mesh="cpu"),
        TypeError,
        r"mesh = 'cpu' is not a jax.sharding.Mesh",
    ),
    "a mesh of no devices": (lambda: parallel.batch_mesh([]), ValueError, r"devices = \[\]: a batch mesh needs"),
    "a padded batch of two sizes": (
        lambda: parallel.pad_batch((jnp.ones(3), jnp.ones(4)), 2),
        ValueError,
        r"the batch's leading sizes = \[3, 4\] \(elements\)",
    ),
    "a sharded batch of a scalar": (
        lambda: parallel.sharded_vmap(lambda x: 2 * x)(jnp.float64(3.0)),
        ValueError,
        r"a mapped argument is a scalar",
    ),
    "a chunked batch mapped along axis 1": (
        lambda: parallel.batch_map(lambda x: x, in_axes=1, chunk=2),
        ValueError,
        r"in_axes = 1: 0, None, or one entry per positional argument",
    ),
    "a batch of 1.5 elements": (
        lambda: parallel.padded_size(1.5, 2),
        TypeError,
        r"batch size n = 1.5 is not an integer",
    ),
    "100,000 host devices": (
        lambda: parallel.configure_cpu(100_000),
        ValueError,
        r"devices = 100000 is outside the allowed range \[1, 4096\]",
    ),
    # the driver and the integrator, called directly
    "a driver steering along no path": (
        lambda: driver_module.steering_angle(PreviewDriver(), None, 0.0, 0.0, 0.0, 0.0, 0.0, 10.0),
        TypeError,
        r"path = None is not a path: expected one with lateral_error\(x, y\)",
    ),
    "a driver at standstill": (
        lambda: driver_module.steering_angle(PreviewDriver(), LANE_CHANGE_PATH, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        ValueError,
        r"speed = 0.0 m/s is outside the allowed range \(0, inf\) m/s",
    ),
    "a driver of a dict": (
        lambda: driver_module.predicted_point({"gain": 1.0}, 0.0, 0.0, 0.0, 0.0, 0.0, 10.0),
        TypeError,
        r"driver = \{'gain': 1.0\} is not a driver: expected an hpsjax.driver.PreviewDriver",
    ),
    "a driver without a lag in its state rate": (
        lambda: driver_module.state_rate(PreviewDriver(lag_time=0.0), 0.0, LANE_CHANGE_PATH, 0, 0, 0, 0, 0, 10.0),
        ValueError,
        r"lag_time = 0.0 s is outside the allowed range",
    ),
    "an RK4 rate of another shape": (
        lambda: integrate.rk4_step(lambda y, u: jnp.ones((3, 2)), jnp.ones(2), 0.1, None, None, None),
        ValueError,
        r"rk4_step: the rate k1 has a leaf of shape \(3, 2\): expected the state's \(2,\)",
    ),
    "an RK4 step of NaN": (
        lambda: integrate.rk4_step(lambda y, u: -y, jnp.ones(2), np.nan, None, None, None),
        ValueError,
        r"dt = nan s is outside the allowed range",
    ),
    # the full vehicle's metrics of other trajectories, or of histories without what they read
    "full-vehicle metrics of a quarter car's history": (
        lambda: full_vehicle.summary_metrics(_bare_trajectory(**_history(body=1)), 1e-3),
        TypeError,
        r"summary_metrics: the trajectory is of a vehicle of 1 body coordinate\(s\), not of a full vehicle",
    ),
    "per-corner metrics without the tyre forces": (
        lambda: full_vehicle.per_corner_metrics(_bare_trajectory(compression=np.zeros((4, 10)))),
        ValueError,
        r"per_corner_metrics: the trajectory lacks the outputs \['tyre_force', 'gas_pressure', 'gas_temperature'\]",
    ),
    "the seat of a roll plane": (
        lambda: full_vehicle.seat_acceleration(_bare_trajectory(body_acceleration=np.zeros((2, 10))), (0.5, 0.2)),
        TypeError,
        r"seat_acceleration: the trajectory is of a vehicle of 2 body coordinate\(s\)",
    ),
    "a seat 100 m ahead of the CG": (
        lambda: full_vehicle.seat_acceleration(_full_trajectory(), (100.0, 0.0)),
        ValueError,
        r"seat_position = \(100, 0\) m is outside the allowed range: \|x\| <= wheelbase = 2.794 m",
    ),
    "a seat of NaN": (
        lambda: full_vehicle.seat_acceleration(_full_trajectory(), (np.nan, 0.0)),
        ValueError,
        r"seat_position = nan m is outside the allowed range",
    ),
    "course metrics of a path": (
        lambda: full_vehicle.course_metrics(_full_trajectory(), LANE_CHANGE_PATH),
        TypeError,
        r"course = Path\(.* is not an hpsjax.manoeuvre.Course",
    ),
    "a run that never reaches the course": (
        lambda: full_vehicle.course_metrics(_full_trajectory(x=-50.0), manoeuvre.double_lane_change_course()),
        ValueError,
        r"trajectory: the CG's X ranges over \[-50, -50\] m and never comes onto the course, \[0, 110\] m",
    ),
    "a circle's acceleration range that selects no sample": (
        lambda: full_vehicle.circle_metrics(
            _full_trajectory(), manoeuvre.SteadyStateCircle(), 1e-3, lateral_acceleration_range=(50.0, 60.0)
        ),
        ValueError,
        r"lateral_acceleration_range = \(50, 60\) m/s\^2 with start_time = 0 s selects 0 sample\(s\)",
    ),
    "a circle's acceleration range reversed": (
        lambda: full_vehicle.circle_metrics(
            _full_trajectory(), manoeuvre.SteadyStateCircle(), 1e-3, lateral_acceleration_range=(5.0, 1.0)
        ),
        ValueError,
        r"lateral_acceleration_range = \(5.0, 1.0\) m/s\^2 is outside the allowed range",
    ),
    "a circle at dt = 0": (
        lambda: full_vehicle.circle_metrics(_full_trajectory(), manoeuvre.SteadyStateCircle(), 0.0),
        ValueError,
        r"dt = 0.0 s is outside the allowed range",
    ),
    "a lane change as the circle": (
        lambda: full_vehicle.circle_metrics(_full_trajectory(), manoeuvre.double_lane_change_course(), 1e-3),
        TypeError,
        r"circle = Course\(.* is not an hpsjax.manoeuvre.SteadyStateCircle",
    ),
    # the strut's own functions
    "equivalent damping at two valve openings": (
        lambda: strut_module.equivalent_damping(Strut(), jnp.ones(2)),
        ValueError,
        r"valves has shape \(2,\): expected \(..., 3\)",
    ),
    "a charge of no strut": (
        lambda: strut_module.charge(None, 5000.0),
        TypeError,
        r"strut = None is not an hpsjax.Strut",
    ),
    # figures
    "time histories of two lengths": (
        lambda: plot.time_histories([0.0, 1.0, 2.0], {"x": [1.0, 2.0]}, "y"),
        ValueError,
        r"series\['x'\] has shape \(2,\): expected the shape of t, \(3,\)",
    ),
    "load distributions of no values": (
        lambda: plot.load_distributions({"metric": ([], "m/s^2")}),
        ValueError,
        r"samples\['metric'\] = .*: expected \(values, unit\) with at least one value",
    ),
}


@pytest.mark.parametrize("case", list(API_CASES))
def test_api_refuses_bad_input_naming_the_parameter(case):
    call, error, message = API_CASES[case]
    _ride_study()  # the design cases' study is built once, outside the timing
    start = time.perf_counter()
    with pytest.raises(error, match=message):
        call()
    assert time.perf_counter() - start < 2.0  # before compiling anything (the case's own simulation would take longer)


def test_simulate_warns_when_a_run_uses_up_its_gas_charge():
    # a 2 m bump at 20 m/s drives the piston through the gas volume: the returned trajectory is kept (to look at),
    # with a SimulationWarning naming what, when and what to change; a sound run gives none
    import warnings

    from hpsjax import SimulationWarning

    excitation = Excitation.from_road(HalfCosineBump(2.0, 0.5, start=0.5), 20.0, 0.4, 1e-3)
    with pytest.warns(SimulationWarning, match=r"simulate: a gas volume reached -?[0-9.e+-]+ m\^3 <= 0 at t = 0\.0"):
        trajectory = simulate(QuarterCar(), Strut(), excitation, 1e-3)
    assert float(np.min(trajectory.history["gas_volume"])) <= 0.0
    with warnings.catch_warnings():
        warnings.simplefilter("error", SimulationWarning)
        simulate(QuarterCar(), Strut(), Excitation.from_road(HalfCosineBump(0.03, 1.0), 5.0, 0.4, 1e-3), 1e-3)


def test_a_design_file_missing_strut_keys_is_named_as_such(tmp_path, capsys):
    # the design's strut table replaces the configuration's [strut] whole: a partial one is the design file's fault
    design_file = tmp_path / "partial.json"
    design_file.write_text(json.dumps({"strut": {"piston_area": 8e-4, "accumulator_volumes": [1e-4, 2e-4]}}))
    assert main(["simulate", BUMP_CONFIG, "--design", str(design_file)]) == 2
    assert_one_short_line(capsys.readouterr().err, "its 'strut' table lacks")


def test_design_loads_name_the_configuration_keys(tmp_path):
    from hpsjax.config.design import load_design

    text = (ROOT / "configs" / "design_ride.toml").read_text()
    text = text.replace("[design]", "[design]\nempty_sprung_mass = 900.0\ngross_sprung_mass = 500.0", 1)
    path = tmp_path / "design.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=r"\[design\] gross_sprung_mass = 500.0 kg is outside the allowed range"):
        load_design(path)


# ----- signals --------------------------------------------------------------------------------------------------

# A child that runs the real command; `hook` marks the phase at which the parent sends its signal.
CHILD = """
import sys, time
from pathlib import Path
import hpsjax.config.runner as runner, hpsjax.config as config, hpsjax.config.plot as plot
phase, marker = sys.argv[1], Path(sys.argv[2])
if phase == "run":
    real_run = config.run
    def run(spec):
        marker.write_text("running")
        return real_run(spec)
    config.run = run
else:  # a figure that takes long to write: the signal arrives while its temporary file exists (no run needed)
    config.run = lambda spec: (None, {"max_compression": 0.0})
    runner.run_warnings = lambda spec, metrics, trajectory: []
    def write_plot(spec, trajectory, path):
        Path(path).write_bytes(b"partial")
        marker.write_text("writing")
        time.sleep(60)
    plot.write_plot = write_plot
from hpsjax.cli import main
raise SystemExit(main(sys.argv[3:]))
"""


@pytest.mark.parametrize(
    ("phase", "sig", "code"),
    [
        ("run", signal.SIGINT, 130),
        ("write", signal.SIGTERM, 143),
        ("write", signal.SIGINT, 130),
    ],
)
def test_signal_stops_promptly_and_leaves_nothing(phase, sig, code, tmp_path):
    # in the run phase, 200 s of simulated time (400,000 steps) keeps XLA compiling and running for seconds when
    # the signal comes; the write phase needs no long run
    config = tmp_path / "long.toml"
    config.write_text(edited(BUMP, "road", duration="200.0") if phase == "run" else BUMP)
    marker, out = tmp_path / "marker", tmp_path / "out"
    out.mkdir()
    (out / "old.json").write_text("old")
    args = ["simulate", str(config), "--json", str(out / "old.json"), "--plot", str(out / "o.png")]
    env = os.environ | {"PYTHONPATH": str(ROOT)}
    child = subprocess.Popen(
        [sys.executable, "-c", CHILD, phase, str(marker), *args],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 120
        while not marker.exists() and child.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        assert child.poll() is None, child.communicate()
        time.sleep(0.3)
        sent = time.monotonic()
        child.send_signal(sig)
        _, err = child.communicate(timeout=30)
        answered = time.monotonic() - sent
    finally:
        child.kill()
    assert child.returncode == code, err
    assert answered < 3.0
    assert_one_short_line(err, "no output written")
    assert sorted(p.name for p in out.iterdir()) == ["old.json"]  # no temporary, the old output untouched
    assert (out / "old.json").read_text() == "old"
