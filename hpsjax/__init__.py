"""hpsjax: differentiable hydropneumatic suspension simulation in JAX.

The library never changes JAX's global configuration. For the float64 accuracy the validation figures assume,
enable it in your entry point before using hpsjax:

    import jax
    jax.config.update("jax_enable_x64", True)

The `hpsjax` command line, the scripts in `optimise/` and `experiments/` and the test suite all do so.

Modules: `gas` (nitrogen EOS and the gas-spring models), `spring` (a single gas spring), `strut` (the 4S4
hydraulic network), `vehicle` (quarter car, roll plane), `full_vehicle` (four struts, pitch, roll, yaw), `road`
and `manoeuvre` (inputs), `metrics` (ISO 2631-1 and vehicle metrics), `simulation` (RK4 in `lax.scan`; its
function `simulate` is `hpsjax.simulate`), `design` (design studies, optimisation, loads, warnings), `plot`
(figures; matplotlib imported when drawing), `config` (TOML runs).
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("hpsjax")  # the one version number is pyproject.toml's
except PackageNotFoundError:  # a source tree on sys.path without an install
    __version__ = "0.0.0+unknown"

from hpsjax import design, full_vehicle, gas, manoeuvre, metrics, plot, road, simulation, spring, strut, vehicle  # noqa: E402
from hpsjax.full_vehicle import FullVehicle, defender_110  # noqa: E402
from hpsjax.gas import GasModel  # noqa: E402
from hpsjax.simulation import Excitation, SimulationWarning, simulate, summary_metrics  # noqa: E402
from hpsjax.strut import Strut  # noqa: E402
from hpsjax.vehicle import QuarterCar, RollPlane  # noqa: E402

__all__ = [
    "Excitation",
    "FullVehicle",
    "GasModel",
    "QuarterCar",
    "RollPlane",
    "SimulationWarning",
    "Strut",
    "__version__",
    "defender_110",
    "design",
    "full_vehicle",
    "gas",
    "manoeuvre",
    "metrics",
    "plot",
    "road",
    "simulate",
    "simulation",
    "spring",
    "strut",
    "summary_metrics",
    "vehicle",
]
