"""The `Robot` pytree: an `mjx.Model` plus the metadata the planner needs (arms, limits, sphere proxies).

Everything here is analysed once in Python from the `mujoco.MjModel`; jitted code only sees the array
fields (`jax.tree_util.register_dataclass` data fields) and the static structure (meta fields).
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
from collections.abc import Sequence

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

# mujoco.mjx prints "Failed to import warp" to stdout when the optional warp backend is absent; that would
# pollute every command's output, so its import is silenced (the warp backend is not used here).
with contextlib.redirect_stdout(io.StringIO()):
    from mujoco import mjx

from ..errors import RobotError

ARM_TEXT_PREFIX = "jaxgrasp:arm:"
SPHERE_GROUP = 3
HINGE = int(mujoco.mjtJoint.mjJNT_HINGE)
SLIDE = int(mujoco.mjtJoint.mjJNT_SLIDE)
SPHERE = int(mujoco.mjtGeom.mjGEOM_SPHERE)


@dataclasses.dataclass(frozen=True)
class Arm:
    """One arm: its hinge joints in chain order, its TCP site and gripper bodies (all static)."""

    name: str
    joint_names: tuple[str, ...]
    qpos_indices: tuple[int, ...]
    """Address of each arm joint in `qpos`."""
    q_indices: tuple[int, ...]
    """Position of each arm joint in the robot's planning configuration vector `q`."""
    tcp_site: int
    tcp_name: str
    gripper_bodies: tuple[int, ...]
    """Bodies of the gripper subtree: their spheres may touch the block this arm grasps."""
    chain_bodies: tuple[int, ...]
    """Every body whose pose depends on this arm's joints."""
    base: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """A point on the first joint's axis (world), which no arm joint moves: where `reach` is measured from."""
    reach: float = float("inf")
    """An upper bound on the TCP's distance from `base` over all configurations (inf: not bounded)."""

    @property
    def dof(self) -> int:
        return len(self.joint_names)


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Robot:
    """A robot model for planning.

    The planning configuration `q` (shape `(dof,)`) stacks the arms' joints in `arms` order; every other
    joint (fingers) is held at the `home` keyframe.
    """

    mjx_model: mjx.Model
    qpos_home: jax.Array  # (nq,) keyframe `home`: fingers open, arms at a ready pose
    q_min: jax.Array  # (dof,)
    q_max: jax.Array  # (dof,)
    sphere_local: jax.Array  # (S, 3) sphere centres in their body frames
    sphere_radius: jax.Array  # (S,)
    name: str = dataclasses.field(metadata=dict(static=True))
    arms: tuple[Arm, ...] = dataclasses.field(metadata=dict(static=True))
    body_names: tuple[str, ...] = dataclasses.field(metadata=dict(static=True))
    sphere_body: tuple[int, ...] = dataclasses.field(metadata=dict(static=True))
    # Sphere pairs (i, j) checked for self-collision; static, so that the planner can take subsets while tracing.
    self_pairs: tuple[tuple[int, int], ...] = dataclasses.field(metadata=dict(static=True))
    tree: KinematicTree = dataclasses.field(metadata=dict(static=True))

    @property
    def dof(self) -> int:
        return sum(arm.dof for arm in self.arms)

    @property
    def arm_names(self) -> tuple[str, ...]:
        return tuple(arm.name for arm in self.arms)

    @property
    def self_pair_index(self) -> np.ndarray:
        """The self-collision pairs as a `(P, 2)` int array."""
        return np.asarray(self.self_pairs, np.int32).reshape(-1, 2)

    @property
    def sphere_arm(self) -> np.ndarray:
        """`(S,)` index of the arm whose chain carries each sphere, -1 for the fixed ones."""
        owner = np.full(self.num_spheres, -1, np.int32)
        for a, arm in enumerate(self.arms):
            owner[self.spheres_of_bodies(arm.chain_bodies)] = a
        return owner

    @property
    def num_spheres(self) -> int:
        return len(self.sphere_body)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(name for arm in self.arms for name in arm.joint_names)

    def arm(self, name: str) -> Arm:
        for arm in self.arms:
            if arm.name == name:
                return arm
        raise RobotError(f"robot {self.name!r} has no arm {name!r}; its arms are {self.arm_names}")

    def qpos_from_q(self, q: jax.Array) -> jax.Array:
        """Full MuJoCo `qpos` `(*batch, nq)` from planning configurations `q` `(*batch, dof)`."""
        idx = np.array([i for arm in self.arms for i in arm.qpos_indices])
        home = jnp.broadcast_to(self.qpos_home.astype(q.dtype), q.shape[:-1] + self.qpos_home.shape)
        return home.at[..., idx].set(q)

    def spheres_of_bodies(self, bodies: Sequence[int]) -> np.ndarray:
        """Indices of the spheres attached to any of `bodies`."""
        wanted = set(bodies)
        return np.array([s for s, b in enumerate(self.sphere_body) if b in wanted], dtype=np.int32)


@dataclasses.dataclass(frozen=True)
class KinematicTree:
    """Static structure of the kinematic tree, read once from the model (hashable: a jit static)."""

    parent: tuple[int, ...]  # per body
    body_joints: tuple[tuple[int, ...], ...]  # joint ids of each body, in order
    joint_type: tuple[int, ...]  # mujoco.mjtJoint per joint
    joint_qposadr: tuple[int, ...]


def _arm_texts(model: mujoco.MjModel) -> dict[str, str]:
    texts = {}
    for i in range(model.ntext):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_TEXT, i) or ""
        if name.startswith(ARM_TEXT_PREFIX):
            adr, size = model.text_adr[i], model.text_size[i]
            texts[name[len(ARM_TEXT_PREFIX) :]] = bytes(model.text_data[adr : adr + size - 1]).decode()
    return texts


def _parse_arm_text(model_name: str, arm: str, data: str) -> dict[str, str]:
    fields = {}
    for item in filter(None, (part.strip() for part in data.split(";"))):
        key, sep, value = item.partition("=")
        if not sep:
            raise RobotError(f"{model_name}: arm {arm!r} metadata item {item!r} is not key=value")
        fields[key.strip()] = value.strip()
    for key in ("joints", "tcp"):
        if key not in fields:
            raise RobotError(f"{model_name}: arm {arm!r} metadata lacks '{key}=' (see docs/robot_models.md)")
    return fields


def _subtree(parent: Sequence[int], root: int) -> tuple[int, ...]:
    inside = {root}
    for b in range(root + 1, len(parent)):  # MuJoCo orders bodies so that parents come first
        if parent[b] in inside:
            inside.add(b)
    return tuple(sorted(inside))


def _joint_hops(parent: Sequence[int], body_has_joint: Sequence[bool], a: int, b: int) -> int:
    """Number of joints on the tree path between bodies a and b."""

    def ancestors(x: int) -> list[int]:
        path = [x]
        while x != 0:
            x = parent[x]
            path.append(x)
        return path

    pa, pb = ancestors(a), ancestors(b)
    common = next(x for x in pa if x in set(pb))
    hops = 0
    for path in (pa, pb):
        for x in path[: path.index(common)]:
            hops += int(body_has_joint[x])
    return hops


def _reach_bound(
    model: mujoco.MjModel, data: mujoco.MjData, joint_ids: Sequence[int], tcp: int
) -> tuple[tuple[float, float, float], float]:
    """(a point on the first joint's axis, bound on the TCP's distance from it) of a hinge chain, from the
    kinematics `data` of one configuration.

    A hinge turns its subtree about its axis, so the distance from any point on one joint's axis to any point
    on the next one's (each carried by its body), and from the last axis to the TCP, is the same in every
    configuration; by the triangle inequality their sum bounds the TCP's distance from the point on the first
    axis. Every choice of points gives a valid bound; the points are slid along the axes to make it short
    (for the UR5, 1.06 m against 1.37 m through the joints' anchors). That holds when the arm's joints are the
    only ones between the world and the TCP; otherwise the reach is not bounded (inf).
    """
    on_path, body = set(), int(model.site_bodyid[tcp])
    while body != 0:
        on_path.update(range(model.body_jntadr[body], model.body_jntadr[body] + model.body_jntnum[body]))
        body = int(model.body_parentid[body])
    anchors = np.array([data.xanchor[j] for j in joint_ids])
    if on_path != set(joint_ids):
        return tuple(float(x) for x in anchors[0]), float("inf")
    axes = np.array([data.xaxis[j] for j in joint_ids])
    tcp_position = np.array(data.site_xpos[tcp])

    def length(t: np.ndarray) -> float:
        points = np.vstack([anchors + t[:, None] * axes, tcp_position])
        return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())

    t = _coordinate_descent(length, np.zeros(len(joint_ids)), span=length(np.zeros(len(joint_ids))))
    return tuple(float(x) for x in anchors[0] + t[0] * axes[0]), length(t)


def _coordinate_descent(f, x: np.ndarray, span: float, sweeps: int = 30, steps: int = 40) -> np.ndarray:
    """A minimiser of the convex `f`, one coordinate at a time by golden-section search within `span`."""
    ratio = (np.sqrt(5.0) - 1.0) / 2.0
    x, last = x.copy(), f(x)
    for _ in range(sweeps):
        for i in range(len(x)):

            def along(value: float, i: int = i) -> float:
                return f(np.concatenate([x[:i], [value], x[i + 1 :]]))

            lo, hi = x[i] - span, x[i] + span
            for _ in range(steps):
                a, b = hi - ratio * (hi - lo), lo + ratio * (hi - lo)
                lo, hi = (lo, b) if along(a) < along(b) else (a, hi)
            if along(0.5 * (lo + hi)) < along(x[i]):
                x[i] = 0.5 * (lo + hi)
        value = f(x)
        if last - value < 1e-9 * span:  # a sweep that gains less than a nanometre per metre: done
            break
        last = value
    return x


def robot_from_mjmodel(
    model: mujoco.MjModel, name: str, min_joint_hops: int = 2, home_clearance: float = 0.02
) -> Robot:
    """Build a `Robot` from a compiled MuJoCo model that follows docs/robot_models.md.

    Self-collision pairs are sphere pairs whose bodies are at least `min_joint_hops` joints apart and that
    are at least `home_clearance` apart in the `home` keyframe (pairs that touch there are neighbours by
    design, and penalising them would only fight the robot's own geometry).
    """
    texts = _arm_texts(model)
    if not texts:
        raise RobotError(
            f"{name}: no arm metadata (<custom><text name='{ARM_TEXT_PREFIX}NAME' data='joints=...;tcp=...'/>); "
            "see docs/robot_models.md"
        )
    parent = tuple(int(p) for p in model.body_parentid)
    for j in range(model.njnt):
        if int(model.jnt_type[j]) not in (HINGE, SLIDE):
            raise RobotError(
                f"{name}: joint {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j)!r} is "
                "not a hinge or slide joint; only fixed-base robots are supported"
            )
    key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "home")
    qpos_home = np.array(model.key_qpos[key] if key >= 0 else model.qpos0, dtype=np.float64)
    home = mujoco.MjData(model)
    home.qpos[:] = qpos_home
    mujoco.mj_kinematics(model, home)
    arms, q_min, q_max, offset = [], [], [], 0
    for arm_name, data in texts.items():
        fields = _parse_arm_text(name, arm_name, data)
        joint_names = tuple(fields["joints"].split())
        qpos_idx = []
        for jn in joint_names:
            j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, jn)
            if j < 0:
                raise RobotError(f"{name}: arm {arm_name!r} names joint {jn!r}, which the model lacks")
            if int(model.jnt_type[j]) != HINGE:
                raise RobotError(f"{name}: arm joint {jn!r} must be a hinge joint")
            lo, hi = model.jnt_range[j] if model.jnt_limited[j] else (-2 * np.pi, 2 * np.pi)
            q_min.append(lo)
            q_max.append(hi)
            qpos_idx.append(int(model.jnt_qposadr[j]))
        tcp = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, fields["tcp"])
        if tcp < 0:
            raise RobotError(f"{name}: arm {arm_name!r} names TCP site {fields['tcp']!r}, which the model lacks")
        gripper_name = fields.get("gripper")
        gripper = (
            mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, gripper_name)
            if gripper_name
            else int(model.site_bodyid[tcp])
        )
        if gripper < 0:
            raise RobotError(f"{name}: arm {arm_name!r} names gripper body {gripper_name!r}, which the model lacks")
        joint_ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, jn) for jn in joint_names]
        first_body = int(model.jnt_bodyid[joint_ids[0]])
        base, reach = _reach_bound(model, home, joint_ids, tcp)
        arms.append(
            Arm(
                name=arm_name,
                joint_names=joint_names,
                qpos_indices=tuple(qpos_idx),
                q_indices=tuple(range(offset, offset + len(joint_names))),
                tcp_site=int(tcp),
                tcp_name=fields["tcp"],
                gripper_bodies=_subtree(parent, gripper),
                chain_bodies=_subtree(parent, first_body),
                base=base,
                reach=reach,
            )
        )
        offset += len(joint_names)

    spheres = [
        g for g in range(model.ngeom) if model.geom_group[g] == SPHERE_GROUP and int(model.geom_type[g]) == SPHERE
    ]
    if not spheres:
        raise RobotError(f"{name}: no collision spheres (sphere geoms in group {SPHERE_GROUP})")
    sphere_body = tuple(int(model.geom_bodyid[g]) for g in spheres)
    sphere_local = np.array([model.geom_pos[g] for g in spheres])
    sphere_radius = np.array([model.geom_size[g][0] for g in spheres])

    centres = np.array([home.geom_xpos[g] for g in spheres])
    has_joint = [model.body_jntnum[b] > 0 for b in range(model.nbody)]
    pairs = []
    for a in range(len(spheres)):
        for b in range(a + 1, len(spheres)):
            ba, bb = sphere_body[a], sphere_body[b]
            if ba == bb or _joint_hops(parent, has_joint, ba, bb) < min_joint_hops:
                continue
            if np.linalg.norm(centres[a] - centres[b]) < sphere_radius[a] + sphere_radius[b] + home_clearance:
                continue
            pairs.append((a, b))

    tree = KinematicTree(
        parent=parent,
        body_joints=tuple(
            tuple(range(model.body_jntadr[b], model.body_jntadr[b] + model.body_jntnum[b])) for b in range(model.nbody)
        ),
        joint_type=tuple(int(t) for t in model.jnt_type),
        joint_qposadr=tuple(int(a) for a in model.jnt_qposadr),
    )
    return Robot(
        mjx_model=mjx.put_model(model),
        qpos_home=jnp.asarray(qpos_home),
        q_min=jnp.asarray(np.array(q_min)),
        q_max=jnp.asarray(np.array(q_max)),
        sphere_local=jnp.asarray(sphere_local),
        sphere_radius=jnp.asarray(sphere_radius),
        name=name,
        arms=tuple(arms),
        body_names=tuple(
            mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) or f"body{b}" for b in range(model.nbody)
        ),
        sphere_body=sphere_body,
        self_pairs=tuple((int(i), int(j)) for i, j in pairs),
        tree=tree,
    )
