"""Convert a URDF file into MJCF text that follows the conventions of `docs/robot_models.md`.

One body per URDF link (names kept, frames equal to the link frames, the root at the world origin),
hinge joints for revolute/continuous joints, slide joints for prismatic ones, fixed joints as bodies
without joints. Box, cylinder and sphere primitives become visual geoms (meshes are skipped) and are
covered by collision spheres; a link without primitives gets a chain of spheres along the segments
to its child joints. One arm `arm` spans the movable joints from the root to `tcp_link`.
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np
import yourdfpy

from ..errors import RobotError

CHAIN_RADIUS = 0.04
"""Radius (m) of the spheres along the segments of a link that has no primitive geometry."""
MAX_PER_AXIS = 8
"""Most spheres along one axis of a covered primitive."""


def _num(values) -> str:
    return " ".join(f"{float(x):.15g}" for x in np.atleast_1d(values))


def _origin(item) -> np.ndarray:
    return np.eye(4) if item.origin is None else np.asarray(item.origin, float)


def _frame(T: np.ndarray) -> dict[str, str]:
    """`pos` and `quat` attributes of a homogeneous transform `T` (4, 4)."""
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(T[:3, :3]).reshape(-1))
    return {"pos": _num(T[:3, 3]), "quat": _num(quat)}


def _primitive_spheres(geometry, T: np.ndarray) -> list[tuple[np.ndarray, float]]:
    """Spheres `(centre in the link frame, radius)` whose union covers one URDF primitive.

    A box is split into a grid of near-cubic cells, each inside the sphere through its corners; a
    cylinder (axis z, radius r, length L) into n = ceil(L / r) slices of height h <= r, each inside
    the sphere of radius sqrt(r^2 + (h / 2)^2) <= 1.12 r around its centre.
    """
    if geometry.box is not None:
        size = np.asarray(geometry.box.size, float)
        n = np.clip(np.round(size / max(size.min(), 1e-9)), 1, MAX_PER_AXIS).astype(int)
        cell = size / n
        grid = np.stack(np.meshgrid(*[np.arange(k) for k in n], indexing="ij"), -1).reshape(-1, 3)
        local, radius = (grid + 0.5) * cell - size / 2, 0.5 * float(np.linalg.norm(cell))
    elif geometry.cylinder is not None:
        r, length = float(geometry.cylinder.radius), float(geometry.cylinder.length)
        n = int(np.clip(math.ceil(length / max(r, 1e-9)), 1, MAX_PER_AXIS))
        z = (np.arange(n) + 0.5) * length / n - length / 2
        local, radius = np.stack([0 * z, 0 * z, z], -1), math.hypot(r, length / (2 * n))
    elif geometry.sphere is not None:
        local, radius = np.zeros((1, 3)), float(geometry.sphere.radius)
    else:
        return []
    return [(T[:3, :3] @ p + T[:3, 3], radius) for p in local]


def _chain_spheres(ends: list[np.ndarray]) -> list[tuple[np.ndarray, float]]:
    """Spheres of radius `CHAIN_RADIUS`, at most one radius apart, from the origin to each end."""
    spheres = [(np.zeros(3), CHAIN_RADIUS)]
    for end in ends:
        n = math.ceil(float(np.linalg.norm(end)) / CHAIN_RADIUS)
        spheres += [(end * i / n, CHAIN_RADIUS) for i in range(1, n + 1)]
    return spheres


def _visual_geom(body: ET.Element, item) -> None:
    g = item.geometry
    if g.box is not None:
        attrs = {"type": "box", "size": _num(np.asarray(g.box.size, float) / 2)}
    elif g.cylinder is not None:
        attrs = {"type": "cylinder", "size": _num([g.cylinder.radius, g.cylinder.length / 2])}
    elif g.sphere is not None:
        attrs = {"type": "sphere", "size": _num(g.sphere.radius)}
    else:
        return  # meshes are skipped
    ET.SubElement(body, "geom", {"class": "visual", **attrs, **_frame(_origin(item))})


def _joint(body: ET.Element, joint, path: Path) -> float:
    """Add the MJCF joint of a movable URDF joint; return 0 clipped into its range."""
    if joint.type == "continuous" or joint.limit is None or joint.limit.lower is None:
        if joint.type == "prismatic":
            raise RobotError(f"{path}: prismatic joint {joint.name!r} has no <limit>")
        lower, upper = -2 * math.pi, 2 * math.pi
    else:
        lower, upper = float(joint.limit.lower), float(joint.limit.upper)
    axis = np.array([1.0, 0, 0]) if joint.axis is None else np.asarray(joint.axis, float)
    ET.SubElement(
        body,
        "joint",
        name=joint.name,
        type="slide" if joint.type == "prismatic" else "hinge",
        axis=_num(axis),
        range=_num([lower, upper]),
        limited="true",
    )
    return min(max(0.0, lower), upper)


def _load(path: Path) -> yourdfpy.URDF:
    if not path.is_file():
        raise RobotError(f"URDF file {str(path)!r} does not exist")
    try:  # yourdfpy silently recovers from broken XML: check it strictly first
        tag = ET.parse(path).getroot().tag
    except ET.ParseError as err:
        raise RobotError(f"{path}: not well-formed XML ({err})") from None
    if tag != "robot":
        raise RobotError(f"{path}: the root element is <{tag}>; a URDF has <robot>")
    try:
        return yourdfpy.URDF.load(
            str(path),
            load_meshes=False,
            build_scene_graph=False,
            build_collision_scene_graph=False,
            load_collision_meshes=False,
        )
    except Exception as err:  # lxml, KeyError, ValueError, ... on malformed files
        raise RobotError(f"{path}: not a readable URDF ({type(err).__name__}: {err})") from None


def mjcf_from_urdf(path: str | os.PathLike, tcp_link: str | None = None) -> str:
    """MJCF text of the URDF at `path`, with one arm `arm` ending in a `tcp` site at `tcp_link`.

    Args:
        path: a URDF file; meshes are not read.
        tcp_link: the link that carries the TCP site and is the gripper body; default the deepest link
            with no prismatic joint between it and the root (the first in file order on ties), so that a
            gripper's finger joints stay fingers. The site takes that link's axes.

    Returns:
        MJCF text for `mujoco.MjModel.from_xml_string`, with a `home` keyframe at the zero
        configuration clipped into the joint limits.

    Raises:
        RobotError: a missing or unparsable file, an unsupported joint or tree, a bad `tcp_link`.
    """
    path = Path(path)
    urdf = _load(path)
    links = {link.name: link for link in urdf.robot.links}
    parent_joint, children = {}, {name: [] for name in links}
    for joint in urdf.robot.joints:
        if joint.parent not in links or joint.child not in links:
            raise RobotError(f"{path}: joint {joint.name!r} connects unknown links")
        if joint.child in parent_joint:
            raise RobotError(f"{path}: link {joint.child!r} has two parent joints")
        if joint.type not in ("revolute", "continuous", "prismatic", "fixed"):
            raise RobotError(f"{path}: joint {joint.name!r} has unsupported type {joint.type!r}")
        parent_joint[joint.child] = joint
        children[joint.parent].append(joint)
    roots = [name for name in links if name not in parent_joint]
    if len(roots) != 1:
        raise RobotError(f"{path}: the links must form one tree, found roots {roots}")

    # Depth from the root, and the first prismatic joint on the way (arm joints are revolute; a prismatic joint
    # is a finger, below the TCP).
    depth, slide_above, stack = {roots[0]: 0}, {roots[0]: None}, [roots[0]]
    while stack:
        name = stack.pop()
        for joint in children[name]:
            depth[joint.child] = depth[name] + 1
            slide_above[joint.child] = slide_above[name] or (joint.name if joint.type == "prismatic" else None)
            stack.append(joint.child)
    if tcp_link is None:  # the deepest link above every finger: a gripper's palm rather than one of its fingers
        candidates = [name for name in links if slide_above[name] is None]
        tcp_link = max(candidates, key=depth.__getitem__)
    elif tcp_link not in links:
        raise RobotError(f"{path}: tcp_link {tcp_link!r} is not a link; links: {sorted(links)}")
    elif slide_above[tcp_link] is not None:
        raise RobotError(
            f"{path}: tcp_link {tcp_link!r} lies below prismatic joint {slide_above[tcp_link]!r}, and arm joints "
            "must be revolute; choose a link above the gripper's fingers"
        )
    arm_joints, name = [], tcp_link
    while name in parent_joint:
        if parent_joint[name].type != "fixed":
            arm_joints.insert(0, parent_joint[name].name)
        name = parent_joint[name].parent
    if not arm_joints:
        raise RobotError(f"{path}: no movable joint between the root and tcp_link {tcp_link!r}")

    mjcf = ET.Element("mujoco", model=urdf.robot.name or path.stem)
    ET.SubElement(
        mjcf,
        "compiler",
        angle="radian",
        autolimits="true",
        balanceinertia="true",
        boundmass="1e-4",
        boundinertia="1e-8",
    )
    default = ET.SubElement(mjcf, "default")
    flags = {"contype": "0", "conaffinity": "0", "density": "0"}
    ET.SubElement(ET.SubElement(default, "default", {"class": "visual"}), "geom", group="1", **flags)
    sphere_class = ET.SubElement(default, "default", {"class": "sphere"})
    ET.SubElement(sphere_class, "geom", type="sphere", group="3", rgba="0.9 0.3 0.2 0.35", **flags)
    arm_data = f"joints={' '.join(arm_joints)};tcp=tcp;gripper={tcp_link}"
    ET.SubElement(ET.SubElement(mjcf, "custom"), "text", name="jaxgrasp:arm:arm", data=arm_data)
    worldbody = ET.SubElement(mjcf, "worldbody")
    home: list[float] = []  # in qpos order: bodies are written depth first, as MuJoCo numbers them

    def add_body(parent: ET.Element, link_name: str, T_parent_link: np.ndarray) -> None:
        link = links[link_name]
        body = ET.SubElement(parent, "body", name=link_name, **_frame(T_parent_link))
        inertial = link.inertial
        if inertial is not None and inertial.mass is not None and float(inertial.mass) > 0:
            T = _origin(inertial)  # URDF inertia is given in the inertial frame: rotate it
            inertia = T[:3, :3] @ np.asarray(inertial.inertia, float) @ T[:3, :3].T
            full = inertia[[0, 1, 2, 0, 0, 1], [0, 1, 2, 1, 2, 2]]
            ET.SubElement(
                body,
                "inertial",
                pos=_num(T[:3, 3]),
                mass=_num(inertial.mass),
                fullinertia=_num(full),
            )
        joint = parent_joint.get(link_name)
        if joint is not None and joint.type != "fixed":
            home.append(_joint(body, joint, path))
        for item in link.visuals:
            _visual_geom(body, item)
        spheres = [s for c in link.collisions for s in _primitive_spheres(c.geometry, _origin(c))]
        spheres = spheres or [s for v in link.visuals for s in _primitive_spheres(v.geometry, _origin(v))]
        if not spheres and children[link_name]:
            spheres = _chain_spheres([_origin(j)[:3, 3] for j in children[link_name]])
        for centre, radius in spheres:
            ET.SubElement(body, "geom", {"class": "sphere", "pos": _num(centre), "size": _num(radius)})
        if link_name == tcp_link:
            ET.SubElement(body, "site", name="tcp", pos="0 0 0", size="0.005")
        for child in children[link_name]:
            add_body(body, child.child, _origin(child))

    if roots[0] == "world":  # MuJoCo reserves this name: the worldbody stands for that link
        for child in children["world"]:
            add_body(worldbody, child.child, _origin(child))
    else:
        add_body(worldbody, roots[0], np.eye(4))
    ET.SubElement(ET.SubElement(mjcf, "keyframe"), "key", name="home", qpos=_num(home))
    ET.indent(mjcf)
    return ET.tostring(mjcf, encoding="unicode")
