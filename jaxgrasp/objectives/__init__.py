"""Objective terms of the paper (sec. IV-C): pure functions of arrays."""

from ..scene.grasp import in_block_penalty as in_block_penalty
from .barrier import hinge_residual as hinge_residual
from .collision import penetration_penalty as penetration_penalty
from .collision import penetration_residual as penetration_residual
from .collision import plane_clearance as plane_clearance
from .collision import sphere_clearance as sphere_clearance
from .ik import pose_error as pose_error
from .ik import rotation_angle as rotation_angle
from .motion import joint_limit_residuals as joint_limit_residuals
from .motion import joint_limits as joint_limits
from .motion import slowness as slowness
from .motion import smoothness as smoothness
