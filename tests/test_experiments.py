"""The experiment scripts: their physics at reduced size, their JSON schema and their command-line errors."""

import json
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

EXPERIMENTS = Path(__file__).resolve().parents[1] / "experiments"
sys.path.insert(0, str(EXPERIMENTS))

import gas_models  # noqa: E402
import hysteresis  # noqa: E402
import ijcrt_tables  # noqa: E402
import spring_characteristics  # noqa: E402
import thermal_damping  # noqa: E402


def run_main(module, tmp_path, *extra):
    out = tmp_path / f"{module.__name__}.json"
    assert module.main(["--quick", "--json", str(out), "--plot", str(tmp_path), *extra]) == 0
    assert (tmp_path / f"{module.__name__}.png").stat().st_size > 1000
    return json.loads(out.read_text())


# ---------------------------------------------------------------------------------------------------------------
# IJCRT tables


def test_ijcrt_fit_reproduces_tables(tmp_path):
    data = run_main(ijcrt_tables, tmp_path)
    assert set(data) == {"piston_area_m2", "gas_volume_at_atmospheric_m3", "rows"}
    assert [r["load_N"] for r in data["rows"]] == [8829.0, 5886.0, 4414.0, 2943.0, 1471.0]
    assert set(data["rows"][0]) == {
        "load_N",
        "hydropneumatic_stiffness_N_per_m",
        "damping_xi07_N_s_per_m",
        "secant_stiffness_minus50mm_N_per_m",
        "secant_stiffness_plus50mm_N_per_m",
    }
    # a 50 mm bore and 6.7 L of gas at atmospheric pressure
    assert abs(data["piston_area_m2"] / 1.9635e-3 - 1) < 0.01
    assert abs(data["gas_volume_at_atmospheric_m3"] / 6.73e-3 - 1) < 0.01
    dev = ijcrt_tables.agreement(data["rows"])
    assert max(abs(v) for v in dev["stiffness"]) < 0.02
    assert max(abs(v) for v in dev["damping"]) < 0.02
    for key in ("secant_minus", "secant_plus", "damping_minus", "damping_plus"):
        assert max(abs(v) for v in dev[key] if v is not None) < 0.03


# ---------------------------------------------------------------------------------------------------------------
# Thermal damping


def test_thermal_damping_schema_and_closed_form(tmp_path):
    data = run_main(thermal_damping, tmp_path)
    assert set(data) == {"thermal_time_constant", "curves"}
    assert data["thermal_time_constant"] == 6.0
    keys = {
        "gas_model",
        "amplitude_m",
        "thermal_time_constant",
        "gamma",
        "frequency_hz",
        "loss_factor",
        "energy_per_cycle_J",
    }
    assert {c["gas_model"] for c in data["curves"]} == {"ideal-ee", "bwr-ee"}
    for c in data["curves"]:
        assert set(c) == keys
        assert len(c["frequency_hz"]) == len(c["loss_factor"]) == len(c["energy_per_cycle_J"])
        gamma, f = c["gamma"], np.asarray(c["frequency_hz"])
        a = 2 * np.pi * f * c["thermal_time_constant"]
        eta = (gamma - 1) * a / (1 + gamma * a**2)
        tol = 1e-3 if c["amplitude_m"] <= 1e-3 else 0.05
        np.testing.assert_allclose(c["loss_factor"], eta, rtol=tol)
    ideal = next(c for c in data["curves"] if c["gas_model"] == "ideal-ee")
    assert abs(ideal["gamma"] - 1.4) < 1e-3
    bwr = next(c for c in data["curves"] if c["gas_model"] == "bwr-ee")
    assert 1.40 < bwr["gamma"] < 1.5  # real-gas c_p/c_v of nitrogen at 3.1 MPa, 293 K (CoolProp: 1.46)


def test_full_frequency_grid_spans_the_brief():
    # the script's own full-run grid: from isothermal (f tau << 1) to adiabatic (f tau >> 1), three amplitudes
    f, amplitudes = thermal_damping.frequency_grid(quick=False)
    tau = thermal_damping._common.THERMAL_TIME_CONSTANT
    assert f.size >= 30 and f[0] * tau <= 1e-3 and f[-1] * tau >= 50
    assert np.all(np.diff(f) > 0) and len(amplitudes) == 3


# ---------------------------------------------------------------------------------------------------------------
# Hysteresis, spring characteristics


def test_hysteresis_first_law(tmp_path):
    data = run_main(hysteresis, tmp_path)
    assert data["gas_model"] == "bwr-ee"
    for loop in data["loops"]:
        assert loop["loop_energy_J"] > 0
        assert loop["first_law_relative_error"] < 1e-6


def test_spring_characteristics(tmp_path):
    data = run_main(spring_characteristics, tmp_path)
    x = np.asarray(data["displacement_m"])
    curves = {(c["equation_of_state"], c["process"]): np.asarray(c["force_N"]) for c in data["curves"]}
    a, v, p = data["piston_area_m2"], data["static_volume_m3"], data["static_pressure_Pa"]
    np.testing.assert_allclose(curves["ideal", "isothermal"], a * (p * v / (v - a * x) - 101325.0), rtol=1e-12)
    g = data["ideal_gamma"]
    np.testing.assert_allclose(curves["ideal", "adiabatic"], a * (p * (v / (v - a * x)) ** g - 101325.0), rtol=1e-12)
    meller = data["meller_rate_N_per_m"]
    np.testing.assert_allclose(data["static"]["ideal_isothermal"]["static_rate_N_per_m"], meller / 1.35, rtol=1e-12)
    np.testing.assert_allclose(data["static"]["ideal_adiabatic"]["static_rate_N_per_m"], meller * g / 1.35, rtol=1e-12)
    # the real gas is stiffer adiabatically, and all four characteristics pass through the static load
    assert (
        data["static"]["bwr_adiabatic"]["static_rate_N_per_m"]
        > data["static"]["ideal_adiabatic"]["static_rate_N_per_m"]
    )
    i0 = int(np.argmin(np.abs(x)))
    for force in curves.values():
        np.testing.assert_allclose(force[i0], curves["ideal", "isothermal"][i0], rtol=1e-9)


# ---------------------------------------------------------------------------------------------------------------
# Gas models


def test_modified_relative_error():
    ref = np.array([0.0, 1.0, 2.0, 1.0])
    assert gas_models.modified_relative_error(ref, ref) == 0.0
    np.testing.assert_allclose(gas_models.modified_relative_error(ref + 0.1, ref), 5.0)


def test_gas_models_lab_schema_and_truth(tmp_path):
    pytest.importorskip("CoolProp")
    data = run_main(gas_models, tmp_path, "--no-vehicle")
    models = set(gas_models.GAS_MODELS)
    assert {"reference", "reference-ee"} | set(gas_models.PAPER_MODELS) == models
    assert len(data["cases"]) == 2
    slow, fast = data["cases"]
    for case in data["cases"]:
        assert set(case["mre_vs_reference_ee_percent"]) == models == set(case["mre_vs_coolprop_percent"])
        assert case["mre_vs_reference_ee_percent"]["reference-ee"] == 0.0
        truth = case["mre_vs_coolprop_percent"]
        # the in-simulation truth is the independent CoolProp run (same EOS, another integrator) to 1e-5 of the range
        assert truth["reference-ee"] < 1e-3
        # of the paper's five models, BWR with the energy equation is the closest to the reference EOS with the EE
        assert truth["bwr-ee"] == min(truth[m] for m in gas_models.PAPER_MODELS) and truth["bwr-ee"] < 0.5
    # reference-ee's peak: about 14 MPa at 0.001 Hz (nearly isothermal), 20 MPa at 0.1 Hz; the adiabatic model
    # overshoots the slow case, where the gas has time to exchange its heat
    assert 12 < slow["peak_pressure_MPa"]["reference-ee"] < 16
    assert 17 < fast["peak_pressure_MPa"]["reference-ee"] < 24
    assert slow["peak_pressure_MPa"]["ideal-adiabatic"] > 1.2 * slow["peak_pressure_MPa"]["reference-ee"]
    # at 0.1 Hz (f tau = 0.6) the energy equation matters more than the real-gas EOS, as the paper found
    assert fast["model_differences_percent"]["energy_equation_matters_more"]


def test_command_line_errors(tmp_path, capsys):
    # as a script: one line on stderr, non-zero exit
    result = subprocess.run(
        [sys.executable, str(EXPERIMENTS / "thermal_damping.py"), "--tau", "-1"],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert result.returncode == 2
    expected = "thermal_damping.py: error: argument --tau: '-1' is not a finite number > 0"
    assert result.stderr.strip().splitlines() == [expected]
    import _common

    (tmp_path / "a_file").write_text("")  # a missing folder is created when written; a file in its place is refused
    for args in (["--points", "2"], ["--json", str(tmp_path / "a_file" / "x.json")]):
        assert _common.run(thermal_damping.main, args) == 2
        assert len(capsys.readouterr().err.strip().splitlines()) == 1
    with pytest.raises(SystemExit) as exit_info:
        hysteresis.main(["--bogus"])
    assert exit_info.value.code == 2
    assert _common.run(hysteresis.main, ["--amplitude", "1.0"]) == 2
    assert "amplitude" in capsys.readouterr().err


def test_semi_active_options_refused_before_any_simulation(tmp_path, capsys):
    """The unseen check's and the rule file's bad values end the script in one line (exit 2), before any run."""
    import semi_active

    not_json = tmp_path / "rule.json"
    not_json.write_text("not json")
    for args, word in (
        (["--quick", "--check-seeds", "4.5"], "--check-seeds"),
        (["--quick", "--check-sprung-masses", "heavy"], "--check-sprung-masses"),
        (["--quick", "--rule", str(not_json)], "--rule"),
        (["--quick", "--rule", str(tmp_path / "missing.json")], "missing.json"),
        (["--quick", "--release-pressure-rates", "nan"], "--release-pressure-rates"),
        (["--quick", "--release-pressure-rates", "-1"], "--release-pressure-rates"),
        (["--quick", "--damping-release-times", "-3"], "--damping-release-times"),
        (["--vehicle", "full", "--quick", "--damping-release-times", "3,3,0"], "--damping-release-times"),
    ):
        assert _common_run(semi_active.main, args) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and word in err[0], (args, err)


def _common_run(main, args):
    import _common

    return _common.run(main, args)


# ---------------------------------------------------------------------------------------------------------------
# Outputs and options refused before any computation


def test_script_outputs_that_would_be_lost_or_destroy_an_input_are_refused(tmp_path, monkeypatch):
    """`--json figs --plot figs` wrote the JSON as a file `figs` and then failed to make the folder (exit 2 after
    the run, the JSON left behind); `--json figs/ijcrt_tables.png --plot figs` lost the JSON under the figure
    (exit 0); an output named like an input (`--design`, `--rule`, `--handling`) replaced it; a read-only folder
    failed after the run; a 300-character name gave a 700-character message."""
    import argparse
    import os

    from hpsjax import _scripts
    from hpsjax._scripts import ScriptError, check_outputs

    monkeypatch.chdir(tmp_path)
    (tmp_path / "rule.json").write_text("{}")
    (tmp_path / "ro").mkdir()
    real = os.access
    monkeypatch.setattr(_scripts.os, "access", lambda p, mode, **k: Path(p).name != "ro" and real(p, mode, **k))
    cases = [
        ({"json": "figs", "plot": "figs"}, "is the --plot folder or a figure in it"),
        ({"json": "figs/ijcrt_tables.png", "plot": "figs"}, "is the --plot folder or a figure in it"),
        ({"json": "./rule.json", "plot": None}, "is the --rule file, an input"),
        ({"json": "ro/out.json", "plot": None}, "ro is not writable (permission denied)"),
        ({"json": None, "plot": "ro/figures"}, "ro is not writable (permission denied)"),
        ({"json": "x" * 300 + ".json", "plot": None}, "File name too long"),
        ({"json": None, "plot": "y" * 300}, "File name too long"),
    ]
    for paths, message in cases:
        args = argparse.Namespace(**{k: None if v is None else Path(v) for k, v in paths.items()})
        with pytest.raises(ScriptError, match=re.escape(message)) as error:
            check_outputs(args, {"--rule file": "rule.json"})
        assert len(str(error.value)) < 200
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ro", "rule.json"]


@pytest.mark.parametrize(
    ("script", "args", "word"),
    [
        ("thermal_damping", ["--quick", "--tau", "1e308"], "--tau = 1e+308 s is outside the allowed range (0, 1e+06]"),
        ("thermal_damping", ["--points", "100000000000"], "--points = 100000000000 is outside the allowed range"),
        ("gas_models_design", ["--quick", "--models", ""], "--models: expected comma-separated gas models"),
        ("semi_active", ["--quick", "--seeds", ""], "--seeds expects comma-separated numbers, got ''"),
        ("semi_active", ["--quick", "--check-sprung-masses", ""], "--check-sprung-masses (kg)"),
        ("driver_courses", ["--quick", "--gain", "-1"], "argument --gain: gain = -1.0"),
        ("driver_courses", ["--quick", "--lag-time", "nan"], "argument --lag-time"),
        ("driver_courses", ["--quick", "--json", "."], "--json .: is a directory"),
        ("thermal_scaling", ["--quick", "--json", "."], "--json .: is a directory"),
        ("benchmark", ["--quick", "--repeats", "0"], "--repeats = 0 is outside the allowed range [1, inf)"),
        ("benchmark", ["--quick", "--grad16-batch", "-1"], "--grad16-batch = -1 (loads) is outside"),
    ],
)
def test_script_options_refused_in_one_line_before_any_run(script, args, word, capsys, tmp_path, monkeypatch):
    """These ran (a NaN table and a failed JSON after the run for --tau 1e308; the defaults for an empty list;
    hours of frequencies), ended in a traceback (driver_courses' driver values and outputs), or wrote nowhere
    until the end (thermal_scaling --json .)."""
    import importlib

    import _common

    monkeypatch.chdir(tmp_path)
    module = importlib.import_module(script)
    start = time.perf_counter()
    assert _common.run(module.main, args) == 2
    assert time.perf_counter() - start < 2.0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and word in err[0], err
    assert list(tmp_path.iterdir()) == []


OPTIMISE = EXPERIMENTS.parent / "optimise"


@pytest.mark.parametrize(
    ("script", "args", "word"),
    [
        ("design_4s4", ["--quick", "--loads", "99999999999"], "--loads = 99999999999 is outside the allowed range"),
        ("ride", ["--quick", "--handling", "list.json"], "--handling list.json: expected the JSON of"),
        ("ride", ["--quick", "--handling", "h.json", "--json", "h.json"], "is the --handling file, an input"),
        ("handling", ["--quick", "--json", "."], "--json .: is a directory"),
    ],
)
def test_optimise_script_options_refused_in_one_line_before_any_run(script, args, word, capsys, tmp_path, monkeypatch):
    """--loads had no upper bound; `ride.py --handling` of a list was a traceback (TypeError), of a file it then
    overwrote with --json; handling.py and ride.py checked no output before their runs."""
    import importlib

    monkeypatch.chdir(tmp_path)
    (tmp_path / "list.json").write_text("[1, 2]")
    (tmp_path / "h.json").write_text('{"accumulator_1_volume_m3": 3e-4, "damper_1_coefficient_N_s_per_m": 5e3}')
    before = {p.name: p.read_text() for p in tmp_path.iterdir()}
    monkeypatch.syspath_prepend(str(OPTIMISE))
    for name in ("_common", "handling", "ride", "design_4s4"):  # optimise/_common, not experiments/_common
        monkeypatch.delitem(sys.modules, name, raising=False)
    module = importlib.import_module(script)
    monkeypatch.setattr(sys, "argv", [f"{script}.py", *args])
    start = time.perf_counter()
    assert module._common.main_guard(module.main) == 2
    assert time.perf_counter() - start < 2.0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and word in err[0], err
    assert {p.name: p.read_text() for p in tmp_path.iterdir()} == before
