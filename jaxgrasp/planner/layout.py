"""Scene -> problem arrays: the timeline becomes keyframes, grasp variables and per-step collision masks.

All of this is Python analysis done once per scene structure. The result is a hashable `Layout` (counts and
index tables, static under jit) and a `ProblemArrays` pytree (poses, obstacles, masks: traced).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from ..errors import SceneError
from ..robots import Robot, sphere_centers, tcp_poses
from ..scene import Scene, block_pose_at_pick, box_covering_spheres, matrix_from_quat
from .options import PlanOptions

STATIC, CARRIED, HANDOVER = 0, 1, 2


@dataclasses.dataclass(frozen=True)
class Keyframe:
    """One IK keyframe: `arm` holds block `block` with grasp `grasp` at `step`."""

    arm: int
    step: int
    task: int
    grasp: int  # index into the grasp variables
    handover: int  # index into the handover poses, or -1 when the block pose is given
    kind: str  # pick | place | give | receive


@dataclasses.dataclass(frozen=True)
class Layout:
    """Static structure of a planning problem (hashable; a jit static argument)."""

    num_steps: int  # n: configurations 0..n
    dof: int
    arm_joints: tuple[tuple[int, ...], ...]  # per arm, indices into q
    keyframes: tuple[Keyframe, ...]  # ordered arm-major, then by step: the layout of x_pose
    grasp_owner: tuple[tuple[int, int], ...]  # per grasp variable: (task, arm)
    num_handovers: int
    num_blocks: int
    # Robot spheres, (sphere, block) and (block, block') pairs whose clearance some step's mask lets count: the
    # others (fixed spheres against obstacles, a gripper against the block it holds throughout, b' <= b) would be
    # residuals that are always zero, yet cost a row in every Jacobian.
    obstacle_spheres: tuple[int, ...]
    table_spheres: tuple[int, ...]
    robot_block_pairs: tuple[tuple[int, int], ...]
    block_pairs: tuple[tuple[int, int], ...]

    @property
    def num_grasps(self) -> int:
        return len(self.grasp_owner)

    @property
    def num_top(self) -> int:
        return 3 * self.num_grasps + 6 * self.num_handovers

    @property
    def pose_size(self) -> int:
        return sum(len(self.arm_joints[k.arm]) for k in self.keyframes)

    def keyframes_of_arm(self, arm: int) -> tuple[int, ...]:
        return tuple(i for i, k in enumerate(self.keyframes) if k.arm == arm)


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class ProblemArrays:
    """Numeric data of a problem (all traced). T = n + 1 steps, B blocks, K block spheres, O obstacles."""

    q_home: jax.Array  # (dof,)
    q_min: jax.Array  # (dof,)
    q_max: jax.Array
    pinned: jax.Array  # (T, dof) bool: entries fixed by keyframes (mid-level variables)
    pin_step: jax.Array  # (P,) int: x_pose entry -> trajectory step
    pin_joint: jax.Array  # (P,) int: x_pose entry -> joint
    velocity_weights: jax.Array  # (n, dof): slow-approach weights next to keyframes
    kf_rot: jax.Array  # (Kf, 3, 3) given block rotation at each keyframe (unused for handovers)
    kf_pos: jax.Array  # (Kf, 3)
    handover_rot_ref: jax.Array  # (H, 3, 3) rotation the handover pose's rotation vector is relative to
    handover_pos_ref: jax.Array  # (H, 3)
    block_half: jax.Array  # (G, 2) half sizes of the grasped side (x, y) per grasp variable
    block_mode: jax.Array  # (T, B) int: STATIC / CARRIED / HANDOVER
    block_rot: jax.Array  # (T, B, 3, 3) static pose
    block_pos: jax.Array  # (T, B, 3)
    block_arm: jax.Array  # (T, B) int holding arm (CARRIED)
    block_grasp: jax.Array  # (T, B) int grasp variable (CARRIED)
    block_handover: jax.Array  # (T, B) int handover pose (HANDOVER)
    block_sphere_local: jax.Array  # (B, K, 3)
    block_sphere_radius: jax.Array  # (B, K)
    block_sphere_valid: jax.Array  # (B, K) bool
    robot_block_active: jax.Array  # (T, S, B) bool
    robot_table_active: jax.Array  # (T, S) bool: moving spheres, the gripper excluded near its contacts
    block_env_active: jax.Array  # (T, B) bool: carried blocks vs table and obstacles, off near contacts
    block_block_active: jax.Array  # (T, B, B) bool, strictly upper triangular
    sphere_moves: jax.Array  # (S,) bool: sphere depends on some joint
    obstacles: jax.Array  # (O, 4) [cx, cy, cz, r]
    table_height: jax.Array  # ()
    has_table: jax.Array  # () bool
    x_top_init: jax.Array  # (num_top,)


def _block_spheres(scene: Scene) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    # A single row of spheres along the block (radius just over its half cross-section) keeps the pair
    # count low; the covering errs on the safe side.
    covers = [
        box_covering_spheres(
            np.zeros(3), b.size, np.array([1.0, 0, 0, 0]), 1.2 * np.linalg.norm(np.sort(b.size)[:2]) / 2
        )
        for b in scene.blocks
    ]
    k = max(len(c) for c in covers)
    local = np.zeros((len(covers), k, 3))
    radius = np.zeros((len(covers), k))
    valid = np.zeros((len(covers), k), bool)
    for i, c in enumerate(covers):
        local[i, : len(c)], radius[i, : len(c)], valid[i, : len(c)] = c[:, :3], c[:, 3], True
    return local, radius, valid


def _top_down_theta(block_quat) -> float:
    """The grasp angle whose approach direction (block frame (sin t, -cos t, 0)) points most downwards."""
    r = matrix_from_quat(block_quat)
    return float(np.arctan2(-r[2, 0], r[2, 1]))


@jax.jit
def _home_kinematics(robot: Robot, q_home: jax.Array) -> tuple[jax.Array, jax.Array]:
    """The arms' TCP positions at home and the sphere heights' derivatives there, `d z / d q` `(S, dof)`.

    Compiled once per robot: run op by op, these two took 0.13 s of every problem's build, a tenth of a
    whole 32-step solve on a CPU.
    """
    _, tcp_p = tcp_poses(robot, q_home)
    return tcp_p, jax.jacfwd(lambda q: sphere_centers(robot, q)[:, 2])(q_home)


def build_problem(scene: Scene, robot: Robot, options: PlanOptions) -> tuple[Layout, ProblemArrays]:
    """Analyse the scene's timeline into a `Layout` and its `ProblemArrays`."""
    n, T, dof = scene.steps, scene.steps + 1, robot.dof
    arm_index = {a.name: i for i, a in enumerate(robot.arms)}
    block_index = {b.name: i for i, b in enumerate(scene.blocks)}
    num_blocks = len(scene.blocks)
    window = options.contact_window

    raw_keyframes, grasp_owner, grasp_init, grasp_half = [], [], [], []
    handover_pos, handover_rot = [], []
    holding = []  # (block, arm, grasp, first step, last step, first handover, last handover)
    q_home = np.asarray(robot.qpos_home)[np.array([i for a in robot.arms for i in a.qpos_indices])]
    q_home_tcp_p, dz_dq = (np.asarray(a) for a in _home_kinematics(robot, jnp.asarray(q_home)))
    for t, task in enumerate(scene.tasks):
        b = block_index[task.block]
        block = scene.blocks[b]
        pick_pos, pick_quat = block_pose_at_pick(scene, t)
        holders = [task.arm, *(h.arm for h in task.handovers)]
        steps = [task.pick_step, *(h.step for h in task.handovers), task.place_step]
        handover_ids = []
        for j, h in enumerate(task.handovers):
            handover_ids.append(len(handover_pos))
            giver, taker = arm_index[holders[j]], arm_index[h.arm]
            mid = 0.5 * (np.asarray(q_home_tcp_p[giver]) + np.asarray(q_home_tcp_p[taker]))
            handover_pos.append(mid + np.array([0.05, 0.0, 0.1]))
            # Block long axis from giver to taker, its +y up: both grippers can come from above.
            x_axis = np.asarray(q_home_tcp_p[taker]) - np.asarray(q_home_tcp_p[giver])
            x_axis[2] = 0.0
            x_axis = x_axis / max(np.linalg.norm(x_axis), 1e-9)
            y_axis = np.array([0.0, 0.0, 1.0])
            handover_rot.append(np.stack([x_axis, y_axis, np.cross(x_axis, y_axis)], axis=1))
        for j, arm_name in enumerate(holders):
            g = len(grasp_owner)
            grasp_owner.append((t, arm_index[arm_name]))
            guess = task.grasp_guess if (j == 0 and task.grasp_guess is not None) else None
            if guess is None:
                # Holders of a handed-over block start at opposite ends, so their grippers stay apart.
                offset = 0.0 if not task.handovers else (-0.3 if j % 2 == 0 else 0.3) * block.size[0]
                known = (pick_pos, pick_quat) if j == 0 else (None, task.place_quat) if j == len(holders) - 1 else None
                guess = np.array([offset, 0.0, _top_down_theta(known[1]) if known else 0.0])
            grasp_init.append(np.asarray(guess, float))
            grasp_half.append(block.size[:2] / 2)
            arm = arm_index[arm_name]
            h_in = handover_ids[j - 1] if j > 0 else -1
            h_out = handover_ids[j] if j < len(task.handovers) else -1
            start_pose = (pick_pos, pick_quat) if j == 0 else None
            end_pose = (task.place_position, task.place_quat) if j == len(holders) - 1 else None
            raw_keyframes.append((arm, steps[j], t, g, h_in, "pick" if j == 0 else "receive", start_pose))
            raw_keyframes.append((arm, steps[j + 1], t, g, h_out, "place" if h_out < 0 else "give", end_pose))
            holding.append((b, arm, g, steps[j], steps[j + 1], h_in, h_out))

    # Keyframes arm-major then by step: this fixes the layout of the mid-level vector.
    raw_keyframes.sort(key=lambda k: (k[0], k[1]))
    keyframes, kf_rot, kf_pos = [], [], []
    for arm, step, t, g, h, kind, pose in raw_keyframes:
        keyframes.append(Keyframe(arm, step, t, g, h, kind))
        if pose is None:
            kf_rot.append(np.eye(3))
            kf_pos.append(np.zeros(3))
        else:
            kf_rot.append(matrix_from_quat(pose[1]))
            kf_pos.append(np.asarray(pose[0]))
    seen = {}
    for k in keyframes:
        if (k.arm, k.step) in seen:
            raise SceneError(f"scene {scene.name!r}: arm {robot.arms[k.arm].name!r} has two keyframes at step {k.step}")
        seen[(k.arm, k.step)] = k

    arm_joints = tuple(a.q_indices for a in robot.arms)
    pinned = np.zeros((T, dof), bool)
    pin_step, pin_joint = [], []
    velocity_weights = np.zeros((n, dof))
    for k in keyframes:
        joints = list(arm_joints[k.arm])
        pinned[k.step, joints] = True
        pin_step += [k.step] * len(joints)
        pin_joint += joints
        if k.step > 0:
            velocity_weights[k.step - 1, joints] = 1.0
        if k.step < n:
            velocity_weights[k.step, joints] = 1.0

    # Per-step block states.
    block_mode = np.zeros((T, num_blocks), np.int32)
    block_arm = np.zeros((T, num_blocks), np.int32)
    block_grasp = np.zeros((T, num_blocks), np.int32)
    block_handover = np.zeros((T, num_blocks), np.int32)
    block_rot = np.zeros((T, num_blocks, 3, 3))
    block_pos = np.zeros((T, num_blocks, 3))
    for b, block in enumerate(scene.blocks):
        for step in range(T):  # a block rests where its last task placed it, else where it started
            rot, pos = matrix_from_quat(block.quat), block.position
            for t in scene.tasks_of_block(block.name):
                if step >= scene.tasks[t].place_step:
                    rot, pos = matrix_from_quat(scene.tasks[t].place_quat), scene.tasks[t].place_position
            block_rot[step, b], block_pos[step, b] = rot, pos
    sphere_arm = robot.sphere_arm
    robot_block_active = np.ones((T, robot.num_spheres, num_blocks), bool)
    # Spheres whose height no joint can change (the UR5 shoulder turns about the vertical) keep a constant
    # table clearance: a table term for them would be a constant cost, so they get none.
    height_varies = np.abs(dz_dq).max(axis=1) > 1e-9
    robot_table_active = np.repeat(((sphere_arm >= 0) & height_varies)[None], T, 0)
    block_block_active = np.triu(np.ones((num_blocks, num_blocks), bool), 1)[None].repeat(T, 0)
    moving = np.zeros((T, num_blocks), bool)
    moving_near_contact = np.zeros((T, num_blocks), bool)
    for b, arm, g, first, last, h_in, h_out in holding:
        for step in range(first + 1, last):
            block_mode[step, b], block_arm[step, b], block_grasp[step, b] = CARRIED, arm, g
            moving[step, b] = True
        for step, h in ((first, h_in), (last, h_out)):
            if h >= 0:
                block_mode[step, b], block_handover[step, b] = HANDOVER, h
        gripper = robot.spheres_of_bodies(robot.arms[arm].gripper_bodies)
        lo, hi = max(first - window, 0), min(last + window, n)
        robot_block_active[lo : hi + 1, gripper[:, None], b] = False
        # A block resting on the table is gripped with the fingertips near the table: no table term for the
        # gripper and its block right at the contacts (the slow approach keeps them close there).
        for contact in (first, last):
            near = slice(max(contact - window, 0), min(contact + window, n) + 1)
            robot_table_active[near, gripper] = False
            moving_near_contact[near, b] = True
        block_block_active[max(first - window, 0) : first + window + 1, b, :] = False
        block_block_active[max(first - window, 0) : first + window + 1, :, b] = False
        block_block_active[max(last - window, 0) : last + window + 1, b, :] = False
        block_block_active[max(last - window, 0) : last + window + 1, :, b] = False
    for step in range(T):  # static blocks never move against each other
        both_static = ~moving[step][:, None] & ~moving[step][None, :]
        block_block_active[step] &= ~both_static

    local, radius, valid = _block_spheres(scene)
    x_top_init = np.concatenate([np.ravel(grasp_init), np.zeros(6 * len(handover_pos))])
    layout = Layout(
        num_steps=n,
        dof=dof,
        arm_joints=arm_joints,
        keyframes=tuple(keyframes),
        grasp_owner=tuple(grasp_owner),
        num_handovers=len(handover_pos),
        num_blocks=num_blocks,
        obstacle_spheres=tuple(np.flatnonzero(sphere_arm >= 0).tolist()),
        table_spheres=tuple(np.flatnonzero(robot_table_active.any(axis=0)).tolist()),
        robot_block_pairs=tuple(map(tuple, np.argwhere(robot_block_active.any(axis=0)).tolist())),
        block_pairs=tuple(map(tuple, np.argwhere(block_block_active.any(axis=0)).tolist())),
    )
    obstacles = scene.obstacle_spheres()
    arrays = ProblemArrays(
        q_home=jnp.asarray(q_home),
        q_min=jnp.asarray(robot.q_min),
        q_max=jnp.asarray(robot.q_max),
        pinned=jnp.asarray(pinned),
        pin_step=jnp.asarray(np.array(pin_step, np.int32)),
        pin_joint=jnp.asarray(np.array(pin_joint, np.int32)),
        velocity_weights=jnp.asarray(velocity_weights),
        kf_rot=jnp.asarray(np.array(kf_rot)),
        kf_pos=jnp.asarray(np.array(kf_pos)),
        handover_rot_ref=jnp.asarray(np.array(handover_rot).reshape(-1, 3, 3)),
        handover_pos_ref=jnp.asarray(np.array(handover_pos).reshape(-1, 3)),
        block_half=jnp.asarray(np.array(grasp_half)),
        block_mode=jnp.asarray(block_mode),
        block_rot=jnp.asarray(block_rot),
        block_pos=jnp.asarray(block_pos),
        block_arm=jnp.asarray(block_arm),
        block_grasp=jnp.asarray(block_grasp),
        block_handover=jnp.asarray(block_handover),
        block_sphere_local=jnp.asarray(local),
        block_sphere_radius=jnp.asarray(radius),
        block_sphere_valid=jnp.asarray(valid),
        robot_block_active=jnp.asarray(robot_block_active),
        block_block_active=jnp.asarray(block_block_active),
        robot_table_active=jnp.asarray(robot_table_active),
        block_env_active=jnp.asarray(moving & ~moving_near_contact),
        sphere_moves=jnp.asarray(sphere_arm >= 0),
        obstacles=jnp.asarray(obstacles.reshape(-1, 4)),
        # Strongly typed, as the other arrays are: arrays built by hand with a new height reuse the compiled programs.
        table_height=jnp.asarray(np.asarray(scene.table.height if scene.table else 0.0, np.float64)),
        has_table=jnp.asarray(scene.table is not None),
        x_top_init=jnp.asarray(x_top_init),
    )
    return layout, arrays
