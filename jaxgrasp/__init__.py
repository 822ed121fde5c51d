"""jaxgrasp: simultaneous grasp and motion planning by multilevel optimisation in JAX.

Implements "A multi-level optimization framework for simultaneous grasping and motion planning"
(RA-L 2020): grasp parameters at the top, IK keyframes in the middle, trajectories at the bottom, with exact
implicit sensitivities between the levels and Newton's method at every level.
"""

from .baselines import fixed_grasp as fixed_grasp
from .baselines import penalty_method as penalty_method
from .baselines import sequential as sequential
from .errors import JaxgraspError as JaxgraspError
from .errors import JaxgraspWarning as JaxgraspWarning
from .errors import PlanFileError as PlanFileError
from .errors import RobotError as RobotError
from .errors import SceneError as SceneError
from .planner import PlanningProblem as PlanningProblem
from .planner import PlanOptions as PlanOptions
from .planner import PlanResult as PlanResult
from .planner import Screening as Screening
from .planner import TopDerivatives as TopDerivatives
from .planner import Weights as Weights
from .planner import plan as plan
from .planner import replan as replan
from .robots import Robot as Robot
from .robots import load_robot as load_robot
from .robots import sphere_centers as sphere_centers
from .robots import tcp_poses as tcp_poses
from .scene import Scene as Scene
from .scene import load_scene as load_scene
from .scene.grasp import grasp_pose as grasp_pose
from .scene.grasp import in_block_penalty as in_block_penalty
from .scene.grasp import tcp_in_block as tcp_in_block

__version__ = "0.1.0"
