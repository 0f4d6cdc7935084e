"""Test-suite configuration: float64 everywhere (the library itself never changes JAX's global config), and the
slow tests.

The README's test line runs the quick suite (`addopts = -m 'not slow'` in pyproject.toml); `.ci/run` runs the slow
tests after it (`pytest -m slow`). A test is slow when it took 14 s or more on 2 cores in the full run of
14 December 2026 (`--durations`), or runs a script end to end; they are listed here, by node id (a file, or a test
function with all its parameters), rather than decorated one by one, so that the list is one place to revise.
"""

import jax
import pytest

jax.config.update("jax_enable_x64", True)

SLOW = (
    "tests/test_benchmark.py",
    "tests/test_control.py::test_gradients_of_the_scenario_score_match_central_differences",
    "tests/test_control.py::test_vmap_over_switching_parameters_equals_a_loop",
    "tests/test_design.py::test_constraint_handling_keeps_the_design_feasible",
    "tests/test_design.py::test_full_vehicle_design_script_quick",
    "tests/test_design.py::test_load_statistics_and_robust_gradient",
    "tests/test_design.py::test_objective_gradient_matches_central_differences_and_forward_equals_reverse",
    "tests/test_design.py::test_optimise_command_and_simulate_with_its_design",
    "tests/test_design.py::test_reduced_design_run_beats_grid",
    "tests/test_design.py::test_worked_example_runs",
    "tests/test_full_vehicle.py::test_cli_full_vehicle_decouples_into_quarter_cars",
    "tests/test_full_vehicle.py::test_decoupling_into_quarter_cars",
    "tests/test_full_vehicle.py::test_driven_double_lane_change_and_its_energy_balance",
    "tests/test_full_vehicle.py::test_energy_balance",
    "tests/test_full_vehicle.py::test_finite_difference_gradients_through_contact_and_lift_off",
    "tests/test_full_vehicle.py::test_vmap_over_loads_equals_loop",
    "tests/test_gas.py::test_check_grads_on_gas_functions",
    "tests/test_gas.py::test_reference_gradients_finite_over_the_envelope",
    "tests/test_parallel.py::test_montecarlo_sharded_equals_one_device",
    "tests/test_parallel.py::test_montecarlo_two_processes_equal_one_process",
    "tests/test_pytrees.py::test_grad_and_jacfwd_of_whole_vehicle_strut_and_gas",
    "tests/test_road.py::test_sampled_profile_is_the_natural_cubic_spline_nonuniform",
    "tests/test_simulate.py::test_agrees_with_scipy_radau",
    "tests/test_simulate.py::test_checkpointed_reverse_mode_equals_forward_mode",
    "tests/test_simulate.py::test_metric_gradients_match_finite_differences",
    "tests/test_simulate.py::test_rest_stays_at_rest",
    "tests/test_simulate.py::test_rk4_keeps_order_four_on_a_sampled_iso_road",
)


def pytest_collection_modifyitems(config, items):
    for item in items:
        function_id = item.nodeid.split("[")[0]
        if any(function_id == slow or function_id.startswith(slow + "::") for slow in SLOW):
            item.add_marker(pytest.mark.slow)
