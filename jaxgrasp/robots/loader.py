"""`load_robot`: built-in robots by name, MJCF files, and URDF files converted on load."""

from __future__ import annotations

import functools
import os
from pathlib import Path

import jax.numpy as jnp
import mujoco

from ..errors import RobotError
from .robot import Robot, robot_from_mjmodel

ASSETS = Path(__file__).resolve().parent.parent.parent / "assets" / "robots"
BUILTIN_ROBOTS = {"ur5": ASSETS / "ur5" / "ur5.xml", "yumi": ASSETS / "yumi" / "yumi.xml"}


def load_robot(name_or_path: str | os.PathLike) -> Robot:
    """Load `"ur5"`, `"yumi"`, an MJCF file (`.xml`) or a URDF file (`.urdf`) as a `Robot`.

    Results are cached per resolved file and float precision (the model's arrays take the precision JAX has when
    it loads), so repeated calls share one model.
    """
    key, precision = str(name_or_path), str(jnp.result_type(float))
    if key in BUILTIN_ROBOTS:
        return _load_file(str(BUILTIN_ROBOTS[key]), key, precision)
    path = Path(key).expanduser()
    if path.suffix.lower() not in (".xml", ".urdf"):
        raise RobotError(
            f"unknown robot {key!r}: use one of {sorted(BUILTIN_ROBOTS)} or a path to an .xml (MJCF) or .urdf file"
        )
    if not path.is_file():
        raise RobotError(f"robot file {str(path)!r} does not exist")
    return _load_file(str(path.resolve()), path.stem, precision)


@functools.lru_cache(maxsize=16)
def _load_file(path: str, name: str, precision: str) -> Robot:  # `precision` only keys the cache
    if path.lower().endswith(".urdf"):
        from .urdf_import import mjcf_from_urdf

        xml = mjcf_from_urdf(path)
        try:
            model = mujoco.MjModel.from_xml_string(xml)
        except ValueError as err:
            raise RobotError(f"{path}: the URDF converted to MJCF does not compile: {_one_line(err)}") from None
    else:
        try:
            model = mujoco.MjModel.from_xml_path(path)
        except ValueError as err:
            raise RobotError(f"{path}: not a valid MJCF model: {_one_line(err)}") from None
    return robot_from_mjmodel(model, name)


def _one_line(err: Exception) -> str:
    # MuJoCo's compiler errors span lines (message, then "Element ..., line N"): one line, as every user error.
    return " ".join(str(err).split())


def robot_xml_path(name_or_path: str | os.PathLike) -> Path:
    """The MJCF file behind a built-in name or an MJCF path (for rendering)."""
    key = str(name_or_path)
    return BUILTIN_ROBOTS[key] if key in BUILTIN_ROBOTS else Path(key).expanduser().resolve()
