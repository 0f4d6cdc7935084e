"""Designs over vehicle loads: the load distribution, sweeps, robust statistics and their gradients, statics.

A hydropneumatic strut is charged at one nominal load; at another load the same gas masses sit at another static
pressure (`hpsjax.strut.charge`), so the spring stiffness, the damping ratio and the ride change with the load
(the IJCRT seed's point). A robust design minimises a statistic of the objective over sampled loads.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np

from hpsjax._checks import check_positive, check_range, check_seed
from hpsjax._progress import Progress
from hpsjax.design.optimiser import differentiable
from hpsjax.design.study import Study, connected_gas_volume, strut_states
from hpsjax.gas import isentrope
from hpsjax.strut import equivalent_damping
from hpsjax.vehicle import GRAVITY


@dataclasses.dataclass(frozen=True)
class LoadDistribution:
    """Sprung mass (per quarter-car corner or per axle) from empty to gross vehicle mass.

    The payload fraction is Beta(a, b) distributed on [0, 1] (default a = b = 2: most trips part-laden, the empty
    and fully laden extremes rare); sprung mass = empty + fraction (gross - empty). The Defender 110 defaults are
    kerb ~2050 kg and GVM ~3050 kg, i.e. a ~ 500-760 kg corner share behind one strut.
    """

    empty: float = 500.0  # kg
    gross: float = 760.0  # kg
    a: float = 2.0
    b: float = 2.0

    def __post_init__(self):
        check_positive("empty", self.empty, "kg")
        check_range("gross", self.gross, "kg", lower=self.empty)
        check_positive("a", self.a, "(dimensionless)")
        check_positive("b", self.b, "(dimensionless)")

    def sample(self, n: int, seed: int = 0) -> np.ndarray:
        if isinstance(n, (bool, np.bool_)) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ValueError(f"n = {n!r} loads is outside the allowed range: an integer >= 1")
        check_seed("seed", seed)
        rng = np.random.default_rng(seed)
        return self.empty + rng.beta(self.a, self.b, size=n) * (self.gross - self.empty)


def load_statistics(values):
    """Robust statistics over loads: mean, p95 (linear interpolation; differentiable almost everywhere), max."""
    if np.size(values) == 0:
        raise ValueError("values: no loads given (an empty array): the statistics need at least one")
    return {"mean": jnp.mean(values), "p95": jnp.quantile(values, 0.95), "max": jnp.max(values)}


def robust_objective(study: Study, sprung_masses, statistic: str = "p95") -> Callable:
    """design -> statistic of the penalised objective over the given sprung masses (vmapped; differentiable)."""
    masses = jnp.asarray(sprung_masses, dtype=float)

    def f(design):
        values = jax.vmap(lambda m: study.objective(design, m))(masses)
        return load_statistics(values)[statistic]

    return f


def load_sweep(study: Study, design: dict, sprung_masses, *, chunk: int | None = None, progress: bool = False) -> dict:
    """Metric, penalised objective and feasibility of one design over many sprung masses (vmapped in calls of
    `chunk` loads, default `study.batch`: `Study.evaluate_batch`, the compiled function the grid shares).

    For a roll-plane study the masses are per axle; for a quarter car per corner; for a full vehicle the whole
    sprung body (its CG kept where it is).
    """
    if chunk is not None and chunk != study.batch:
        study = study.replace(batch=chunk)
    masses = np.asarray(sprung_masses, dtype=float)
    designs = {k: np.full(masses.size, float(design[k])) for k in study.names}
    bar = Progress(masses.size, f"{study.name} loads") if progress else None
    if bar is None:
        j, aux = study.evaluate_batch(designs, masses)
    else:
        with bar:
            j, aux = study.evaluate_batch(designs, masses, progress=lambda k: bar.update(k))
    return {"objective": j, "metric": aux["metric"], "feasible": aux["feasible"]}


def robust_gradient(study: Study, design: dict, sprung_masses, statistic: str = "p95") -> tuple[float, dict]:
    """Value and gradient (in the study's gradient mode) of a load statistic of the penalised objective."""
    f = differentiable(robust_objective(study, sprung_masses, statistic), study.gradient_mode)
    value, grad = jax.jit(jax.value_and_grad(f))({k: jnp.asarray(design[k], dtype=float) for k in study.names})
    return float(value), {k: float(v) for k, v in grad.items()}


def static_response(study: Study, design: dict, sprung_mass=None, strut: int = 0) -> dict:
    """Small-amplitude statics of one of the design's struts (index `strut`, default the first; on the full vehicle
    2 is the rear-left) at a sprung mass (default the nominal one).

    - `spring_stiffness` k_s = A^2 (dP/dV) along the gas model's fast-compression law (`hpsjax.gas.isentrope`:
      the vehicle's frequencies are far above 1/tau, so the gas is nearly adiabatic; the isothermal models stay
      isothermal), with the connected gas volume V (accumulator 1, plus 2 as far as valve 3 is open), N/m;
    - `damping` c, the equivalent linear wheel damping of the connected branches (`hpsjax.strut.equivalent_damping`),
      N s/m; loads change k through the static pressure, not c;
    - `sprung_mass_per_strut` m = static strut load/g, kg;
    - `damping_ratio` zeta = c/(2 sqrt(k_s m));
    - `natural_frequency` f = sqrt(k m^-1)/(2 pi) of the body on strut and tyre in series, k = k_s k_t/(k_s + k_t), Hz.

    Traceable (vmap it over masses).
    """
    index = strut
    vehicle, _ = study.configure(design, sprung_mass)
    struts, charges = strut_states(*study.configure(design, sprung_mass))
    strut, ch = (jax.tree_util.tree_map(lambda x: x[index], tree) for tree in (struts, charges))
    volume = connected_gas_volume(strut, ch.static_volumes)

    def pressure(ratio):
        return isentrope(strut.gas, ch.static_pressure, strut.gas.ambient_temperature, ratio)[0]

    dp_dratio = jax.jvp(pressure, (jnp.ones(()),), (jnp.ones(()),))[1]
    k_spring = strut.piston_area**2 * dp_dratio / volume
    damping = equivalent_damping(strut)
    mass = vehicle.strut_load(vehicle.sprung_mass)[index] / GRAVITY
    # per wheel: a (front, rear) pair on the full vehicle
    k_tyre = jnp.broadcast_to(jnp.asarray(vehicle.tyre_stiffness, dtype=float), (2,))[0 if index < 2 else 1]
    k_series = k_spring * k_tyre / (k_spring + k_tyre)
    return {
        "spring_stiffness": k_spring,
        "damping": damping,
        "sprung_mass_per_strut": mass,
        "damping_ratio": damping / (2 * jnp.sqrt(k_spring * mass)),
        "natural_frequency": jnp.sqrt(k_series / mass) / (2 * math.pi),
    }


def effective_damping_ratio(study: Study, design: dict, sprung_mass):
    """Damping ratio zeta = c/(2 sqrt(k m)) of the sprung mass on its strut at `sprung_mass` (`static_response`)."""
    return static_response(study, design, sprung_mass)["damping_ratio"]


def optimum_versus_load(study: Study, design: dict, variable: str, sprung_masses, n: int = 15) -> dict:
    """For each sprung mass, the best value of one design variable on a grid over its box (others fixed), and
    the effective damping ratio of the given design at that mass: how the optimum shifts with load."""
    values = study.box.variable(variable).axis(n)
    masses = np.asarray(sprung_masses, dtype=float)
    # every (mass, value) pair in one batch through `Study.evaluate_batch` (the grid's compiled function)
    mass_of, value_of = (a.ravel() for a in np.meshgrid(masses, values, indexing="ij"))
    designs = {k: np.full(mass_of.size, float(design[k])) for k in study.names}
    designs[variable] = value_of
    table = study.evaluate_batch(designs, mass_of)[0].reshape(masses.size, values.size)
    table = np.nan_to_num(np.asarray(table), nan=np.inf)
    zeta = jax.jit(jax.vmap(lambda m: effective_damping_ratio(study, design, m)))(jnp.asarray(masses))
    return {
        "sprung_mass_kg": masses.tolist(),
        "variable": variable,
        "grid": values.tolist(),
        "best_value": values[np.argmin(table, axis=1)].tolist(),
        "objective": np.where(np.isfinite(table), table, None).tolist(),  # a diverged run as null
        "effective_damping_ratio": np.asarray(zeta).tolist(),
    }


__all__ = [
    "LoadDistribution",
    "effective_damping_ratio",
    "load_statistics",
    "load_sweep",
    "optimum_versus_load",
    "robust_gradient",
    "robust_objective",
    "static_response",
]
