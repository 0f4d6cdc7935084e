"""The experiment scripts: their physics at reduced size, their JSON schema and their command-line errors."""

import json
import subprocess
import sys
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
