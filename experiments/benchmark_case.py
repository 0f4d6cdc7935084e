"""The benchmark case, written once: its parameter values, road, time step and loads, for every implementation.

`experiments/benchmark.py` (hpsjax and the SciPy baseline), `experiments/naive_jax.py` (the straightforward JAX
prototype) and `experiments/montecarlo_loads.py` all take the case from here, so that no implementation carries
its own copy of the constants and the prototype does not import the benchmark that measures it.

The case: a quarter car (580-760 kg corner loads drawn from
`hpsjax.design.LoadDistribution`, seed 0, accumulators charged at the nominal 600 kg), the 4S4 strut with the
linear damper network and valve 3 closed, BWR nitrogen with the energy equation (Els 2006), an ISO 8608 class C
road (seed 8608, 0.05 m samples) as the tyre sees it (`hpsjax.road.enveloped`: the moving average over the
contact length `CONTACT_LENGTH`; the natural cubic spline through the averaged samples) at 20 m/s, 10 s at
dt = 1 ms (10,000 RK4 steps), float64. The objective of one load is the ISO 2631-1 Wk-weighted RMS
sprung acceleration; the two design variables are the accumulator 1 volume and the damper 1 coefficient.
"""

from __future__ import annotations

import numpy as np

from hpsjax.design import LoadDistribution
from hpsjax.road import enveloped, iso8608_profile, sample_road

SPEED = 20.0  # m/s
ROAD_SEED = 8608
LOAD_SEED = 0
STEPS = 10_000
DT = 1e-3  # s
NOMINAL_SPRUNG_MASS = 600.0  # kg, QuarterCar's default sprung mass: the accumulators are charged for it
DESIGN = (1.0e-4, 3000.0)  # accumulator 1 volume m^3, damper 1 coefficient N s/m
#: Contact-patch length of the benchmark's tyre, m: the chord 2 sqrt(2 R d) of a wheel of radius R = 0.4 m (a
#: 235/85 R16, about 0.40 m loaded radius) deflected by d = F/k_t = (600 + 80) kg x 9.81 / 400 kN/m = 16.7 mm,
#: 0.23 m, rounded down to 4 samples of 0.05 m (an even count, so that the moving average removes the grid's
#: Nyquist component exactly). The point-contact profile carries content up to the grid's 10 cycles/m, 200 Hz at
#: 20 m/s, which a real tyre bridges (Gillespie, *Fundamentals of Vehicle Dynamics*, 1992, ch. 5) and which RK4 at
#: 1 ms does not resolve (omega dt up to 1.3): the enveloped road takes the benchmark's Wk objective at dt = 1 ms
#: from 2.7e-6 to 2e-7 of the converged value, at fourth order (docs/performance.md).
CONTACT_LENGTH = 0.2  # m

#: Every parameter value of the case (SI units), the one list that each implementation builds its model from.
#: The values are pinned to those the published benchmark has used since it was founded (the library's defaults
#: before issue 11 raised the default strut's static pressure: 50 mm bore, 400 kN/m tyre), so that its figures stay
#: comparable; hpsjax builds its model from this list too (`experiments/benchmark.py`: `case_strut`,
#: `case_vehicle`), and `tests/test_benchmark.py` checks that every value reaches it.
PARAMETERS = {
    "unsprung_mass": 80.0,  # kg
    "tyre_stiffness": 400e3,  # N/m
    "tyre_damping": 0.0,  # N s/m
    "piston_area": 1.9635e-3,  # m^2
    "accumulator_volumes": (1.0e-4, 4.0e-4),  # m^3 at T_a under the nominal load (the first is a design variable)
    "damper_coefficients": (3000.0, 3000.0),  # N s/m (the first is a design variable)
    "bypass_coefficients": (3000.0, 3000.0),  # N s/m
    "bypass_valves_open": (0.0, 0.0),
    "valve3_coefficient": 100.0,  # N s/m
    "valve3_open": 0.0,  # valve 3 closed: accumulator 2 is isolated
    "bump_travel": 0.1,  # m
    "rebound_travel": 0.1,  # m
    "bump_stop_stiffness": 2.0e6,  # N/m
    "bump_stop_transition": 0.005,  # m
    "atmospheric_pressure": 101325.0,  # Pa
    "thermal_time_constant": 6.0,  # s
    "ambient_temperature": 293.15,  # K
}


def road(steps: int = STEPS, dt: float = DT):
    """The ISO 8608 class C profile, long enough for `steps` steps of `dt` at `SPEED` (plus 5 m), enveloped over
    the tyre's contact length `CONTACT_LENGTH`."""
    return enveloped(iso8608_profile("C", SPEED * steps * dt + 5.0, seed=ROAD_SEED), CONTACT_LENGTH)


def road_input(steps: int = STEPS, dt: float = DT):
    """Road height (m) and rate (m/s) at the half steps t_k = k dt/2, k = 0..2 steps (NumPy arrays)."""
    height, rate = sample_road(road(steps, dt), SPEED, dt, steps)
    return np.asarray(height), np.asarray(rate)


def sprung_masses(n: int) -> np.ndarray:
    """The load batch: n sprung masses, kg (`LoadDistribution`, seed `LOAD_SEED`)."""
    return LoadDistribution().sample(n, seed=LOAD_SEED)
