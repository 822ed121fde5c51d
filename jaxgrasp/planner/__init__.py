"""Planning: scene -> layout and arrays -> three levels -> one jitted multi-start solve -> `PlanResult`."""

from .batch import StartsOutput as StartsOutput
from .batch import solve_starts as solve_starts
from .options import PlanOptions as PlanOptions
from .options import Weights as Weights
from .options import solver_options as solver_options
from .plan import PlanningProblem as PlanningProblem
from .plan import TopDerivatives as TopDerivatives
from .plan import block_trajectories as block_trajectories
from .plan import plan as plan
from .plan import replan as replan
from .plan import scene_options as scene_options
from .precision import reachable_tolerances as reachable_tolerances
from .result import PlanResult as PlanResult
from .screening import Screening as Screening
