"""Test-suite configuration: float64 everywhere (the library itself never changes JAX's global config), and the
slow tests.

The README's test line runs the quick suite (`addopts = -m 'not slow'` in pyproject.toml); `.ci/run` runs the slow
tests after it (`pytest -m slow`), so every test runs in CI. A test function is slow when all its cases together
take 3 s or more of CPU time on this project's 2-core machine (measured with `HPSJAX_TEST_TIMES`, below; the quick
suite then fits in 4 minutes), or when it runs a script end to end; they are listed here, by node id (a file, or a
test function with all its parameters), rather than decorated one by one, so that the list is one place to revise.
"""

import os
import shutil
import tempfile
import time

import jax
import pytest

jax.config.update("jax_enable_x64", True)

# One persistent compilation cache for the session, shared with the subprocesses the CLI and script tests start
# (they inherit the environment): the same simulation compiled again in another test or process is read back
# instead of recompiled (about 6.8 s -> 2.2 s CPU for a quarter-car run, measured). The cache key is the
# program (its HLO), the jax version and the flags, so a hit is the same executable; the folder is removed at the end.
# HPSJAX_TEST_XLA_CACHE=0 turns it off (to measure what it saves).
_CACHE = tempfile.mkdtemp(prefix="hpsjax-test-xla-cache-")
if os.environ.get("HPSJAX_TEST_XLA_CACHE", "1") != "0":
    for _name, _value in (
        ("jax_compilation_cache_dir", _CACHE),
        ("jax_persistent_cache_min_compile_time_secs", 0.5),
        ("jax_persistent_cache_min_entry_size_bytes", 0),
    ):
        jax.config.update(_name, _value)
        os.environ[_name.upper()] = str(_value)


def pytest_unconfigure(config):
    shutil.rmtree(_CACHE, ignore_errors=True)


SLOW = (
    "tests/test_bad_input.py::test_failed_write_replaces_neither_output",
    "tests/test_bad_input.py::test_signal_stops_promptly_and_leaves_nothing",
    "tests/test_benchmark.py",
    "tests/test_cli.py::test_cli_bump_run_matches_library_call",
    "tests/test_cli.py::test_example_configs_run",
    "tests/test_cli.py::test_levelled_single_accumulator_strut_round_trips_through_its_toml_table",
    "tests/test_cli.py::test_plot_without_matplotlib_fails_before_the_run_and_the_core_runs",
    "tests/test_control.py::test_controllers_jit_equal_eager_and_noise_is_reproducible",
    "tests/test_control.py::test_full_vehicle_scenario_roads_and_loads",
    "tests/test_control.py::test_full_vehicle_switching_closes_every_valve_3_on_the_drivers_steer",
    "tests/test_control.py::test_gradients_of_the_scenario_score_match_central_differences",
    "tests/test_control.py::test_relaxed_switching_tends_to_the_hard_rule",
    "tests/test_control.py::test_scenario_steering_leads_the_lateral_acceleration_and_loads_scale_the_body",
    "tests/test_control.py::test_valve_lag_bounds_the_switching_time",
    "tests/test_control.py::test_vmap_over_switching_parameters_equals_a_loop",
    "tests/test_design.py::test_constraint_handling_keeps_the_design_feasible",
    "tests/test_design.py::test_effective_damping_ratio_falls_with_load_and_matches_the_closed_form",
    "tests/test_design.py::test_full_stroke_constraint_at_the_gross_load",
    "tests/test_design.py::test_full_vehicle_design_script_quick",
    "tests/test_design.py::test_load_statistics_and_robust_gradient",
    "tests/test_design.py::test_study_simulates_the_full_vehicle_and_checks_every_corner",
    "tests/test_design.py::test_metric_bound_constraint",
    "tests/test_design.py::test_objective_gradient_matches_central_differences_and_forward_equals_reverse",
    "tests/test_design.py::test_optimise_command_and_simulate_with_its_design",
    "tests/test_design.py::test_optimise_command_on_the_full_vehicle_and_simulate_with_its_design",
    "tests/test_design.py::test_optimiser_recovers_a_known_optimum",
    "tests/test_design.py::test_preset_objective_is_the_simulators_metric",
    "tests/test_design.py::test_reduced_design_run_beats_grid",
    "tests/test_design.py::test_strut_toml_round_trip_through_the_configuration",
    "tests/test_design.py::test_vehicle_and_gas_variables_by_path_have_exact_gradients",
    "tests/test_design.py::test_warning_for_loads_outside_the_charge_range",
    "tests/test_design.py::test_warning_for_static_damping_and_frequency_outside_the_usual_range",
    "tests/test_design.py::test_warnings_for_lift_off_and_end_stop_contact",
    "tests/test_design.py::test_worked_example_runs",
    "tests/test_docs.py::test_docstring_examples_run",
    "tests/test_docs.py::test_site_builds_strictly_with_every_page",
    "tests/test_driver.py::test_double_lane_change_clean_with_magic_formula_tyres",
    "tests/test_driver.py::test_gradient_with_respect_to_gain_matches_finite_differences",
    "tests/test_experiments.py::test_gas_models_lab_schema_and_truth",
    "tests/test_experiments.py::test_hysteresis_first_law",
    "tests/test_experiments.py::test_spring_characteristics",
    "tests/test_experiments.py::test_thermal_damping_schema_and_closed_form",
    "tests/test_full_vehicle.py::test_agreement_with_radau_on_newton_euler_equations",
    "tests/test_full_vehicle.py::test_cli_full_vehicle_decouples_into_quarter_cars",
    "tests/test_full_vehicle.py::test_decoupling_into_quarter_cars",
    "tests/test_full_vehicle.py::test_driven_double_lane_change_and_its_energy_balance",
    "tests/test_full_vehicle.py::test_energy_balance",
    "tests/test_full_vehicle.py::test_finite_difference_gradients_through_contact_and_lift_off",
    "tests/test_full_vehicle.py::test_iso4138_rising_speed_circle_against_bicycle_model",
    "tests/test_full_vehicle.py::test_obstacle_avoidance_clean_with_the_tuned_driver",
    "tests/test_full_vehicle.py::test_planar_kinematics_large_yaw",
    "tests/test_full_vehicle.py::test_steady_state_cornering_against_bicycle_model_and_roll_closed_form",
    "tests/test_full_vehicle.py::test_steady_state_lateral_load_transfer_per_axle_against_statics",
    "tests/test_full_vehicle.py::test_vmap_over_loads_equals_loop",
    "tests/test_gas.py::test_charge_mass_gradient_against_finite_differences",
    "tests/test_gas.py::test_check_grads_on_gas_functions",
    "tests/test_gas.py::test_closed_forms_match_helmholtz_autodiff",
    "tests/test_gas.py::test_functions_work_under_jit_and_vmap",
    "tests/test_gas.py::test_fused_properties_equal_the_separate_closed_forms",
    "tests/test_gas.py::test_reference_closed_forms_match_helmholtz_autodiff",
    "tests/test_gas.py::test_reference_ee_compression_follows_coolprop_isentrope",
    "tests/test_gas.py::test_reference_fused_properties_equal_the_separate_forms",
    "tests/test_gas.py::test_reference_gradients_finite_over_the_envelope",
    "tests/test_gas.py::test_reference_specific_volume_inverts_pressure_and_matches_coolprop",
    "tests/test_gas_conformance.py::test_charge_round_trip_and_gradient",
    "tests/test_gas_conformance.py::test_energy_balance_instantaneous_and_along_a_path",
    "tests/test_gas_conformance.py::test_gradients_finite_and_with_respect_to_the_whole_model",
    "tests/test_gas_conformance.py::test_jit_and_vmap_equal_eager",
    "tests/test_gas_conformance.py::test_pressure_and_temperature_rate_are_the_models_law",
    "tests/test_gas_conformance.py::test_relaxation_to_ambient_at_fixed_volume",
    "tests/test_isentrope.py::test_bwr_isentrope_against_coolprop",
    "tests/test_isentrope.py::test_isentrope_gradients_match_central_differences",
    "tests/test_isentrope.py::test_isentrope_is_the_energy_equation_without_heat_transfer",
    "tests/test_manoeuvre.py::test_course_result_batch_equals_loop",
    "tests/test_manoeuvre.py::test_curvature_matches_autodiff_of_path",
    "tests/test_manoeuvre.py::test_dlc_path_is_the_manoeuvre_path",
    "tests/test_manoeuvre.py::test_lateral_acceleration_is_v_squared_kappa",
    "tests/test_manoeuvre.py::test_lateral_acceleration_zero_outside_course_and_finite",
    "tests/test_manoeuvre.py::test_low_pass_response_smooths_and_lags",
    "tests/test_manoeuvre.py::test_path_within_cones",
    "tests/test_metrics.py::test_fft_and_iir_agree_sample_by_sample_for_smooth_input",
    "tests/test_metrics.py::test_fft_and_iir_weighting_agree",
    "tests/test_metrics.py::test_gradient_with_respect_to_amplitude_central_difference",
    "tests/test_metrics.py::test_gradients_finite_at_zero_signal",
    "tests/test_metrics.py::test_gradients_match_finite_differences",
    "tests/test_metrics.py::test_vmap_and_broadcasting_equal_a_loop",
    "tests/test_metrics.py::test_weighted_vdv_of_sine_scales_with_wk",
    "tests/test_metrics.py::test_wk_rms_adjoint_jvp_equals_autodiff_of_the_composition",
    "tests/test_parallel.py::test_configure_cpu_sets_devices_and_vector_width_before_jax_starts",
    "tests/test_parallel.py::test_configure_cpu_defaults_compile_arctan_correctly",
    "tests/test_parallel.py::test_montecarlo_sharded_equals_one_device",
    "tests/test_parallel.py::test_montecarlo_two_processes_equal_one_process",
    "tests/test_parallel.py::test_sharded_vmap_equals_vmap_and_unpads",
    "tests/test_parallel.py::test_batch_map_splits_the_wk_weighting_over_the_devices",
    "tests/test_driver.py::test_driven_full_vehicle_reverse_mode_equals_forward_mode",
    "tests/test_pytrees.py::test_grad_and_jacfwd_of_whole_vehicle_strut_and_gas",
    "tests/test_pytrees.py::test_vmap_over_batches_of_whole_pytrees",
    "tests/test_road.py::test_sampled_profile_is_the_natural_cubic_spline_nonuniform",
    "tests/test_simulate.py::test_agrees_with_scipy_radau",
    "tests/test_simulate.py::test_checkpointed_reverse_mode_equals_forward_mode",
    "tests/test_simulate.py::test_energy_balance_quarter_car",
    "tests/test_simulate.py::test_energy_balance_roll_plane",
    "tests/test_simulate.py::test_free_vibration_shows_the_connected_gas_volume",
    "tests/test_simulate.py::test_frozen_states_equal_integrated_ones",
    "tests/test_simulate.py::test_lift_off_stays_finite",
    "tests/test_simulate.py::test_metric_gradients_match_finite_differences",
    "tests/test_simulate.py::test_rest_stays_at_rest",
    "tests/test_simulate.py::test_rk4_converges_with_order_four",
    "tests/test_simulate.py::test_rk4_keeps_order_four_on_a_sampled_iso_road",
    "tests/test_simulate.py::test_single_accumulator_topology_equals_valve3_closed",
    "tests/test_simulate.py::test_vmap_equals_loop_and_no_recompilation",
    "tests/test_spring.py::test_bwr_isentrope_equals_energy_equation_without_heat_transfer",
    "tests/test_spring.py::test_isothermal_and_polytropic_models_have_no_loop",
    "tests/test_spring.py::test_shooting_equals_brute_force_settling",
    "tests/test_spring.py::test_small_amplitude_loss_factor_and_energy_match_anelastic_closed_form",
    "tests/test_strut.py::test_each_accumulator_relaxes_with_its_own_time_constant",
    "tests/test_strut.py::test_orifice_cylinder_pressure_is_monotone_in_flow",
    "tests/test_strut.py::test_thermal_time_constants_scale_with_the_cube_root_of_volume",
    "tests/test_strut.py::test_valve3_closed_gives_single_accumulator_stiffness",
    "tests/test_tyre.py::test_check_grads",
    "tests/test_tyre.py::test_cornering_stiffness_is_bcd_and_load_dependence",
    "tests/test_tyre.py::test_force_matches_closed_form",
    "tests/test_tyre.py::test_vmap_equals_loop",
    "tests/test_vehicle.py::test_linear_modes_match_a_hand_built_model",
    "tests/test_vehicle.py::test_roll_plane_steady_load_transfer_matches_statics",
)


def pytest_collection_modifyitems(config, items):
    for item in items:
        function_id = item.nodeid.split("[")[0]
        if any(function_id == slow or function_id.startswith(slow + "::") for slow in SLOW):
            item.add_marker(pytest.mark.slow)


# `HPSJAX_TEST_TIMES=FILE pytest ...` appends one line per test, "nodeid wall_s cpu_s", so that the slow list can be
# revised on a shared machine: the process CPU time of a test is what its wall time would be on a quiet one
# (within the few multi-threaded XLA kernels), whatever else the machine runs; subprocesses included.
_TIMES = os.environ.get("HPSJAX_TEST_TIMES")


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    if not _TIMES:
        yield
        return
    wall, cpu = time.perf_counter(), _cpu_time()
    yield
    with open(_TIMES, "a") as f:
        f.write(f"{item.nodeid} {time.perf_counter() - wall:.3f} {_cpu_time() - cpu:.3f}\n")


def _cpu_time() -> float:
    """CPU seconds of this process and of its finished children (the CLI and script tests run subprocesses)."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system
