"""Tests of the `hpsjax simulate` command and hpsjax.config: example configs, physics limits, bad input.

Runs that share a vehicle model, gas model and number of steps share one compilation, so most runs here use the
6000 steps of configs/bump.toml.
"""

import inspect
import json
import math
import re
import subprocess
import sys
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest
from helpers import BUMP, CONFIGS, ROOT, edited

import hpsjax
from hpsjax import config, road
from hpsjax.cli import main
from hpsjax.config import ConfigError, SimulationError, load_config, run, run_config
from hpsjax.config.load import history_floats_per_step
from hpsjax.config.reference import REFERENCE_PATH, reference_page
from hpsjax.config.runner import check_trajectory
from hpsjax.gas import GasModel
from hpsjax.simulation import Excitation, make_setup, simulate, summary_metrics
from hpsjax.strut import Strut
from hpsjax.vehicle import QuarterCar

EXAMPLES = ["bump", "csv", "sine", "iso8608_quarter_car", "roll_plane_dlc"]
REQUIRED_METRICS = [
    "max_compression",
    "max_extension",
    "peak_gas_pressure",
    "peak_gas_temperature",
    "rms_sprung_acceleration",
    "wk_rms_sprung_acceleration",
    "min_tyre_force",
]
ROLL_METRICS = ["rms_roll_angle", "peak_roll_angle"]


def write(tmp_path: Path, text: str, name: str = "run.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "hpsjax", *args],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
        check=False,
    )


# ----- the command ---------------------------------------------------------------------------------------


def test_version():
    result = cli("--version")
    assert result.returncode == 0
    assert result.stdout.strip() == f"hpsjax {hpsjax.__version__}"
    # one version number: the package's metadata, written from pyproject.toml
    import tomllib
    from pathlib import Path

    pyproject = tomllib.loads((Path(__file__).resolve().parents[1] / "pyproject.toml").read_text(encoding="utf-8"))
    assert hpsjax.__version__ == pyproject["project"]["version"]


def test_cli_bad_config_subprocess(tmp_path):
    cfg = write(tmp_path, edited(BUMP, "strut", accumulator_volumes="[-1e-4, 4e-4]"))
    out = tmp_path / "out.json"
    result = cli("simulate", str(cfg), "--json", str(out), "--plot", str(tmp_path / "out.png"))
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "[strut] accumulator_volumes" in lines[0], result.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.toml"]


# ----- example configurations -----------------------------------------------------------------------------


@pytest.mark.parametrize("name", EXAMPLES)
def test_example_configs_run(name, tmp_path):
    out = tmp_path / f"{name}.json"
    payload = run_config(CONFIGS / f"{name}.toml", json_path=out)
    written = json.loads(out.read_text())
    assert written == json.loads(json.dumps(payload))
    metrics = written["metrics"]
    roll_plane = written["config"]["vehicle"]["model"] == "roll-plane"
    for key in REQUIRED_METRICS + (ROLL_METRICS if roll_plane else []):
        assert isinstance(metrics[key], float) and math.isfinite(metrics[key]), key
    assert all(math.isfinite(v) for v in metrics.values())
    assert metrics["min_gas_volume"] > 0
    assert set(written) >= {"metrics", "config", "hpsjax_version", "n_steps", "dt"}
    assert written["n_steps"] == round(written["config"]["road"]["duration"] / written["dt"])
    assert metrics["peak_gas_pressure"] >= written["config"]["static"]["gas_pressure"]
    assert metrics["peak_gas_temperature"] >= written["config"]["strut"]["ambient_temperature"] - 1e-9


def test_config_echo_fills_defaults():
    spec = load_config(CONFIGS / "roll_plane_dlc.toml")
    echo = spec.resolved
    assert echo["vehicle"]["strut_spacing"] is None and echo["vehicle"]["roll_inertia"] == 545.0
    assert echo["strut"]["bump_travel"] == Strut().bump_travel
    assert echo["strut"]["valve3_open"] == 1.0 and echo["strut"]["bypass_valves_open"] == [0.0, 0.0]
    assert echo["manoeuvre"]["speed"] == echo["road"]["speed"] == 12.5
    assert spec.n_steps == round(echo["road"]["duration"] / 1e-3)  # the manoeuvre's duration
    assert len(echo["static"]["gas_volumes"]) == 2
    csv = load_config(CONFIGS / "csv.toml").resolved["road"]["path"]
    assert Path(csv) == (CONFIGS / "profile_example.csv").resolve()


def test_plot_of_roll_plane(tmp_path):
    spec = load_config(CONFIGS / "roll_plane_dlc.toml")
    trajectory, _ = run(spec)
    config.write_plot(spec, trajectory, tmp_path / "dlc.png")
    assert (tmp_path / "dlc.png").read_bytes()[:4] == b"\x89PNG"
    # the memory estimate made before the run bounds the history the run kept
    kept = sum(np.size(v) for v in trajectory.history.values()) / spec.n_steps
    assert kept <= history_floats_per_step(spec.vehicle) <= 1.3 * kept


# after the examples, so that the library call below reuses their compilation
def test_cli_bump_run_matches_library_call(tmp_path):
    out = tmp_path / "bump.json"
    result = cli("simulate", str(CONFIGS / "bump.toml"), "--json", str(out))
    assert result.returncode == 0, result.stderr
    assert [p.name for p in tmp_path.iterdir()] == ["bump.json"]  # no temporaries left
    payload = json.loads(out.read_text())
    assert payload["hpsjax_version"] == hpsjax.__version__
    assert payload["n_steps"] == 6000 and payload["dt"] == 5e-4

    # the same run written out by hand with the library
    dt, n = 5e-4, 6000
    vehicle = QuarterCar(sprung_mass=600.0, unsprung_mass=80.0, tyre_stiffness=275e3)
    strut = Strut(
        piston_area=8.0425e-4,
        accumulator_volumes=(1.5e-4, 2.5e-4),
        damper_coefficients=(3000.0, 3000.0),
        valve3_open=1.0,
        bypass_valves_open=(0.0, 0.0),
        gas=GasModel("bwr-ee", thermal_time_constant=6.0, ambient_temperature=293.15),
    )
    height, rate = road.sample_road(road.HalfCosineBump(height=0.03, length=1.0, start=1.0), 5.0, dt, n)
    excitation = Excitation(height[None], rate[None], jnp.zeros(2 * n + 1))
    expected = summary_metrics(simulate(vehicle, strut, excitation, dt), dt)
    for name, value in expected.items():
        assert payload["metrics"][name] == pytest.approx(float(value), rel=1e-9, abs=1e-12), name


def test_cli_plot_writes_png(tmp_path):
    out, png = tmp_path / "bump.json", tmp_path / "bump.png"
    assert main(["simulate", str(CONFIGS / "bump.toml"), "--json", str(out), "--plot", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "bump.json",
        "bump.png",
    ]  # no temporaries left


# ----- physics of the runs ---------------------------------------------------------------------------------


def bump_run(tmp_path, **road_changes):
    text = BUMP
    vehicle = {k: road_changes.pop(k) for k in ["tyre_stiffness"] if k in road_changes}
    solver = {k: road_changes.pop(k) for k in ["dt"] if k in road_changes}
    text = edited(edited(edited(text, "road", **road_changes), "vehicle", **vehicle), "solver", **solver)
    spec = load_config(write(tmp_path, text))
    trajectory, metrics = run(spec)
    return spec, {k: np.asarray(v) for k, v in trajectory.history.items()}, metrics


def test_bump_metrics_within_geometric_bounds(tmp_path):
    _, _, m = bump_run(tmp_path)
    static_tyre_deflection = 600.0 * 9.81 / 275e3 + 80.0 * 9.81 / 275e3
    assert 0.0 < m["max_compression"] < 0.03 + static_tyre_deflection
    assert m["min_tyre_force"] > 0.0  # in contact, so the unsprung mass cannot rise above road + deflection


def test_slow_bump_is_quasi_static(tmp_path):
    # 30 mm over 2 m at 0.2 m/s: a 10 s event, far below the 1.2 Hz body mode; the static load does not change,
    # so the strut keeps its static length and the body follows the road.
    _, h, m = bump_run(tmp_path, speed=0.2, length=2.0, start=0.2, duration=12.0, dt=2e-3)
    assert m["max_compression"] < 5e-4 and m["max_extension"] < 5e-4
    assert h["body_position"][0].max() == pytest.approx(0.03, abs=5e-4)
    assert m["rms_sprung_acceleration"] < 0.01


def test_rigid_tyre_wheel_follows_road(tmp_path):
    # tyre 100 x stiffer and the tyre stays in contact: the wheel follows the road, so compression = road - body
    spec, h, m = bump_run(tmp_path, tyre_stiffness=4e7, speed=2.0)
    assert m["min_tyre_force"] > 0.0
    road_height = np.asarray(spec.excitation.road_height)[0, : 2 * spec.n_steps : 2]
    residual = h["compression"][0] + h["body_position"][0] - road_height
    assert np.max(np.abs(residual)) < 3e-4  # the tyre deflects (F - F_static)/k_t < 0.3 mm
    assert m["max_compression"] > 0.3 * 0.03


def test_flat_road_stays_at_static_equilibrium(tmp_path):
    text = edited(BUMP, "road", height=None, length=None, start=None, kind='"flat"')
    _, m = run(load_config(write(tmp_path, text)))
    assert m["max_compression"] < 1e-9 and m["max_extension"] < 1e-9
    assert m["rms_sprung_acceleration"] < 1e-6


def test_roll_plane_symmetric_bump_does_not_roll(tmp_path):
    dlc = CONFIGS / "roll_plane_dlc.toml"
    head = dlc.read_text().split("[road]")[0]
    # as many steps as the double lane change (dt = 1 ms), so that the run reuses its compilation
    duration = load_config(dlc).n_steps * 1e-3
    road_text = (
        f'[road]\nkind = "bump"\nheight = 0.03\nlength = 1.0\nstart = 1.0\nspeed = 5.0\nduration = {duration!r}\n'
    )
    head += "[solver]\ndt = 1e-3\n"
    both = run(load_config(write(tmp_path, head + road_text)))[1]
    assert both["peak_roll_angle"] < 1e-9
    trajectory, left = run(load_config(write(tmp_path, head + road_text + 'tracks = "left"\n')))
    assert left["peak_roll_angle"] > 1e-3
    roll = np.asarray(trajectory.history["body_position"][1])
    first = roll[np.argmax(np.abs(roll) > 1e-4)]
    assert first > 0  # a bump under the left wheel lifts the left side first (positive roll)


# ----- bad configurations -----------------------------------------------------------------------------------

BAD = {
    "unknown section": (BUMP + "\n[stut]\npiston_area = 1e-3\n", "[stut]"),
    "unknown key": (edited(BUMP, "strut", acumulator_volumes="[1e-4, 4e-4]"), "acumulator_volumes"),
    "top-level key": ("dt = 1e-3\n" + BUMP, "dt"),
    "missing key": (edited(BUMP, "vehicle", sprung_mass=None), "[vehicle] sprung_mass"),
    "missing speed": (edited(BUMP, "road", speed=None), "[road] speed"),
    "wrong type": (edited(BUMP, "strut", piston_area='"big"'), "[strut] piston_area"),
    "bool for mass": (edited(BUMP, "vehicle", sprung_mass="true"), "[vehicle] sprung_mass"),
    "list length": (
        edited(BUMP, "strut", accumulator_volumes="[1e-4]"),
        "[strut] accumulator_volumes",
    ),
    "negative volume": (
        edited(BUMP, "strut", accumulator_volumes="[-1e-4, 4e-4]"),
        "[strut] accumulator_volumes",
    ),
    "valve range": (edited(BUMP, "strut", valve3_open="1.5"), "[strut] valve3_open"),
    "gas model": (edited(BUMP, "strut", gas_model='"bwr-e"'), "[strut] gas_model"),
    "temperature": (
        edited(BUMP, "strut", ambient_temperature="10.0"),
        "[strut] ambient_temperature",
    ),
    "tyre stiffness": (edited(BUMP, "vehicle", tyre_stiffness="0"), "[vehicle] tyre_stiffness"),
    "dt zero": (edited(BUMP, "solver", dt="0.0"), "[solver] dt"),
    "dt negative": (edited(BUMP, "solver", dt="-5e-4"), "[solver] dt"),
    "duration": (edited(BUMP, "road", duration="-1.0"), "[road] duration"),
    "duration short": (edited(BUMP, "road", duration="1e-4"), "[road] duration"),
    "bump length": (edited(BUMP, "road", length="-1.0"), "[road] length"),
    "road key of other kind": (edited(BUMP, "road", amplitude="0.01"), "[road] amplitude"),
    "bump out of reach": (edited(BUMP, "road", start="100.0"), "[road] start"),
    "roll key on quarter car": (
        edited(BUMP, "vehicle", roll_inertia="700.0"),
        "[vehicle] roll_inertia",
    ),
    "manoeuvre on quarter car": (
        BUMP + '\n[manoeuvre]\nkind = "double-lane-change"\n',
        "[manoeuvre]",
    ),
    "gas used up, valve 3 closed": (
        edited(BUMP, "strut", valve3_open="false", accumulator_volumes="[5e-5, 2.5e-4]"),
        "[strut] accumulator_volumes",
    ),
    "gas used up, valve 3 open": (
        edited(BUMP, "strut", accumulator_volumes="[3e-5, 4e-5]"),
        "[strut] accumulator_volumes",
    ),
    "road class": (
        edited(BUMP, "road", height=None, length=None, start=None, kind='"iso8608"', road_class='"Z"'),
        "[road] road_class",
    ),
    "csv missing": (
        edited(BUMP, "road", height=None, length=None, start=None, kind='"csv"', path='"nope.csv"'),
        "[road] path",
    ),
    "invalid toml": ("[vehicle\nmodel = 1\n", "invalid TOML"),
    # dt far beyond RK4's stability limit for the wheel-hop mode: refused before the run would diverge
    "dt beyond the wheel-hop limit": (
        edited(edited(BUMP, "solver", dt="0.05"), "road", duration="300.0"),
        "[solver] dt = 0.05 s is outside the allowed range",
    ),
    "dt beyond the thermal limit": (
        edited(BUMP, "strut", thermal_time_constant="1e-4"),
        "thermal_time_constant of 0.0001 s",
    ),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_config_fails_cleanly(case, tmp_path, capsys):
    text, key = BAD[case]
    cfg = write(tmp_path, text)
    out, png = tmp_path / "out.json", tmp_path / "out.png"
    code = main(["simulate", str(cfg), "--json", str(out), "--plot", str(png)])
    err = capsys.readouterr().err
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert key in lines[0], err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.toml"]  # nothing written, no temporaries


def test_missing_config_file(tmp_path, capsys):
    assert main(["simulate", str(tmp_path / "none.toml"), "--json", str(tmp_path / "o.json")]) == 2
    err = capsys.readouterr().err
    assert "not found" in err and len(err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


def test_outputs_in_new_folders_with_the_umask_permissions(tmp_path, capsys):
    import os

    out, png = tmp_path / "new" / "deeper" / "o.json", tmp_path / "figs" / "o.png"
    previous = os.umask(0o027)
    try:
        assert main(["simulate", str(CONFIGS / "bump.toml"), "--json", str(out), "--plot", str(png)]) == 0
    finally:
        os.umask(previous)
    assert out.stat().st_mode & 0o777 == 0o640 and png.stat().st_mode & 0o777 == 0o640
    assert sorted(p.name for p in out.parent.iterdir()) == ["o.json"]
    payload = json.loads(out.read_text())
    assert set(payload["units"]) == set(payload["metrics"]) | {"dt"}
    assert payload["units"]["peak_gas_pressure"] == "Pa" and payload["warnings"] == []


def test_without_json_the_metrics_are_printed_with_units(capsys):
    assert main(["simulate", str(CONFIGS / "bump.toml")]) == 0
    out = capsys.readouterr().out.splitlines()
    rows = {line.split()[0]: line.split()[1:] for line in out[2:]}
    assert rows["peak_gas_pressure"][1] == "Pa" and rows["max_compression"][1] == "m"
    assert float(rows["max_compression"][0]) > 0


def test_unknown_key_suggests_the_close_match(tmp_path):
    with pytest.raises(ConfigError, match=r"did you mean 'accumulator_volumes'"):
        load_config(write(tmp_path, edited(BUMP, "strut", acumulator_volumes="[1e-4, 4e-4]")))
    with pytest.raises(ConfigError, match=r"did you mean 'strut'"):
        load_config(write(tmp_path, BUMP + "\n[stut]\n"))


def test_used_up_gas_volume_in_a_run_is_an_error():
    spec = load_config(CONFIGS / "bump.toml")
    trajectory, _ = run(spec)
    volume = np.asarray(trajectory.history["gas_volume"]).copy()
    volume[0, 0, 1234] = -1e-6
    broken = trajectory._replace(history=trajectory.history | {"gas_volume": jnp.asarray(volume)})
    with pytest.raises(SimulationError, match=r"gas volume .* at t = 0.617 s: the charge is used up"):
        check_trajectory(broken, spec.dt)
    # the same failure after a step-to-step oscillation that grows: RK4's instability, not the charge
    compression = np.asarray(trajectory.history["compression"]).copy()
    compression[0, 1200:1234] += 1e-3 * (-2.0) ** np.arange(34) / 2.0**20
    diverged = broken._replace(history=broken.history | {"compression": jnp.asarray(compression)})
    with pytest.raises(SimulationError, match=r"at t = 0.617 s: numerical divergence"):
        check_trajectory(diverged, spec.dt)


# ----- the schema agrees with the library and the docs -------------------------------------------------------


def test_road_kinds_match_the_road_module():
    # road._ROAD_KINDS is the table behind road.make_road; the config must offer the same kinds and parameters
    assert set(config.ROAD_KIND_OPTIONS) == set(road._ROAD_KINDS)
    for kind, options in config.ROAD_KIND_OPTIONS.items():
        accepted = set(inspect.signature(road._ROAD_KINDS[kind]).parameters) - {"self"}
        assert {o.key for o in options} <= accepted, kind


def test_reference_doc_is_generated_from_the_schema():
    text = (ROOT / REFERENCE_PATH).read_text(encoding="utf-8")
    assert text == reference_page(), "regenerate with: python -m hpsjax.config.reference"


def test_schema_defaults_lie_in_their_allowed_ranges():
    options = [o for opts in config.SECTIONS.values() for o in opts]
    options += [o for opts in config.ROAD_KIND_OPTIONS.values() for o in opts]
    for option in options:
        if isinstance(option.default, (int, float)) and not isinstance(option.default, bool):
            assert option.inside(option.default), option.key
        if isinstance(option.default, tuple):
            assert all(option.inside(v) for v in option.default), option.key


# ----- engineering inputs -------------------------------------------------------------------------------------


def test_piston_diameter_and_speed_in_kmh_are_converted_once(tmp_path):
    text = edited(edited(BUMP, "strut", piston_area=None, piston_diameter="0.05"), "road", speed=None, speed_kmh="18.0")
    spec = load_config(write(tmp_path, text))
    assert spec.strut.piston_area == pytest.approx(math.pi * 0.05**2 / 4, rel=1e-15)
    assert spec.resolved["road"]["speed"] == pytest.approx(5.0, rel=1e-15)
    reference = load_config(CONFIGS / "bump.toml")
    np.testing.assert_allclose(spec.excitation.road_height, reference.excitation.road_height, rtol=1e-12)


@pytest.mark.parametrize(
    ("section", "changes", "message"),
    [
        ("strut", {"piston_diameter": "0.05"}, "piston_diameter and piston_area are both given"),
        ("road", {"speed_kmh": "18.0"}, "speed_kmh and speed are both given"),
        ("strut", {"piston_area": None}, "or give piston_diameter in m"),
        ("strut", {"piston_area": None, "piston_diameter": "-0.05"}, "[strut] piston_diameter = -0.05 m is outside"),
    ],
)
def test_engineering_inputs_exactly_one_of_a_pair(section, changes, message, tmp_path):
    with pytest.raises(ConfigError, match=re.escape(message)):
        load_config(write(tmp_path, edited(BUMP, section, **changes)))


def test_full_vehicle_speed_in_kmh(tmp_path):
    text = """
[vehicle]
model = "full-vehicle"
sprung_mass = 2400.0
unsprung_mass = [90.0, 85.0]
tyre_stiffness = [400e3, 380e3]
speed_kmh = 28.8

[strut]
piston_diameter = 0.0326
gas_model = "ideal-ee"
accumulator_volumes = [1.4e-4, 1.6e-4]

[road]
kind = "flat"
duration = 0.1
"""
    spec = load_config(write(tmp_path, text))
    assert spec.resolved["vehicle"]["speed"] == pytest.approx(8.0, rel=1e-15)
    assert spec.strut.piston_area == pytest.approx(math.pi * 0.0326**2 / 4, rel=1e-15)
    with pytest.raises(ConfigError, match=r"speed_kmh and speed are both given"):
        load_config(write(tmp_path, text.replace("speed_kmh = 28.8", "speed_kmh = 28.8\nspeed = 8.0")))


def test_plot_without_matplotlib_fails_before_the_run_and_the_core_runs(tmp_path):
    # matplotlib is the optional `plot` extra: without it, --plot is refused in one line before anything runs,
    # and a run without --plot works
    blocker = (
        "import sys, importlib.abc\n"
        "class Block(importlib.abc.MetaPathFinder):\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name == 'matplotlib' or name.startswith('matplotlib.'):\n"
        "            raise ModuleNotFoundError(name)\n"
        "sys.meta_path.insert(0, Block())\n"
        "import importlib.util\n"
        "importlib.util.find_spec = lambda name, *a: None if name.startswith('matplotlib') else _find(name, *a)\n"
    )
    script = tmp_path / "nompl.py"
    script.write_text(
        "import importlib.util\n_find = importlib.util.find_spec\n"
        + blocker
        + "from hpsjax.cli import main\nsys.exit(main(sys.argv[1:]))\n"
    )
    cfg = write(tmp_path, edited(BUMP, "road", duration="0.5"))
    out = tmp_path / "out.json"
    refused = subprocess.run(
        [sys.executable, str(script), "simulate", str(cfg), "--json", str(out), "--plot", str(tmp_path / "out.png")],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert refused.returncode == 2, refused.stderr
    lines = refused.stderr.strip().splitlines()
    assert len(lines) == 1 and "pip install 'hpsjax[plot]'" in lines[0], refused.stderr
    assert not out.exists()
    ran = subprocess.run(
        [sys.executable, str(script), "simulate", str(cfg), "--json", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert ran.returncode == 0, ran.stderr
    assert json.loads(out.read_text())["metrics"]


def test_levelled_single_accumulator_strut_round_trips_through_its_toml_table(tmp_path):
    """Every static choice of a strut (levelling, topology, valve law, tau scaling) is a `[strut]` key, so a
    design's TOML table runs as the design did, also away from the nominal load (where levelling matters)."""
    import tomllib

    from hpsjax import design

    strut = Strut(
        accumulator_volumes=(0.18e-3, 0.3e-3),
        levelling=True,
        accumulators=1,
        valve_law="quadratic",
        thermal_time_constant_reference_volume=0.2e-3,
        gas=GasModel("bwr-ee"),
    )
    text = design.strut_toml(strut)
    table = tomllib.loads(text)["strut"]
    assert table["levelling"] is True and table["accumulators"] == 1 and table["valve_law"] == "quadratic"
    run_text = edited(BUMP, "vehicle", sprung_mass="700.0", nominal_sprung_mass="600.0")
    start = run_text.index("[strut]")
    end = run_text.index("\n[", start)
    path = write(tmp_path, run_text[:start] + text + run_text[end:])
    spec = load_config(path)
    assert design.strut_table(spec.strut) == design.strut_table(strut)
    a = simulate(spec.vehicle, spec.strut, spec.excitation, spec.dt, outputs=("compression", "gas_pressure"))
    b = simulate(spec.vehicle, strut, spec.excitation, spec.dt, outputs=("compression", "gas_pressure"))
    np.testing.assert_array_equal(np.asarray(a.history["gas_pressure"]), np.asarray(b.history["gas_pressure"]))
    # levelling kept: 100 kg above the nominal load the strut still sits at its nominal position
    offset = lambda s: float(np.ravel(make_setup(spec.vehicle, s).charge.static_offset)[0])  # noqa: E731
    assert offset(spec.strut) == 0.0
    assert offset(strut.replace(levelling=False)) > 1e-3


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        ("levelling", "1", "[strut] levelling = 1: expected true or false"),
        ("accumulators", "3", "[strut] accumulators = 3 is outside the allowed range [1, 2]"),
        ("valve_law", '"cubic"', "[strut] valve_law = \"cubic\": expected one of 'linear', 'quadratic'"),
    ],
)
def test_static_strut_keys_are_checked(tmp_path, key, value, message):
    with pytest.raises(ConfigError, match=re.escape(message)):
        load_config(write(tmp_path, edited(BUMP, "strut", **{key: value})))


def test_simulate_warns_of_tyre_lift_off_and_end_stop_contact_with_numbers(tmp_path, capsys):
    """A 0.4 m bump at 10 m/s throws the wheel off the ground and drives the strut onto its bump stop: both are
    said on stderr and in the JSON's `warnings`, with the times and forces of the run's own history."""
    from hpsjax.cli import main

    config = write(tmp_path, edited(BUMP, "road", height="0.4", speed="10.0", duration="0.4"))
    out = tmp_path / "run.json"
    assert main(["simulate", str(config), "--json", str(out)]) == 0
    result = json.loads(out.read_text())
    stderr = capsys.readouterr().err
    lift = [w for w in result["warnings"] if w.startswith("tyre lift-off")]
    stop = [w for w in result["warnings"] if w.startswith("end-stop contact: the bump stop")]
    assert len(lift) == 1 and len(stop) == 1 and all(w in stderr for w in lift + stop)
    assert result["metrics"]["min_tyre_force"] == 0.0 and result["metrics"]["peak_end_stop_force"] > 1e4
    assert f"peak force {result['metrics']['peak_end_stop_force'] / 1e3:.3g} kN" in stop[0]
    # the bump of the documented example stays on the ground and off the stops: no such warning
    assert main(["simulate", str(write(tmp_path, BUMP)), "--json", str(out)]) == 0
    assert not [w for w in json.loads(out.read_text())["warnings"] if "lift-off" in w or "end-stop" in w]


def test_script_outputs_in_missing_folders_are_accepted_and_created_only_when_written(tmp_path):
    """The quick start's `--json results/design_4s4.json` on a fresh clone: a missing folder is no error, nothing
    is created before the run, and writing creates it; a file where a folder should be is refused."""
    import argparse

    from hpsjax._scripts import ScriptError, check_outputs, write_json

    target = tmp_path / "results" / "deeper" / "out.json"
    check_outputs(argparse.Namespace(json=target, plot=None))
    assert not (tmp_path / "results").exists()
    write_json(target, {"a": 1})
    assert json.loads(target.read_text()) == {"a": 1}
    (tmp_path / "file").write_text("")
    with pytest.raises(ScriptError, match="is not a directory"):
        check_outputs(argparse.Namespace(json=tmp_path / "file" / "out.json", plot=None))


# ----- outputs that would destroy inputs or be lost, found before the run ---------------------------------------


@pytest.mark.parametrize(
    ("arguments", "key"),
    [
        (["simulate", "run.toml", "--json", "run.toml"], "--json 'run.toml': is the configuration file"),
        (["simulate", "run.toml", "--plot", "./run.toml"], "--plot 'run.toml': is the configuration file"),
        (["simulate", "run.toml", "--json", "link.toml"], "--json 'link.toml': is the configuration file"),
        (["simulate", "run.toml", "--design", "d.json", "--json", "d.json"], "is the --design file"),
        (["simulate", "csv.toml", "--json", "profile.csv"], "is the road profile file ([road] path)"),
        (["optimise", "run.toml", "--json", "run.toml"], "--json 'run.toml': is the configuration file"),
    ],
)
def test_an_output_never_overwrites_an_input(arguments, key, tmp_path, capsys, monkeypatch):
    # `hpsjax simulate run.toml --json run.toml` ran and replaced the configuration with its JSON (likewise the
    # road's CSV and the design file); now refused before the run, every input as it was
    monkeypatch.chdir(tmp_path)
    (tmp_path / "run.toml").write_text(BUMP)
    (tmp_path / "link.toml").symlink_to(tmp_path / "run.toml")
    (tmp_path / "d.json").write_text("{}")
    (tmp_path / "profile.csv").write_text("0,0\n1,0.01\n2,0\n")
    (tmp_path / "csv.toml").write_text(
        edited(BUMP, "road", height=None, length=None, start=None, kind='"csv"', path='"profile.csv"')
    )
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    assert main(arguments) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and key in err and len(err) < 400, err
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before


def test_run_config_refuses_to_overwrite_its_configuration(tmp_path):
    path = write(tmp_path, BUMP)
    with pytest.raises(ConfigError, match=r"--json .*: is the configuration file"):
        run_config(path, json_path=path)
    assert path.read_text() == BUMP


@pytest.mark.parametrize("json_name", ["figs", "figs/loads.png", "figs/time_histories.png"])
def test_optimise_refuses_a_json_that_is_the_plot_folder_or_a_figure(json_name, tmp_path, capsys, monkeypatch):
    # `--json figs --plot figs` ran the whole study and then failed, leaving an empty folder; `--json
    # figs/loads.png` silently lost the JSON under the figure (exit 0)
    monkeypatch.chdir(tmp_path)
    config = str(ROOT / "configs" / "design_ride.toml")
    assert main(["optimise", config, "--json", json_name, "--plot", "figs"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "is the --plot folder or one of its figures" in err, err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "arguments",
    [
        ["simulate", "run.toml", "--json", "ro/out.json"],
        ["simulate", "run.toml", "--plot", "ro/deeper/out.png"],
        ["optimise", "run.toml", "--plot", "ro/figures"],
    ],
)
def test_an_output_folder_that_cannot_be_written_is_refused_before_the_run(arguments, tmp_path, capsys, monkeypatch):
    # a read-only folder (chmod 555, for a user other than root) failed only when the outputs were written, after
    # the run; os.access is what the check asks (root may write anywhere, so the test answers for it)
    import os

    from hpsjax.config import runner

    monkeypatch.chdir(tmp_path)
    (tmp_path / "run.toml").write_text(BUMP)
    (tmp_path / "ro").mkdir()
    real = os.access
    monkeypatch.setattr(runner.os, "access", lambda p, mode, **k: Path(p).name != "ro" and real(p, mode, **k))
    assert main(arguments) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "the folder 'ro' is not writable" in err, err
    assert list((tmp_path / "ro").iterdir()) == []


@pytest.mark.parametrize(
    ("content", "name", "key"),
    [
        (b"\xff\xfe{}", "d.json", "design file d.json: not UTF-8 text (byte 0xff at offset 0)"),
        (b"[" * 100_000 + b"]" * 100_000, "d.json", "design file d.json: cannot be read as JSON (nested too deeply)"),
        (None, "a\0b.json", "--design: a file name cannot contain a NUL character"),
    ],
)
def test_a_bad_design_file_is_named(content, name, key, tmp_path, capsys, monkeypatch):
    # these were "--design: 'utf-8' codec can't decode ...", "the configuration is nested too deeply" and
    # "--design: embedded null byte"
    monkeypatch.chdir(tmp_path)
    if content is not None:
        (tmp_path / name).write_bytes(content)
    assert main(["simulate", str(CONFIGS / "bump.toml"), "--design", name]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and key in err, err


DESIGN_VARIABLES = (
    'variables = { "strut.accumulator_volumes[1]" = [1e-4, 1e-3], "strut.damper_coefficients[1]" = [1000.0, 15000.0] }'
)


@pytest.mark.parametrize(
    ("variables", "base", "message"),
    [
        (
            'variables = { "vehicle.tyre_stiffness" = [1e5, 1e300] }',
            {},
            r"'vehicle.tyre_stiffness' = \[100000.0, 1e\+300\]: the upper bound 1e\+300 N/m is outside "
            r"the allowed range of \[vehicle\] tyre_stiffness, \[1, 1e12\] N/m",
        ),
        (
            'variables = { "strut.accumulator_volumes[0]" = [1e-9, 1e-8] }',
            {},
            r"the lower bound 1e-09 m\^3 is outside the allowed range of \[strut\] accumulator_volumes",
        ),
        (
            'variables = { "strut.accumulator_volumes[0]" = [1e-7, 2e-7] }',
            {"valve3_open": "false", "accumulator_volumes": "[3e-4, 4e-4]"},
            r": the start design \(the box centre, strut.accumulator_volumes\[0\] = 1.414e-07\) cannot run: "
            r".*accumulator 1 alone holds 1.414e-07 m\^3",
        ),
    ],
)
def test_design_bounds_that_cannot_run_are_refused_before_the_optimisation(variables, base, message, tmp_path):
    # such boxes ran the whole study to a NaN optimum: exit 0 with NaN in the JSON, or a traceback (ValueError:
    # cannot write the non-finite value nan to TOML)
    from hpsjax.config.design import load_design

    text = edited((CONFIGS / "design_ride.toml").read_text(), "strut", **base).replace(DESIGN_VARIABLES, variables)
    with pytest.raises(ConfigError, match=r"^\[design\] variables.*" + message):
        load_design(write(tmp_path, text))


def test_a_non_finite_optimum_is_one_line_and_writes_nothing(tmp_path, capsys, monkeypatch):
    # a box whose designs fail in the run (here: the study's result made NaN) ended in a traceback from
    # strut_toml, or exited 0 with NaN in the JSON
    from types import SimpleNamespace

    from hpsjax import design

    def nan_study(study, **kwargs):
        return {}, SimpleNamespace(design={k: float("nan") for k in study.box.centre()}, objective=float("nan"))

    monkeypatch.setattr(design, "run_study", nan_study)
    code = main(["optimise", str(CONFIGS / "design_ride.toml"), "--json", str(tmp_path / "o.json")])
    err = capsys.readouterr().err
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and "[design] variables: the optimisation reached" in err, err
    assert list(tmp_path.iterdir()) == []


def test_a_failed_write_removes_the_folders_it_made(tmp_path):
    from hpsjax._files import write_together

    def fail(temporary):
        raise OSError(28, "No space left on device")

    with pytest.raises(OSError):
        write_together({tmp_path / "a" / "b" / "o.json": lambda t: t.write_text("{}"), tmp_path / "c" / "o.png": fail})
    assert list(tmp_path.iterdir()) == []


def test_json_outputs_write_non_finite_values_as_null(tmp_path, capsys):
    """A diverged load of a Monte Carlo (NaN) or an overflowed objective (inf) in `hpsjax optimise`'s and the
    scripts' JSON: standard JSON (null), which every reader takes; before, the command wrote Python's `NaN` and
    the scripts stopped with a traceback (`allow_nan=False`) after the whole run."""
    import math

    from hpsjax._files import json_text
    from hpsjax._scripts import write_json

    data = {"metric": [0.5, float("nan"), np.float64(np.inf)], "best": -math.inf, "nested": {"x": (1.0, math.nan)}}
    expected = {"metric": [0.5, None, None], "best": None, "nested": {"x": [1.0, None]}}
    assert json.loads(json_text(data)) == expected
    out = tmp_path / "out.json"
    write_json(out, data)
    assert json.loads(out.read_text()) == expected
    write_json(None, {"a": math.nan})
    assert json.loads(capsys.readouterr().out) == {"a": None}
