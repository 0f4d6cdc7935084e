"""Design studies of hydropneumatic struts: variables, objectives, constraints, optimisation, loads, warnings.

- `Study` (`hpsjax.design.study`): a vehicle, a strut, an excitation, design variables (`Variable`: any float
  field of the strut or the vehicle by path, with bounds and log or linear scaling), the objective metric and the
  `Constraints`; `Study.evaluate(design, sprung_mass)` gives the penalised objective and the results.
- Presets (`hpsjax.design.presets`): the 4S4 `handling_study` and `ride_study`, for any vehicle and strut.
- `optimise`, `grid_search`, `run_study` (`hpsjax.design.optimiser`): L-BFGS with forward- or reverse-mode
  gradients, the grid cross-check, a JSON-ready summary.
- Loads (`hpsjax.design.loads`): `LoadDistribution`, `load_sweep`, `robust_objective`, `robust_gradient`,
  `optimum_versus_load`, `static_response`.
- Warnings (`hpsjax.design.diagnostics`): lift-off, end stops, bounds, statics, masked variables, loads.
- Files (`hpsjax.design.files`): a design result as JSON and its strut as a TOML `[strut]` table.
"""

from hpsjax.design.diagnostics import design_warnings as design_warnings
from hpsjax.design.diagnostics import envelope_warnings as envelope_warnings
from hpsjax.design.diagnostics import load_warnings as load_warnings
from hpsjax.design.diagnostics import trajectory_warnings as trajectory_warnings
from hpsjax.design.files import read_design_strut as read_design_strut
from hpsjax.design.files import result_json as result_json
from hpsjax.design.files import strut_table as strut_table
from hpsjax.design.files import strut_toml as strut_toml
from hpsjax.design.loads import LoadDistribution as LoadDistribution
from hpsjax.design.loads import effective_damping_ratio as effective_damping_ratio
from hpsjax.design.loads import load_statistics as load_statistics
from hpsjax.design.loads import load_sweep as load_sweep
from hpsjax.design.loads import optimum_versus_load as optimum_versus_load
from hpsjax.design.loads import robust_gradient as robust_gradient
from hpsjax.design.loads import robust_objective as robust_objective
from hpsjax.design.loads import static_response as static_response
from hpsjax.design.optimiser import OptimisationResult as OptimisationResult
from hpsjax.design.optimiser import forward_mode_gradient as forward_mode_gradient
from hpsjax.design.optimiser import grid_search as grid_search
from hpsjax.design.optimiser import optimise as optimise
from hpsjax.design.optimiser import run_study as run_study
from hpsjax.design.optimiser import value_and_grad as value_and_grad
from hpsjax.design.presets import DESIGN_PATHS as DESIGN_PATHS
from hpsjax.design.presets import defender_roll_plane as defender_roll_plane
from hpsjax.design.presets import handling_study as handling_study
from hpsjax.design.presets import handling_variables as handling_variables
from hpsjax.design.presets import ride_study as ride_study
from hpsjax.design.presets import ride_variables as ride_variables
from hpsjax.design.study import Bound as Bound
from hpsjax.design.study import Constraints as Constraints
from hpsjax.design.study import Study as Study
from hpsjax.design.study import constraint_warnings as constraint_warnings
from hpsjax.design.study import full_stroke_pressure as full_stroke_pressure
from hpsjax.design.variables import Box as Box
from hpsjax.design.variables import Variable as Variable
from hpsjax.design.variables import physical_limit as physical_limit

__all__ = [
    "DESIGN_PATHS",
    "Bound",
    "Box",
    "Constraints",
    "LoadDistribution",
    "OptimisationResult",
    "Study",
    "Variable",
    "constraint_warnings",
    "defender_roll_plane",
    "design_warnings",
    "effective_damping_ratio",
    "envelope_warnings",
    "forward_mode_gradient",
    "full_stroke_pressure",
    "grid_search",
    "handling_study",
    "handling_variables",
    "load_statistics",
    "load_sweep",
    "load_warnings",
    "optimise",
    "optimum_versus_load",
    "physical_limit",
    "read_design_strut",
    "result_json",
    "ride_study",
    "ride_variables",
    "robust_gradient",
    "robust_objective",
    "run_study",
    "static_response",
    "strut_table",
    "strut_toml",
    "value_and_grad",
]
