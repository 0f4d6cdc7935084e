"""Design studies: variables by path, gradients (finite differences, forward = reverse), optimiser, constraints,
grid cross-check, loads, warnings, files, the full vehicle."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hpsjax import design
from hpsjax.design import diagnostics
from hpsjax.gas import GasModel
from hpsjax.parallel import chunked_vmap
from hpsjax.road import HalfCosineBump
from hpsjax.simulation import Excitation, simulate, summary_metrics
from hpsjax.strut import Strut
from hpsjax.vehicle import QuarterCar

DT = 2e-3


def strut50(**changes):
    """The 50 mm strut these tests were sized for (the default strut is a 32 mm one since issue 11)."""
    return Strut(**{"piston_area": 1.9635e-3, "accumulator_volumes": (1.0e-4, 4.0e-4), **changes})


RIDE_VARIABLES = design.ride_variables(volume=(0.1e-3, 1.0e-3))


def short_ride_study(constraints=None, height=0.04, variables=RIDE_VARIABLES, vehicle=None, strut=None, **changes):
    excitation = Excitation.from_road(HalfCosineBump(height, 1.0, 0.5), 5.0, 0.9, DT)
    strut = strut or strut50(valve3_open=1.0, bypass_valves_open=(1.0, 1.0))
    return design.Study(
        name="ride",
        vehicle=vehicle or QuarterCar(),
        strut=strut,
        excitation=excitation,
        dt=DT,
        variables=variables,
        metric="wk_rms_sprung_acceleration",
        constraints=constraints or design.Constraints(),
        **changes,
    )


X0 = {"accumulator_2_volume": 0.3e-3, "damper_2_coefficient": 4000.0}


@pytest.fixture(scope="module")
def ride():
    """The default short study and its jitted `evaluate` (compiled once for the tests that share it)."""
    study = short_ride_study()
    return study, jax.jit(study.evaluate)


def test_objective_gradient_matches_central_differences_and_forward_equals_reverse(ride):
    study, evaluate = ride

    def f(x):
        return evaluate(x)[0]

    forward = design.value_and_grad(study.replace(gradient="forward"))(X0)[1]
    reverse = design.value_and_grad(study.replace(gradient="reverse"))(X0)[1]
    for name in X0:
        h = X0[name] * 1e-5
        fd = (f({**X0, name: X0[name] + h}) - f({**X0, name: X0[name] - h})) / (2 * h)
        assert abs(float(fd)) > 0  # the metric depends on the variable, so the comparison means something
        assert abs(float(reverse[name]) / float(fd) - 1) < 1e-5
        assert abs(float(forward[name]) / float(reverse[name]) - 1) < 1e-10


def test_gradient_mode_auto_follows_the_number_of_variables():
    assert short_ride_study().gradient_mode == "forward"
    many = tuple(
        design.Variable(f"strut.{k}", 0.5 * v, 2.0 * v)
        for k, v in [
            ("piston_area", 2e-3),
            ("valve3_coefficient", 100.0),
            ("bump_travel", 0.1),
            ("rebound_travel", 0.1),
            ("valve_time_constant", 0.05),
        ]
    )
    assert short_ride_study(variables=many).gradient_mode == "reverse"
    with pytest.raises(ValueError, match="gradient"):
        short_ride_study(gradient="backward")


def test_vehicle_and_gas_variables_by_path_have_exact_gradients():
    variables = (
        design.Variable("vehicle.tyre_stiffness", 2e5, 8e5, name="kt"),
        design.Variable("strut.gas.thermal_time_constant", 1.0, 20.0, scale="linear"),
    )
    study = short_ride_study(variables=variables)
    x = {"kt": 3e5, "strut.gas.thermal_time_constant": 4.0}
    vehicle, strut = study.configure(x)
    assert float(vehicle.tyre_stiffness) == 3e5 and float(strut.gas.thermal_time_constant) == 4.0
    _, grad = design.value_and_grad(study)(x)
    f = jax.jit(study.objective)
    for name in x:
        h = x[name] * 1e-5
        fd = (f({**x, name: x[name] + h}) - f({**x, name: x[name] - h})) / (2 * h)
        assert abs(float(fd)) > 0 and abs(grad[name] / float(fd) - 1) < 1e-5


@pytest.mark.parametrize(
    "path, message",
    [
        ("strut.damper_law", "static choice"),
        ("strut.accumulator_volume[0]", "no field 'accumulator_volume'"),
        ("strut.accumulator_volumes", "add an index"),
        ("strut.accumulator_volumes[2]", "outside"),
        ("wheel.tyre_stiffness", "not of the form"),
        ("vehicle.nominal_sprung_mass", "float field"),
    ],
)
def test_bad_variable_paths_are_refused(path, message):
    with pytest.raises(ValueError, match=message):
        short_ride_study(variables=(design.Variable(path, 1.0, 2.0),))


def test_box_scaling_round_trip_and_bounds():
    log = design.Variable("strut.piston_area", 1e-3, 4e-3)
    linear = design.Variable("strut.valve3_open", 0.0, 1.0, scale="linear")
    for v, x in ((log, 2.5e-3), (linear, 0.3)):
        assert abs(float(v.to_value(v.to_unconstrained(x))) / x - 1) < 1e-12
        assert v.lower <= float(v.to_value(-50.0)) and float(v.to_value(50.0)) <= v.upper
    assert abs(log.centre() - 2e-3) < 1e-15 and abs(linear.centre() - 0.5) < 1e-15
    with pytest.raises(ValueError, match="upper bound of v"):
        design.Variable("strut.piston_area", 2.0, 1.0, name="v")
    with pytest.raises(ValueError, match="log-scaled"):
        design.Variable("strut.valve3_open", 0.0, 1.0)


def test_optimiser_recovers_a_known_optimum():
    study = short_ride_study()
    target = {"accumulator_2_volume": 0.37e-3, "damper_2_coefficient": 6100.0}

    def bowl(x):  # a smooth function of the design with its minimum at `target`, inside the box
        return sum(jnp.log(x[k] / target[k]) ** 2 * (1 + i) for i, k in enumerate(target)) + 1.0

    result = design.optimise(
        study,
        {"accumulator_2_volume": 0.12e-3, "damper_2_coefficient": 1200.0},
        steps=40,
        tolerance=1e-14,
        objective=bowl,
        warn=False,
    )
    for k, v in target.items():
        assert abs(result.design[k] / v - 1) < 1e-4
    # a converged optimum says nothing about the step limit
    assert result.converged and not [w for w in result.warnings if "step limit" in w]


def test_constraint_handling_keeps_the_design_feasible(ride):
    # a tight pressure limit that the unconstrained optimum (soft, large volume) would not bind, but small
    # volumes violate: the optimiser must end feasible
    start = {"accumulator_2_volume": 0.1e-3, "damper_2_coefficient": 1000.0}
    _, aux = ride[1](start)
    limit = 0.97 * float(aux["peak_gas_pressure"])
    study = short_ride_study(design.Constraints(peak_gas_pressure=limit, full_stroke=False))
    _, aux_tight = jax.jit(study.evaluate)(start)
    assert not bool(aux_tight["feasible"])  # the starting design violates the limit
    result = design.optimise(study, start, steps=20, warn=False)
    assert result.aux["feasible"]
    assert result.aux["peak_gas_pressure"] <= limit


def test_metric_bound_constraint():
    study = short_ride_study(design.Constraints(bounds=(design.Bound("max_compression", upper=0.02),)))
    _, aux = jax.jit(study.evaluate)(X0)
    g = aux["constraint_values"]["max_compression_upper"]
    assert abs(float(g) - (float(aux["metrics"]["max_compression"]) / 0.02 - 1)) < 1e-12
    assert bool(aux["feasible"]) == (float(aux["metrics"]["max_compression"]) <= 0.02)


def test_reduced_design_run_beats_grid():
    study = short_ride_study()
    summary, result = design.run_study(study, steps=12, grid=5, progress=False)
    assert summary["grid"]["points"] == 25
    assert result.objective <= 1.01 * summary["grid"]["best_objective"]
    assert np.isfinite(result.objective) and result.evaluations >= 2
    assert set(summary["static_state"]) == {
        "static_pressure_Pa",
        "static_gas_temperature_K",
        "connected_gas_volume_m3",
        "piston_area_m2",
        "stroke_to_bump_m",
        "full_stroke_pressure_Pa",
        "strut",  # the index of the strut whose full-stroke pressure binds first (0 on a quarter car)
    }
    assert summary["static_state"]["strut"] == 0
    assert not [w for w in result.warnings if "best grid point" in w]
    # stopped after one step from the box centre, the optimiser is behind the grid: the user is told, with numbers
    summary, result = design.run_study(study, steps=1, grid=5, progress=False)
    assert not summary["gradient_no_worse_than_grid_within_1pct"]
    (said,) = [w for w in result.warnings if "best grid point" in w]
    assert f"{summary['grid']['best_objective']:.6g}" in said and said in summary["warnings"]


def test_preset_objective_is_the_simulators_metric():
    # the preset's objective is summary_metrics' value of a plain simulate() of the same vehicle and strut
    study = design.handling_study(dt=8e-3)
    d = {"accumulator_1_volume": 0.3e-3, "damper_1_coefficient": 6000.0}
    j, aux = jax.jit(study.evaluate)(d)
    strut = Strut(
        levelling=True,
        valve3_open=0.0,
        bypass_valves_open=(0.0, 0.0),
        accumulator_volumes=(0.3e-3, 0.4e-3),
        damper_coefficients=(6000.0, 3000.0),
    )
    traj = simulate(design.defender_roll_plane(), strut, study.excitation, 8e-3)
    assert abs(float(aux["metric"]) / float(summary_metrics(traj, 8e-3)["rms_roll_angle"]) - 1) < 1e-12
    assert float(j) >= float(aux["metric"])


def test_full_stroke_pressure_uses_the_gas_model():
    # the published handling optimum of the 50 mm strut, V1 = 0.234 L: 40 MPa with the ideal-gas exponent, about
    # 60 MPa on the BWR isentrope (issue 11; CoolProp's reference EOS gives 56.7 MPa)
    d = {"accumulator_1_volume": 0.234e-3, "damper_1_coefficient": 15000.0}
    state = {
        gas: design.handling_study(
            strut=Strut(piston_area=1.9635e-3, bump_travel=0.1, gas=GasModel(gas)), dt=0.01
        ).static_state(d)["full_stroke_pressure_Pa"]
        for gas in ("ideal-adiabatic", "bwr-ee")
    }
    assert 39e6 < state["ideal-adiabatic"] < 41e6
    assert 55e6 < state["bwr-ee"] < 65e6


def test_load_statistics_and_robust_gradient():
    study = short_ride_study()
    masses = np.linspace(500.0, 700.0, 4)
    sweep = design.load_sweep(study, X0, masses, chunk=3)  # two chunks, the second padded
    assert sweep["metric"].shape == (4,) and np.all(np.isfinite(sweep["metric"]))
    # a different load really changes the response (the charge is fixed at the nominal load)
    assert np.ptp(sweep["metric"]) > 1e-3 * np.mean(sweep["metric"])
    value, grad = design.robust_gradient(study, X0, masses, "mean")
    assert abs(value - np.mean(sweep["objective"])) < 1e-9 * abs(value)
    f = jax.jit(design.robust_objective(study, masses, "mean"))
    h = 1e-5 * X0["damper_2_coefficient"]
    fd = (
        f({**X0, "damper_2_coefficient": X0["damper_2_coefficient"] + h})
        - f({**X0, "damper_2_coefficient": X0["damper_2_coefficient"] - h})
    ) / (2 * h)
    assert abs(grad["damper_2_coefficient"] / float(fd) - 1) < 1e-5


def test_chunked_vmap_equals_a_loop():
    f = chunked_vmap(lambda x: {"y": jnp.sin(x) * x}, 3)
    x = np.linspace(0.0, 2.0, 7)
    assert np.array_equal(f(x)["y"], np.asarray([np.sin(v) * v for v in x]))


def test_effective_damping_ratio_falls_with_load_and_matches_the_closed_form():
    study = short_ride_study()
    zeta = [float(design.effective_damping_ratio(study, X0, m)) for m in (450.0, 600.0, 750.0)]
    # heavier load: higher static pressure and smaller gas volume, so a stiffer spring and heavier mass, the same c
    assert zeta[0] > zeta[1] > zeta[2] > 0
    # ideal-adiabatic gas: k = n p A^2/V exactly
    ideal = short_ride_study(strut=strut50(gas=GasModel("ideal-adiabatic"), valve3_open=1.0))
    s = design.static_response(ideal, X0)
    st = ideal.static_state(X0)
    k = 1.4 * st["static_pressure_Pa"] * st["piston_area_m2"] ** 2 / st["connected_gas_volume_m3"]
    assert abs(float(s["spring_stiffness"]) / k - 1) < 1e-3  # n = c_p0/c_v0 at 293 K = 1.4003


def test_load_distribution_is_documented_range():
    dist = design.LoadDistribution()
    m = dist.sample(2000, seed=1)
    assert m.min() >= dist.empty and m.max() <= dist.gross
    assert abs(m.mean() - 0.5 * (dist.empty + dist.gross)) < 0.02 * (dist.gross - dist.empty)


# ---------------------------------------------------------------------------------------------------------------
# Warnings


def test_warnings_for_lift_off_and_end_stop_contact(ride):
    # a 12 cm bump at 5 m/s: the wheel is thrown off the road and the strut (3 cm of bump travel) hits its stop
    study = short_ride_study(
        height=0.12, strut=strut50(valve3_open=1.0, bypass_valves_open=(1.0, 1.0), bump_travel=0.03)
    )
    warnings = diagnostics.run_warnings(study, X0)
    lift = [w for w in warnings if w.startswith("tyre lift-off")]
    stop = [w for w in warnings if w.startswith("end-stop contact: the bump stop")]
    assert lift and "minimum tyre force 0 N" in lift[0] and " s in all" in lift[0]
    assert stop and "kN" in stop[0]
    # the 4 cm bump of the default study neither lifts the wheel nor reaches a stop
    default, evaluate = ride
    assert diagnostics.run_warnings(default, X0, evaluate(X0)[1]) == []


def test_warning_for_an_optimum_at_a_bound():
    study = short_ride_study()
    at = {"accumulator_2_volume": 1.0e-3, "damper_2_coefficient": 4000.0}
    (warning,) = diagnostics.bound_warnings(study, at)
    assert "upper bound of accumulator_2_volume" in warning and "0.001" in warning
    assert diagnostics.bound_warnings(study, X0) == []
    # a bound that is a physical limit says so instead of asking for a wider box
    volume, damper = RIDE_VARIABLES
    limited = short_ride_study(variables=(dataclasses.replace(volume, reason="package space: 1 L"), damper))
    (warning,) = diagnostics.bound_warnings(limited, at)
    assert "the bound is physical (package space: 1 L)" in warning and "widen" not in warning


def test_ride_preset_bypass_setting_unmasks_damper_2():
    """The 4S4 ride setting with both bypass valves open masks damper 2 (the strut's damping spans 634-1274 N s/m
    over 1-15 kN s/m); `ride_study(bypass_valves_open=(1, 0))` leaves branch 2's damping to damper 2."""
    open_both = design.ride_study(duration=0.1)
    assert open_both.strut.bypass_valves_open == (1.0, 1.0)
    assert any("bypass valve 2" in w for w in diagnostics.masking_warnings(open_both, open_both.box.centre()))
    closed_2 = design.ride_study(duration=0.1, bypass_valves_open=(1.0, 0.0))
    assert closed_2.strut.bypass_valves_open == (1.0, 0.0) and closed_2.strut.valve3_open == 1.0
    assert diagnostics.masking_warnings(closed_2, closed_2.box.centre()) == []
    with pytest.raises(ValueError, match="bypass_valves_open"):
        design.ride_study(duration=0.1, bypass_valves_open=(1.0, 1.5))


def test_full_stroke_constraint_at_the_gross_load():
    """`Constraints(full_stroke_sprung_mass=...)`: the full-stroke pressure is also limited at the heaviest load,
    where the levelled strut's gas (charged at the nominal load, ride height restored by oil) is compressed to
    p = load/A in a smaller volume; checked against `charge` + `full_stroke_pressure` computed directly."""
    from hpsjax.strut import charge

    strut = strut50(valve3_open=0.0, bypass_valves_open=(0.0, 0.0), levelling=True)
    nominal, gross = 600.0, 760.0  # kg
    study = short_ride_study(strut=strut, constraints=design.Constraints(full_stroke_sprung_mass=gross), batch=1)
    x = {"accumulator_2_volume": 0.3e-3, "damper_2_coefficient": 4000.0}
    _, aux = study.evaluate_one(x)
    g = 9.81
    laden = charge(study.apply(x), nominal * g, gross * g)
    assert float(laden.static_offset) == 0.0  # levelled
    expected = float(design.full_stroke_pressure(study.apply(x), laden))
    at_nominal = float(design.full_stroke_pressure(study.apply(x), charge(study.apply(x), nominal * g)))
    assert expected > 1.3 * at_nominal
    assert aux["full_stroke_pressure"] == pytest.approx(expected, rel=1e-12)
    assert aux["constraint_values"]["stroke"] == pytest.approx(expected / 40e6 - 1.0, rel=1e-12)


def test_warning_for_static_damping_and_frequency_outside_the_usual_range():
    # a 2,500 kg corner on the default strut: soft damping relative to the mass (the heavy-vehicle case)
    study = short_ride_study(vehicle=QuarterCar(sprung_mass=2500.0), strut=strut50(piston_area=4e-3))
    warnings = diagnostics.static_warnings(study, X0)
    assert any(w.startswith("static damping ratio 0.") and "2500 kg per strut" in w for w in warnings)
    ratio = float(design.static_response(study, X0)["damping_ratio"])
    assert ratio < diagnostics.USUAL_DAMPING_RATIO[0]


def test_warning_for_masked_design_variables():
    study = short_ride_study()  # bypass valves open at 3000 N s/m: damper 2 barely changes the strut's damping
    (warning,) = diagnostics.masking_warnings(study, X0)
    assert warning.startswith("bypass valve 2") and "little effect" in warning
    closed = short_ride_study(strut=strut50(valve3_open=0.0))
    assert any("valve 3 is closed" in w for w in diagnostics.masking_warnings(closed, X0))
    stiff_bypass = short_ride_study(strut=strut50(valve3_open=1.0, bypass_valves_open=(0.0, 0.0)))
    assert diagnostics.masking_warnings(stiff_bypass, X0) == []


def test_warning_for_loads_outside_the_charge_range():
    # levelled (as the presets): at 1500 kg the gas left at rest is less than the piston sweeps over the stroke
    levelled = strut50(valve3_open=1.0, bypass_valves_open=(1.0, 1.0), levelling=True)
    study = short_ride_study(strut=levelled, constraints=design.Constraints(peak_gas_pressure=20e6))
    (warning,) = diagnostics.load_warnings(study, X0, [500.0, 600.0, 1500.0])
    assert warning.startswith("1 of 3 Monte Carlo loads (sprung mass 1500-1500 kg)") and "full-stroke" in warning
    assert "all but used up" in warning
    assert diagnostics.load_warnings(short_ride_study(), X0, [550.0, 650.0]) == []
    sinking = short_ride_study(strut=strut50(valve3_open=1.0, levelling=False))
    assert any("bump stop" in w for w in diagnostics.load_warnings(sinking, X0, [600.0, 2000.0]))


# ---------------------------------------------------------------------------------------------------------------
# Files


def test_strut_toml_round_trip_through_the_configuration(tmp_path):
    import tomllib

    from hpsjax import config

    strut = Strut(
        accumulator_volumes=(0.21e-3, 0.9e-3),
        damper_coefficients=(9000.0, 2500.0),
        bypass_valves_open=(0.0, 1.0),
        valve3_open=1.0,
        gas=GasModel("bwr-ee", thermal_time_constant=4.0),
    )
    text = design.strut_toml(strut, comment="optimised strut")
    assert tomllib.loads(text)["strut"] == design.strut_table(strut)
    run_text = (
        '[vehicle]\nmodel = "quarter-car"\nsprung_mass = 600.0\nunsprung_mass = 80.0\n'
        "tyre_stiffness = 400e3\n\n" + text + '\n[road]\nkind = "bump"\nheight = 0.03\nlength = 1.0\n'
        "start = 1.0\nspeed = 5.0\nduration = 0.6\n\n[solver]\ndt = 2e-3\n"
    )
    path = tmp_path / "run.toml"
    path.write_text(run_text)
    spec = config.load_config(path)
    assert design.strut_table(spec.strut) == design.strut_table(strut)
    a = simulate(spec.vehicle, spec.strut, spec.excitation, spec.dt, outputs=("gas_pressure",))
    b = simulate(spec.vehicle, strut, spec.excitation, spec.dt, outputs=("gas_pressure",))
    assert np.array_equal(np.asarray(a.history["gas_pressure"]), np.asarray(b.history["gas_pressure"]))


def test_worked_example_runs(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "optimise" / "worked_example.py"
    assert len(script.read_text().splitlines()) < 60
    done = subprocess.run(
        [sys.executable, str(script), "--quick"], capture_output=True, text=True, timeout=900, cwd=tmp_path
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert "handling: V1 = " in done.stdout and "ride: V2 = " in done.stdout and "over 8 loads" in done.stdout
    assert "[strut]" in done.stdout


# ---------------------------------------------------------------------------------------------------------------
# The command line: hpsjax optimise, and hpsjax simulate --design


def _design_config(tmp_path, design_table: str):
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "configs" / "design_ride.toml").read_text()
    text = text.split("[design]")[0] + "[design]\n" + design_table
    path = tmp_path / "design.toml"
    path.write_text(text)
    return path


def test_optimise_command_and_simulate_with_its_design(tmp_path, capsys):
    import json

    from hpsjax.cli import main

    config = _design_config(
        tmp_path, 'steps = 2\nloads = 2\nvariables = { "strut.damper_coefficients[1]" = [1000.0, 15000.0] }\n'
    )
    out, figures = tmp_path / "design.json", tmp_path / "figures"
    assert main(["optimise", str(config), "--json", str(out), "--plot", str(figures)]) == 0
    assert sorted(p.name for p in figures.iterdir()) == ["loads.png", "time_histories.png"]
    result = json.loads(out.read_text())
    assert set(result["design"]) == {"strut.damper_coefficients[1]"}
    assert result["units"]["wk_rms_sprung_acceleration"] == "m/s^2" and isinstance(result["warnings"], list)
    assert result["strut"]["damper_coefficients"][1] == result["design"]["strut.damper_coefficients[1]"]
    assert len(result["loads"]["metric"]) == 2
    # the optimised strut, run by `hpsjax simulate`, gives the optimum's metric
    sim = tmp_path / "sim.json"
    assert main(["simulate", str(config), "--design", str(out), "--json", str(sim)]) == 0
    metrics = json.loads(sim.read_text())["metrics"]
    assert abs(metrics["wk_rms_sprung_acceleration"] / result["metric"] - 1) < 1e-9


def test_optimise_command_on_the_full_vehicle_and_simulate_with_its_design(tmp_path):
    """`hpsjax optimise` on a full-vehicle TOML (configs/design_full_vehicle.toml, two steps): a full-vehicle
    objective with its unit, warnings per axle, and the optimised strut run by `hpsjax simulate --design` gives the
    optimum's metric."""
    import json
    from pathlib import Path

    from hpsjax.cli import main

    text = (Path(__file__).resolve().parents[1] / "configs" / "design_full_vehicle.toml").read_text()
    config = tmp_path / "full.toml"
    config.write_text(text.replace("steps = 4", "steps = 2").replace("loads = 3", "loads = 2"))
    out = tmp_path / "design.json"
    assert main(["optimise", str(config), "--json", str(out)]) == 0
    result = json.loads(out.read_text())
    assert result["objective_name"] == "wk_rms_seat_acceleration"
    assert result["units"]["wk_rms_seat_acceleration"] == "m/s^2" and result["units"]["rms_pitch_angle"] == "rad"
    assert result["strut"]["levelling"] is True
    sim = tmp_path / "sim.json"
    assert main(["simulate", str(config), "--design", str(out), "--json", str(sim)]) == 0
    metrics = json.loads(sim.read_text())["metrics"]
    assert abs(metrics["wk_rms_seat_acceleration"] / result["metric"] - 1) < 1e-9


@pytest.mark.parametrize(
    "table, message",
    [
        ('variables = { "strut.foo[0]" = [1.0, 2.0] }\n', "no field 'foo'"),
        ('variables = { "strut.piston_area" = [2e-3, 1e-3] }\n', "upper > lower"),
        ('objective = "comfort"\nvariables = { "strut.piston_area" = [1e-3, 2e-3] }\n', "expected one of"),
        ("steps = 3\n", "missing required key"),
    ],
)
def test_bad_design_tables_fail_in_one_line(tmp_path, capsys, table, message):
    from hpsjax.cli import main

    assert main(["optimise", str(_design_config(tmp_path, table))]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("hpsjax optimise: error: [design]") and message in err and "\n" not in err


# ----- the full vehicle --------------------------------------------------------------------------------------


def test_study_simulates_the_full_vehicle_and_checks_every_corner():
    """A `Study` on `FullVehicle` (issue 13): its metric is the full vehicle's own (`simulate` + its metrics), its
    batch evaluation equals single evaluations, and the static state and full-stroke constraint are those of the
    more heavily loaded rear struts (the CG moved back)."""
    from hpsjax import full_vehicle as fv
    from hpsjax.strut import charge

    vehicle, strut = fv.defender_110()
    # 60 % of the body on the rear axle, so that one axle's struts carry more (the preset is balanced 50/50)
    vehicle = dataclasses.replace(vehicle, cg_to_front_axle=0.6 * vehicle.wheelbase)
    strut = strut.replace(levelling=True)
    excitation = fv.road_excitation(vehicle, DT, 150, 5.0, HalfCosineBump(0.03, 1.0, 0.3))
    study = design.Study(
        vehicle=vehicle,
        strut=strut,
        excitation=excitation,
        dt=DT,
        variables=design.handling_variables(),
        metric="wk_rms_seat_acceleration",  # a metric only the full vehicle has
        batch=2,
    )
    x = {"accumulator_1_volume": 0.16e-3, "damper_1_coefficient": 6000.0}
    j, aux = study.evaluate_one(x)
    assert aux["feasible"] and j == pytest.approx(aux["metric"], rel=1e-12)  # no constraint active
    reference = fv.summary_metrics(simulate(vehicle, study.apply(x), excitation, DT), DT)
    assert aux["metric"] == pytest.approx(float(reference["wk_rms_seat_acceleration"]), rel=1e-10)
    assert aux["max_compression"] == pytest.approx(float(reference["max_compression"]), rel=1e-10)
    # a batch of three in calls of two (the second padded) equals one evaluation per load, in order
    masses = vehicle.sprung_mass + np.array([-100.0, 0.0, 250.0])
    batch = study.evaluate_batch({k: np.full(3, v) for k, v in x.items()}, masses)[0]
    single = [study.evaluate_one(x, m)[0] for m in masses]
    np.testing.assert_allclose(batch, single, rtol=1e-12)
    assert single[1] == pytest.approx(j, rel=1e-12) and single[0] != pytest.approx(j, rel=1e-6)
    # static state: the more heavily loaded rear struts have the highest full-stroke pressure
    state = study.static_state(x)
    assert state["strut"] in (2, 3)
    rear_load = float(vehicle.strut_load(vehicle.sprung_mass)[2])
    ch = charge(study.apply(x), rear_load)
    assert state["static_pressure_Pa"] == pytest.approx(float(ch.static_pressure), rel=1e-12)
    front = charge(study.apply(x), float(vehicle.strut_load(vehicle.sprung_mass)[0]))
    assert state["full_stroke_pressure_Pa"] > float(design.full_stroke_pressure(study.apply(x), front))
    assert aux["full_stroke_pressure"] == pytest.approx(state["full_stroke_pressure_Pa"], rel=1e-12)
    rear = design.static_response(study, x, strut=2)
    assert float(rear["sprung_mass_per_strut"]) == pytest.approx(rear_load / 9.81, rel=1e-12)


def test_full_vehicle_design_script_quick(tmp_path):
    """`optimise/design_4s4.py --vehicle full --quick` end to end (slow: about 6 minutes on 2 cores): the JSON's
    handling and ride sections with the static state, the grid, the cone strikes and the Monte Carlo, and optima
    that improve on the start."""
    import json
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "optimise" / "design_4s4.py"
    out = tmp_path / "full.json"
    done = subprocess.run(
        [sys.executable, str(script), "--vehicle", "full", "--quick", "--loads", "4", "--json", str(out)],
        capture_output=True,
        text=True,
        timeout=1800,
        cwd=tmp_path,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    result = json.loads(out.read_text())
    assert result["vehicle"] == "full" and result["quick"] is True
    static_keys = (
        "static_pressure_Pa",
        "static_gas_temperature_K",
        "connected_gas_volume_m3",
        "piston_area_m2",
        "stroke_to_bump_m",
        "full_stroke_pressure_Pa",
    )
    for name in ("handling", "ride"):
        section = result[name]
        for key in (*static_keys, "design", "objective", "start_objective", "grid", "warnings", "feasible", "strut"):
            assert key in section, (name, key)
        assert section["objective"] < section["start_objective"]
        assert section["objective"] <= section["grid"]["best_objective"] * 1.05
        assert section["static_state_strut"] in ("FL", "FR", "RL", "RR")
    h = result["handling"]
    assert h["objective_name"] == "rms_roll_on_course" and isinstance(h["cone_strikes"], int)
    assert h["feasible"] and h["full_stroke_pressure_Pa"] <= 40e6
    mc = result["montecarlo"]
    assert mc["loads"] == 4 and len(mc["per_load_objective"]) == 4 and 0.0 <= mc["handling"]["feasible_fraction"] <= 1.0
    assert 2000.0 <= min(mc["sprung_mass_kg"]) and max(mc["sprung_mass_kg"]) <= 3040.0


def _bowl(x):
    """A smooth function of the ride design with its minimum (1.0) at a small accumulator 2, whose full stroke
    from rest compresses the gas past the 40 MPa limit."""
    target = {"accumulator_2_volume": 0.105e-3, "damper_2_coefficient": 6100.0}
    return sum(jnp.log(x[k] / target[k]) ** 2 * (1 + i) for i, k in enumerate(target)) + 1.0


@pytest.fixture(scope="module")
def tiny():
    """A 0.3 s ride study with the ideal-gas strut, one design per call: the cheapest `evaluate_one` to compile."""
    return design.Study(
        vehicle=QuarterCar(),
        strut=strut50(valve3_open=1.0, bypass_valves_open=(1.0, 1.0), gas=GasModel("ideal-adiabatic")),
        excitation=Excitation.from_road(HalfCosineBump(0.04, 1.0, 0.2), 5.0, 0.3, DT),
        dt=DT,
        variables=RIDE_VARIABLES,
        batch=1,
    )


@pytest.fixture(scope="module")
def stopped(tiny):
    """Two L-BFGS steps towards `_bowl`'s minimum: stopped by the step limit, still descending, at an infeasible
    design (the run of finding 5 and 6, in 3 s)."""
    start = {"accumulator_2_volume": 0.13e-3, "damper_2_coefficient": 1200.0}
    return design.optimise(tiny, start, steps=2, objective=_bowl, warn=False)


def test_optimiser_warns_when_its_step_limit_stops_it_while_still_progressing(stopped):
    assert not stopped.converged and len(stopped.history) == 3
    (said,) = [w for w in stopped.warnings if "step limit" in w]
    # the numbers: the step count and the last step's change of the optimised objective, and the advice
    before, after = (float(_bowl(h["design"])) for h in stopped.history[-2:])
    assert after < before * (1 - 1e-3)
    assert "steps = 2) before converging" in said and f"from {before:.6g} to {after:.6g}" in said
    assert f"{100 * (after / before - 1):+.3g} %" in said and "run more steps" in said
    # (a converged run says nothing: test_optimiser_recovers_a_known_optimum)


def test_violated_constraints_at_the_optimum_are_warnings_with_value_and_limit(tiny, stopped):
    _, aux = tiny.evaluate_one(X0)
    checks = aux["hard_constraints"]
    assert set(checks) == {"peak_gas_pressure", "full_stroke_pressure", "bump_travel", "rebound_travel", "liftoff"}
    assert aux["feasible"] and all(c["satisfied"] for c in checks.values())
    assert design.constraint_warnings(tiny, aux) == []
    # the small accumulator 2 of the stopped run: not feasible, and its warnings say why, with value and limit
    assert not stopped.aux["feasible"]
    (said,) = [w for w in stopped.warnings if w.startswith("constraint violated")]
    stroke = stopped.aux["hard_constraints"]["full_stroke_pressure"]
    assert not stroke["satisfied"] and stroke["value"] == stopped.aux["full_stroke_pressure"] > 40e6
    assert said.startswith("constraint violated at the optimum: the full-stroke gas pressure")
    assert f"{stroke['value'] / 1e6:.4g} MPa, above the 40 MPa limit" in said


@pytest.mark.parametrize(
    "variable, message",
    [
        (design.Variable("strut.valve3_open", 0.05, 1.5, scale="linear"), r"upper bound 1\.5 .*\[0, 1\]"),
        (design.Variable("strut.bypass_valves_open[1]", 0.0, 1.9, scale="linear"), r"upper bound 1\.9 .*\[0, 1\]"),
        (
            design.Variable("strut.accumulator_volumes[1]", -1e-4, 1e-3, scale="linear", name="v2"),
            r"'v2' \(strut\.accumulator_volumes\[1\]\): its lower bound -0\.0001 .*m\^3.*\(0, inf\)",
        ),
        (design.Variable("strut.damper_coefficients[1]", -1e3, 1e4, scale="linear"), r"lower bound -1000\.0 .*N s/m"),
        (design.Variable("vehicle.tyre_stiffness", -1e5, 3e5, scale="linear"), r"lower bound -100000\.0 .*N/m"),
        (design.Variable("strut.gas.thermal_time_constant", -1.0, 3.0, scale="linear"), r"lower bound -1\.0 .* s "),
    ],
)
def test_a_box_outside_a_fields_physical_range_is_refused(variable, message):
    with pytest.raises(ValueError, match=message):
        short_ride_study(variables=(variable,))


def test_a_box_at_a_fields_physical_limits_is_accepted():
    study = short_ride_study(variables=(design.Variable("strut.valve3_open", 0.0, 1.0, scale="linear"),))
    assert study.names == ("strut.valve3_open",)


def test_diverged_grid_points_are_null_and_a_warning():
    """A stiff damper on a light wheel with a coarse step: the largest damping coefficients diverge. Before, an
    overflowed J was written as 1.8e308, a diverged run whose strut was thrown past its rebound stop (J = 0: it
    compresses nothing) was the grid's best point, and nothing was said."""
    import json

    dt = 3e-3
    vehicle = QuarterCar(unsprung_mass=40.0)
    study = design.Study(
        vehicle=vehicle,
        strut=Strut(valve3_open=0.0, gas=GasModel("ideal-adiabatic")),
        dt=dt,
        metric="max_compression",
        metric_scale=0.01,
        batch=8,
        excitation=Excitation.from_road(HalfCosineBump(0.05, 1.0, start=2.0), 10.0, 0.5, dt, vehicle),
        variables=[design.Variable("strut.damper_coefficients[0]", 1e3, 8e4)],
    )
    g = design.grid_search(study, 8)
    values = g["values"]
    bad = [i for i, v in enumerate(values) if v is None]
    assert bad == [6, 7] and g["diverged"] == 2
    assert all(np.isfinite(v) and v < 1e300 for v in values if v is not None)
    json.dumps(g, allow_nan=False)  # standard JSON
    assert g["best_objective"] == min(v for v in values if v is not None) > 0
    (said,) = g["warnings"]
    axis = g["axes"]["strut.damper_coefficients[0]"]
    assert said.startswith("2 of 8 grid points diverged or are not finite")
    assert all(f"{axis[i]:.4g}" in said for i in bad) and "smaller dt (now 0.003 s)" in said


def test_a_bound_at_a_physical_limit_is_named():
    valve = design.Variable("strut.valve3_open", 0.05, 1.0, scale="linear")
    assert design.physical_limit(valve, "upper") == "1 is the physical limit of valve3_open (valve 3 fully open)"
    assert design.physical_limit(valve, "lower") is None
    bypass = design.Variable("strut.bypass_valves_open[0]", 0.0, 0.8, scale="linear")
    assert "fully closed" in design.physical_limit(bypass, "lower") and design.physical_limit(bypass, "upper") is None
    assert design.physical_limit(design.Variable("strut.piston_area", 1e-3, 4e-3), "upper") is None


def test_an_optimum_at_a_physical_limit_is_not_told_to_widen_the_box():
    study = short_ride_study(variables=(design.Variable("strut.valve3_open", 0.05, 1.0, scale="linear"),))
    (said,) = diagnostics.bound_warnings(study, {"strut.valve3_open": 0.9954})
    assert "physical limit" in said and "valve 3 fully open" in said and "widen" not in said
    (said,) = diagnostics.bound_warnings(study, {"strut.valve3_open": 0.0502})
    assert "widen it" in said  # the lower bound is a search range
