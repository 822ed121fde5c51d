"""Scenes: blocks, obstacles, a table and timed pick / handover / place tasks, read from TOML."""

from jaxgrasp.scene.checks import check_references as check_references
from jaxgrasp.scene.horizon import with_steps as with_steps
from jaxgrasp.scene.loader import BUILTIN_ROBOTS as BUILTIN_ROBOTS
from jaxgrasp.scene.loader import check_arms as check_arms
from jaxgrasp.scene.loader import check_scene as check_scene
from jaxgrasp.scene.loader import load_scene as load_scene
from jaxgrasp.scene.loader import scene_from_dict as scene_from_dict
from jaxgrasp.scene.obstacles import box_covering_spheres as box_covering_spheres
from jaxgrasp.scene.rotations import matrix_from_quat as matrix_from_quat
from jaxgrasp.scene.rotations import normalize_quat as normalize_quat
from jaxgrasp.scene.rotations import quat_from_matrix as quat_from_matrix
from jaxgrasp.scene.rotations import quat_from_rpy as quat_from_rpy
from jaxgrasp.scene.timeline import arm_events as arm_events
from jaxgrasp.scene.timeline import block_pose_at_pick as block_pose_at_pick
from jaxgrasp.scene.timeline import check_timeline as check_timeline
from jaxgrasp.scene.types import Block as Block
from jaxgrasp.scene.types import BoxObstacle as BoxObstacle
from jaxgrasp.scene.types import Handover as Handover
from jaxgrasp.scene.types import Scene as Scene
from jaxgrasp.scene.types import SphereObstacle as SphereObstacle
from jaxgrasp.scene.types import Table as Table
from jaxgrasp.scene.types import Task as Task
