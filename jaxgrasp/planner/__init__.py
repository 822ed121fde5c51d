"""Planning: scene -> layout and arrays -> three levels -> one jitted multi-start solve -> `PlanResult`."""

from .options import PlanOptions as PlanOptions
from .options import Weights as Weights
from .plan import PlanningProblem as PlanningProblem
from .plan import block_trajectories as block_trajectories
from .plan import plan as plan
from .plan import replan as replan
from .result import PlanResult as PlanResult
