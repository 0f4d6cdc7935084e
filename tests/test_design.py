"""Design objectives: gradients against finite differences, optimiser, constraints, grid cross-check."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hpsjax import design
from hpsjax.road import HalfCosineBump, sample_road
from hpsjax.simulate import Excitation
from hpsjax.strut import Strut
from hpsjax.vehicle import QuarterCar

DT = 2e-3


def short_ride_study(constraints=None, height=0.04):
    n = 450  # 0.9 s
    z, zr = sample_road(HalfCosineBump(height, 1.0, 0.5), 5.0, DT, n)
    excitation = Excitation(jnp.asarray(z)[None], jnp.asarray(zr)[None], jnp.zeros(2 * n + 1))
    strut = Strut(valve3_open=1.0, bypass_valves_open=(1.0, 1.0))
    box = design.Box(lower={"accumulator_2_volume": 0.1e-3, "damper_2_coefficient": 1000.0},
                     upper={"accumulator_2_volume": 1.0e-3, "damper_2_coefficient": 15000.0})
    return design.Study(name="ride", vehicle=QuarterCar(), strut=strut, excitation=excitation, dt=DT,
                        metric="wk_rms_vertical_acceleration_m_s2", metric_scale=1.0,
                        design_map={"accumulator_2_volume": ("accumulator_volumes", 1),
                                    "damper_2_coefficient": ("damper_coefficients", 1)},
                        box=box, constraints=constraints or design.Constraints())


def test_objective_gradient_matches_central_differences():
    study = short_ride_study()
    x0 = {"accumulator_2_volume": 0.3e-3, "damper_2_coefficient": 4000.0}
    f = jax.jit(study.objective)
    reverse = jax.grad(study.objective)(x0)
    forward = jax.grad(design.forward_mode_gradient(study.objective))(x0)
    for name, rel_step in [("accumulator_2_volume", 1e-5), ("damper_2_coefficient", 1e-5)]:
        h = x0[name] * rel_step
        fd = (f({**x0, name: x0[name] + h}) - f({**x0, name: x0[name] - h})) / (2 * h)
        assert abs(float(fd)) > 0  # the metric depends on the variable, so the comparison means something
        assert abs(float(reverse[name]) / float(fd) - 1) < 1e-5
        assert abs(float(forward[name]) / float(reverse[name]) - 1) < 1e-10


def test_box_reparametrisation_round_trip_and_bounds():
    box = short_ride_study().box
    x = {"accumulator_2_volume": 0.25e-3, "damper_2_coefficient": 2500.0}
    back = box.to_design(box.to_unconstrained(x))
    for k in x:
        assert abs(float(back[k]) / x[k] - 1) < 1e-12
    extreme = box.to_design({k: jnp.asarray(v) for k, v in {"accumulator_2_volume": 50.0,
                                                            "damper_2_coefficient": -50.0}.items()})
    assert float(extreme["accumulator_2_volume"]) <= box.upper["accumulator_2_volume"]
    assert float(extreme["damper_2_coefficient"]) >= box.lower["damper_2_coefficient"]
    with pytest.raises(ValueError, match="upper bound of v"):
        design.Box(lower={"v": 2.0}, upper={"v": 1.0})


def test_optimiser_recovers_a_known_optimum():
    study = short_ride_study()
    target = {"accumulator_2_volume": 0.37e-3, "damper_2_coefficient": 6100.0}

    def bowl(x):  # a smooth function of the design with its minimum at `target`, inside the box
        return sum(jnp.log(x[k] / target[k]) ** 2 * (1 + i) for i, k in enumerate(target)) + 1.0

    result = design.optimise(study, {"accumulator_2_volume": 0.12e-3, "damper_2_coefficient": 1200.0},
                             steps=40, tolerance=1e-14, objective=bowl)
    for k, v in target.items():
        assert abs(result.design[k] / v - 1) < 1e-4


def test_constraint_handling_keeps_the_design_feasible():
    # a tight pressure limit that the unconstrained optimum (soft, large volume) would not bind, but small
    # volumes violate: the optimiser must end feasible
    free = short_ride_study()
    j, aux = jax.jit(free.evaluate)({"accumulator_2_volume": 0.1e-3, "damper_2_coefficient": 1000.0})
    limit = 0.97 * float(aux["peak_gas_pressure"])
    study = short_ride_study(design.Constraints(peak_gas_pressure=limit))
    _, aux_tight = jax.jit(study.evaluate)({"accumulator_2_volume": 0.1e-3, "damper_2_coefficient": 1000.0})
    assert not bool(aux_tight["feasible"])  # the starting design violates the limit
    result = design.optimise(study, {"accumulator_2_volume": 0.1e-3, "damper_2_coefficient": 1000.0}, steps=20)
    assert result.aux["feasible"]
    assert result.aux["peak_gas_pressure"] <= limit


def test_reduced_design_run_beats_grid():
    study = short_ride_study()
    grid = design.grid_search(study, 5, chunk=25)
    assert grid["points"] == 25
    result = design.optimise(study, steps=12)
    assert result.objective <= 1.01 * grid["best_objective"]
    assert np.isfinite(result.objective) and result.evaluations >= 2


def test_load_statistics_and_robust_gradient():
    study = short_ride_study()
    d = {"accumulator_2_volume": 0.3e-3, "damper_2_coefficient": 4000.0}
    masses = np.linspace(500.0, 700.0, 4)
    sweep = design.load_sweep(study, d, masses)
    assert sweep["metric"].shape == (4,) and np.all(np.isfinite(sweep["metric"]))
    # a different load really changes the response (the charge is fixed at the nominal load)
    assert np.ptp(sweep["metric"]) > 1e-3 * np.mean(sweep["metric"])
    value, grad = design.robust_gradient(study, d, masses, "mean")
    assert abs(value - np.mean(sweep["objective"])) < 1e-9 * abs(value)
    f = jax.jit(design.robust_objective(study, masses, "mean"))
    h = 1e-5 * d["damper_2_coefficient"]
    fd = (f({**d, "damper_2_coefficient": d["damper_2_coefficient"] + h})
          - f({**d, "damper_2_coefficient": d["damper_2_coefficient"] - h})) / (2 * h)
    assert abs(grad["damper_2_coefficient"] / float(fd) - 1) < 1e-5


def test_effective_damping_ratio_falls_with_load():
    study = short_ride_study()
    d = {"accumulator_2_volume": 0.3e-3, "damper_2_coefficient": 4000.0}
    zeta = [float(design.effective_damping_ratio(study, d, m)) for m in (450.0, 600.0, 750.0)]
    # heavier load: higher static pressure and smaller gas volume, so a stiffer spring and heavier mass, the same c
    assert zeta[0] > zeta[1] > zeta[2] > 0


def test_load_distribution_is_documented_range():
    dist = design.LoadDistribution()
    m = dist.sample(2000, seed=1)
    assert m.min() >= dist.empty and m.max() <= dist.gross
    assert abs(m.mean() - 0.5 * (dist.empty + dist.gross)) < 0.02 * (dist.gross - dist.empty)
