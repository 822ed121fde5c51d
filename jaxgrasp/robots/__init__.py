"""Robot models: loading, the `Robot` pytree, lean kinematics from the `mjx.Model`."""

from .kinematics import body_poses as body_poses
from .kinematics import sphere_centers as sphere_centers
from .kinematics import tcp_and_spheres as tcp_and_spheres
from .kinematics import tcp_poses as tcp_poses
from .loader import BUILTIN_ROBOTS as BUILTIN_ROBOTS
from .loader import load_robot as load_robot
from .loader import robot_xml_path as robot_xml_path
from .robot import Arm as Arm
from .robot import Robot as Robot
from .robot import robot_from_mjmodel as robot_from_mjmodel
