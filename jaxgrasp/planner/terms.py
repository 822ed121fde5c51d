"""The planner's objective terms on decoded variables: trajectory, block poses, per-step collision, IK.

Variables: x_top = (grasps (G, 3), handover poses (H, 6) = position + rotation vector), x_pose = keyframe
configurations (arm-major, see `Layout.keyframes`), x_motion = the trajectory `(n + 1, dof)` whose entries
pinned by keyframes are placeholders (the keyframe values replace them).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from ..objectives import (
    joint_limit_residuals,
    joint_limits,
    penetration_penalty,
    penetration_residual,
    plane_clearance,
    pose_error,
    sphere_clearance,
)
from ..robots import Robot
from ..robots.kinematics import tcp_and_spheres
from ..scene.grasp import block_in_tcp, grasp_pose
from .layout import CARRIED, HANDOVER, Layout, ProblemArrays
from .options import Weights


def exp_so3(omega: jax.Array) -> jax.Array:
    """Rotation matrix of a rotation vector `(3,)`, smooth at 0 (Taylor branch for small angles)."""
    theta_sq = jnp.sum(omega**2)
    small = theta_sq < 1e-8
    safe = jnp.where(small, 1.0, theta_sq)
    theta = jnp.sqrt(safe)
    a = jnp.where(small, 1 - theta_sq / 6, jnp.sin(theta) / theta)
    b = jnp.where(small, 0.5 - theta_sq / 24, (1 - jnp.cos(theta)) / safe)
    k = jnp.stack(
        [
            jnp.stack([0 * omega[0], -omega[2], omega[1]]),
            jnp.stack([omega[2], 0 * omega[0], -omega[0]]),
            jnp.stack([-omega[1], omega[0], 0 * omega[0]]),
        ]
    )
    return jnp.eye(3, dtype=omega.dtype) + a * k + b * (k @ k)


def split_top(layout: Layout, arrays: ProblemArrays, x_top: jax.Array):
    """Grasps `(G, 3)` and handover block poses: rotations `(H, 3, 3)`, positions `(H, 3)`."""
    grasps = x_top[: 3 * layout.num_grasps].reshape(layout.num_grasps, 3)
    h = x_top[3 * layout.num_grasps :].reshape(layout.num_handovers, 6)
    rots = jax.vmap(exp_so3)(h[:, 3:]) @ arrays.handover_rot_ref if layout.num_handovers else arrays.handover_rot_ref
    return grasps, rots, arrays.handover_pos_ref + h[:, :3]


def trajectory(arrays: ProblemArrays, x_motion: jax.Array, x_pose: jax.Array) -> jax.Array:
    """The full trajectory `(n + 1, dof)`: keyframe values where pinned, x_motion elsewhere."""
    pinned_values = jnp.zeros_like(x_motion).at[arrays.pin_step, arrays.pin_joint].set(x_pose)
    return jnp.where(arrays.pinned, pinned_values, x_motion)


def keyframe_configurations(layout: Layout, arrays: ProblemArrays, x_pose: jax.Array) -> jax.Array:
    """Full configurations `(Kf, dof)` of the keyframes: the keyframe arm's joints from x_pose, the rest home."""
    rows, offset = [], 0
    for k in layout.keyframes:
        joints = jnp.asarray(layout.arm_joints[k.arm])
        rows.append(arrays.q_home.at[joints].set(x_pose[offset : offset + len(joints)]))
        offset += len(joints)
    return jnp.stack(rows)


def keyframe_targets(layout: Layout, arrays: ProblemArrays, x_top: jax.Array):
    """TCP targets T(p) `(Kf, 3, 3)`, `(Kf, 3)`: block pose (given or handover variable) times T_block_tcp."""
    grasps, h_rot, h_pos = split_top(layout, arrays, x_top)
    rots, poss = [], []
    for i, k in enumerate(layout.keyframes):
        r_b, p_b = (h_rot[k.handover], h_pos[k.handover]) if k.handover >= 0 else (arrays.kf_rot[i], arrays.kf_pos[i])
        r, p = grasp_pose(r_b, p_b, grasps[k.grasp])
        rots.append(r)
        poss.append(p)
    return jnp.stack(rots), jnp.stack(poss)


def keyframe_ik(robot: Robot, layout: Layout, arrays: ProblemArrays, x_pose, x_top, w: Weights) -> jax.Array:
    """sum_k ||K(q_k) - T_k(p)||^2 over all keyframes (O_IK)."""
    q_kf = keyframe_configurations(layout, arrays, x_pose)
    r_t, p_t = keyframe_targets(layout, arrays, x_top)
    r_tcp, p_tcp, _ = jax.vmap(lambda q: tcp_and_spheres(robot, q))(q_kf)
    arms = jnp.asarray([k.arm for k in layout.keyframes])
    idx = jnp.arange(len(layout.keyframes))
    return pose_error(r_tcp[idx, arms], p_tcp[idx, arms], r_t, p_t, w.ik_rotation_scale)


def block_poses(arrays: ProblemArrays, step, grasps, h_rot, h_pos, r_tcp, p_tcp):
    """World poses of every block `(B, 3, 3)`, `(B, 3)` at one step: static, carried, or at a handover."""
    mode, r_static, p_static = arrays.block_mode[step], arrays.block_rot[step], arrays.block_pos[step]
    arm, grasp, handover = arrays.block_arm[step], arrays.block_grasp[step], arrays.block_handover[step]
    r_tb, p_tb = jax.vmap(block_in_tcp)(grasps[grasp])
    r_carried = r_tcp[arm] @ r_tb
    p_carried = p_tcp[arm] + jnp.einsum("bij,bj->bi", r_tcp[arm], p_tb)
    if h_rot.shape[0]:
        r_hand, p_hand = h_rot[handover], h_pos[handover]
    else:
        r_hand, p_hand = r_static, p_static
    sel = lambda carried, hand, static, m: jnp.where(  # noqa: E731
        m == CARRIED, carried, jnp.where(m == HANDOVER, hand, static)
    )
    return sel(r_carried, r_hand, r_static, mode[:, None, None]), sel(p_carried, p_hand, p_static, mode[:, None])


def _group_index(layout: Layout) -> tuple[np.ndarray, ...]:
    """The static rows that some step lets count: robot spheres of the robot-obstacle and robot-table groups,
    (sphere, block) rows of the robot-block group and (block, block') rows of the block-block group."""
    robot_block = np.asarray(layout.robot_block_pairs, np.int32).reshape(-1, 2)
    block_block = np.asarray(layout.block_pairs, np.int32).reshape(-1, 2)
    obstacle, table = np.asarray(layout.obstacle_spheres, np.int32), np.asarray(layout.table_spheres, np.int32)
    return obstacle, table, robot_block[:, 0], robot_block[:, 1], block_block[:, 0], block_block[:, 1]


def _arm_tables(robot: Robot, layout: Layout) -> tuple[tuple[np.ndarray, np.ndarray], ...]:
    """For the robot-obstacle, robot-table, robot-block and self groups: `(arms, L)` rows of the group whose spheres
    (both, for self pairs) are on each arm, padded to the longest arm's count with row 0, and `(arms, L)` flags of
    the rows that are real."""
    sphere_arm = robot.sphere_arm
    s_obs, s_tab, s_rb, *_ = _group_index(layout)
    pairs = robot.self_pair_index
    arms = np.arange(len(robot.arms))[:, None]
    owned = [
        sphere_arm[s_obs] == arms,
        sphere_arm[s_tab] == arms,
        sphere_arm[s_rb] == arms,
        (sphere_arm[pairs[:, 0]] == arms) & (sphere_arm[pairs[:, 1]] == arms),
    ]
    tables = []
    for mine in owned:
        width = int(mine.sum(axis=1).max(initial=0))
        rows, real = np.zeros((len(robot.arms), width), np.int32), np.zeros((len(robot.arms), width), bool)
        for a in range(len(robot.arms)):
            (own,) = np.nonzero(mine[a])
            rows[a, : len(own)], real[a, : len(own)] = own, True
        tables.append((rows, real))
    return tuple(tables)


def _arm_rows(robot: Robot, layout: Layout, arm):
    """Per robot group (obstacle, table, block, self): the rows that are `arm`'s (may be traced), and their flags."""
    return [(jnp.asarray(rows)[arm], jnp.asarray(real)[arm]) for rows, real in _arm_tables(robot, layout)]


def step_points(robot: Robot, arrays: ProblemArrays, q, step, grasps, h_rot, h_pos) -> tuple[jax.Array, jax.Array]:
    """The sphere centres that move with q at one step: the robot's `(S, 3)` and the blocks' `(B, kb, 3)`."""
    r_tcp, p_tcp, centres = tcp_and_spheres(robot, q)
    r_b, p_b = block_poses(arrays, step, grasps, h_rot, h_pos, r_tcp, p_tcp)
    block_centres = p_b[:, None, :] + jnp.einsum("bij,bkj->bki", r_b, arrays.block_sphere_local.astype(q.dtype))
    return centres, block_centres


def step_clearances(robot: Robot, layout: Layout, arrays: ProblemArrays, q, step, grasps, h_rot, h_pos):
    """Signed clearances at one step with their activity masks, as a list of (clearance, active) pairs.

    The robot and block-block groups hold only the spheres and pairs that `layout` says some step lets count.
    """
    centres, block_centres = step_points(robot, arrays, q, step, grasps, h_rot, h_pos)
    return clearances_at(robot, layout, arrays, centres, block_centres, step)


def clearances_at(robot: Robot, layout: Layout, arrays: ProblemArrays, centres, block_centres, step, arm=None):
    """`step_clearances` from the step's moving sphere centres (`step_points`).

    `arm` (an arm's index, may be traced; None: every group): only the pairs that arm's spheres take part in, the
    arm against obstacles, the table, the blocks and itself, computed for its spheres alone (padded to the arm with
    the most, the padding inactive). The keyframes' IK level counts no other pair (the holders of carried blocks
    are not known there), and a dual-arm scene's other groups are most of the pairs (benchmarks/RESULTS.md,
    session 37).
    """
    dtype = centres.dtype
    radii = robot.sphere_radius.astype(dtype)
    block_radii = arrays.block_sphere_radius.astype(dtype)
    valid = arrays.block_sphere_valid
    block_moving = arrays.block_env_active[step]
    obs_c, obs_r = arrays.obstacles[:, :3].astype(dtype), arrays.obstacles[:, 3].astype(dtype)
    table = arrays.table_height.astype(dtype)
    s_obs, s_tab, s_rb, b_rb, first, second = _group_index(layout)
    i, j = robot.self_pair_index.T
    ones = [np.ones(len(index), bool) for index in (s_obs, s_tab, s_rb, i)]  # rows that exist
    if arm is not None:  # the arm's rows of each robot group, padded to one length for every arm
        rows, ones = zip(*_arm_rows(robot, layout, arm), strict=True)
        take = lambda index, group: jnp.asarray(index)[rows[group]]  # noqa: E731
        s_obs, s_tab, s_rb, b_rb, i, j = (
            take(s_obs, 0),
            take(s_tab, 1),
            take(s_rb, 2),
            take(b_rb, 2),
            take(i, 3),
            take(j, 3),
        )
    pairs = []
    # robot - obstacles (moving spheres), robot - table
    pairs.append(
        (
            sphere_clearance(centres[s_obs][:, None], radii[s_obs][:, None], obs_c[None], obs_r[None]),
            ones[0][:, None] & jnp.ones((1, obs_r.shape[0]), bool),
        )
    )
    table_active = arrays.robot_table_active[step][s_tab] & arrays.has_table & ones[1]
    pairs.append((plane_clearance(centres[s_tab], radii[s_tab], table), table_active))
    # robot - blocks (the holding gripper excluded around its contact)
    rb = sphere_clearance(centres[s_rb][:, None], radii[s_rb][:, None], block_centres[b_rb], block_radii[b_rb])
    pairs.append((rb, (arrays.robot_block_active[step][s_rb, b_rb] & ones[2])[:, None] & valid[b_rb]))
    # robot self-collision (includes arm - arm)
    self_pairs = (sphere_clearance(centres[i], radii[i], centres[j], radii[j]), jnp.asarray(ones[3]))
    if arm is not None:
        return [*pairs, self_pairs]
    # carried blocks - obstacles, table, other blocks
    bo = sphere_clearance(block_centres[:, :, None], block_radii[:, :, None], obs_c[None, None], obs_r[None, None])
    pairs.append((bo, (block_moving[:, None] & valid)[:, :, None] & jnp.ones_like(bo, bool)))
    pairs.append((plane_clearance(block_centres, block_radii, table), block_moving[:, None] & valid & arrays.has_table))
    # Pairs of two blocks b < b' only (`block_block_active` is strictly upper triangular)
    bb = sphere_clearance(
        block_centres[first][:, :, None],
        block_radii[first][:, :, None],
        block_centres[second][:, None],
        block_radii[second][:, None],
    )
    bb_active = (
        arrays.block_block_active[step][first, second][:, None, None]
        & valid[first][:, :, None]
        & valid[second][:, None]
    )
    pairs.append((bb, bb_active))
    pairs.append(self_pairs)
    return pairs


def step_residuals(robot, layout, arrays, q, step, grasps, h_rot, h_pos, w: Weights, arm=None) -> jax.Array:
    """Collision residuals r at one step, flattened: O_collision = sum r^2, r = sqrt(w) max(0, margin - d) unsmoothed;
    `arm` as in `clearances_at`.

    The least-squares form gives the Gauss-Newton Hessian 2 J^T J that the motion level's Newton uses.
    """
    centres, block_centres = step_points(robot, arrays, q, step, grasps, h_rot, h_pos)
    return step_residuals_at(robot, layout, arrays, centres, block_centres, step, w, arm)


def step_residuals_at(robot, layout, arrays, centres, block_centres, step, w: Weights, arm=None) -> jax.Array:
    """`step_residuals` from the step's moving sphere centres (`step_points`)."""
    out = []
    for clearance, active in clearances_at(robot, layout, arrays, centres, block_centres, step, arm):
        residual = penetration_residual(clearance, w.collision_margin, w.collision_smoothing)
        out.append(jnp.where(active, residual, 0.0).ravel())
    return jnp.sqrt(w.collision) * jnp.concatenate(out)


PAIR_GROUPS = ("robot_obstacle", "robot_table", "robot_block", "block_obstacle", "block_table", "block_block", "self")


def step_collision_groups(robot, layout, arrays, q, step, grasps, h_rot, h_pos, w: Weights) -> jax.Array:
    """Collision cost per pair group `(len(PAIR_GROUPS),)` at one step (for diagnostics)."""
    return jnp.stack(
        [
            w.collision * penetration_penalty(c, w.collision_margin, a, w.collision_smoothing)
            for c, a in step_clearances(robot, layout, arrays, q, step, grasps, h_rot, h_pos)
        ]
    )


def step_collision(robot, layout, arrays, q, step, grasps, h_rot, h_pos, w: Weights, arm=None):
    """O_collision at one step: sum of B-_margin(d) (objectives.collision) over the active sphere pairs (`arm` as
    in `clearances_at`)."""
    return jnp.sum(jnp.square(step_residuals(robot, layout, arrays, q, step, grasps, h_rot, h_pos, w, arm)))


def min_clearance(robot, layout, arrays, q, step, grasps, h_rot, h_pos):
    """Smallest active clearance (m) at one step (+inf if nothing is active)."""
    return jnp.min(
        jnp.stack(
            [
                jnp.min(jnp.where(a, c, jnp.inf), initial=jnp.inf)
                for c, a in step_clearances(robot, layout, arrays, q, step, grasps, h_rot, h_pos)
            ]
        )
    )


def limit_residuals(arrays: ProblemArrays, q, w: Weights):
    return joint_limit_residuals(q, arrays.q_min.astype(q.dtype), arrays.q_max.astype(q.dtype), w.limits_smoothing)


def weighted_limit_residuals(arrays: ProblemArrays, q, w: Weights):
    """The joint-limit residuals whose sum of squares is the motion level's limit term at one step."""
    return jnp.sqrt(w.limits) * limit_residuals(arrays, q, w)


def limits(arrays: ProblemArrays, q, w: Weights):
    return joint_limits(q, arrays.q_min.astype(q.dtype), arrays.q_max.astype(q.dtype), w.limits_smoothing)
