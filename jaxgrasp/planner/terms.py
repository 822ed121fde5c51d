"""The planner's objective terms on decoded variables: trajectory, block poses, per-step collision, IK.

Variables: x_top = (grasps (G, 3), handover poses (H, 6) = position + rotation vector), x_pose = keyframe
configurations (arm-major, see `Layout.keyframes`), x_motion = the trajectory `(n + 1, dof)` whose entries
pinned by keyframes are placeholders (the keyframe values replace them).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from ..objectives import (
    joint_limit_residuals,
    joint_limits,
    penetration_penalty,
    penetration_residual,
    plane_clearance,
    pose_error,
    sphere_clearance,
    sphere_clearance_jacobian,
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


def step_points(robot: Robot, arrays: ProblemArrays, q, step, grasps, h_rot, h_pos):
    """The moving points of one step: robot sphere centres `(S, 3)` and block sphere centres `(B, Kb, 3)`."""
    r_tcp, p_tcp, centres = tcp_and_spheres(robot, q)
    r_b, p_b = block_poses(arrays, step, grasps, h_rot, h_pos, r_tcp, p_tcp)
    block_centres = p_b[:, None, :] + jnp.einsum("bij,bkj->bki", r_b, arrays.block_sphere_local.astype(q.dtype))
    return centres, block_centres


def step_clearances(robot: Robot, arrays: ProblemArrays, q, step, grasps, h_rot, h_pos):
    """Signed clearances at one step with their activity masks, as a list of (clearance, active) pairs."""
    points = step_points(robot, arrays, q, step, grasps, h_rot, h_pos)
    return [(clearance, active) for clearance, active, _ in _pair_groups(robot, arrays, step, points, None)]


def step_clearance_jacobians(robot: Robot, arrays: ProblemArrays, q, step, grasps, h_rot, h_pos):
    """`step_clearances` with each group's Jacobian `(..., dof)`, as (clearance, active, jacobian) triples.

    The Jacobians are assembled from the moving points' Jacobians (n . (J_a - J_b) per pair): forward mode
    through the pairs would push every tangent through every pair's intermediates, most of it for pairs far
    outside the margin (benchmarks/RESULTS.md has the costs).
    """
    points_of = lambda q_: (step_points(robot, arrays, q_, step, grasps, h_rot, h_pos),) * 2  # noqa: E731
    jacobians, points = jax.jacfwd(points_of, has_aux=True)(q)
    return _pair_groups(robot, arrays, step, points, jacobians)


def _pair_groups(robot: Robot, arrays: ProblemArrays, step, points, jacobians):
    """(clearance, active, jacobian or None) of each group of `PAIR_GROUPS` from the step's points."""
    centres, block_centres = points
    dtype = centres.dtype
    jac_centres, jac_blocks = (None, None) if jacobians is None else jacobians
    at = lambda jac, index: None if jac is None else jac[index]  # noqa: E731

    def spheres(c_a, jac_a, r_a, c_b, jac_b, r_b):
        jac = None if jac_a is None else sphere_clearance_jacobian(c_a, jac_a, c_b, jac_b)
        return sphere_clearance(c_a, r_a, c_b, r_b), jac

    def plane(c, jac, r):
        return plane_clearance(c, r, table), at(jac, (..., 2, slice(None)))

    radii = robot.sphere_radius.astype(dtype)
    block_radii = arrays.block_sphere_radius.astype(dtype)
    valid = arrays.block_sphere_valid
    moves = arrays.sphere_moves
    block_moving = arrays.block_env_active[step]
    obs_c, obs_r = arrays.obstacles[:, :3].astype(dtype), arrays.obstacles[:, 3].astype(dtype)
    table = arrays.table_height.astype(dtype)
    s = (slice(None),)
    groups = []
    # robot - obstacles, robot - table
    ro = spheres(centres[:, None], at(jac_centres, s + (None,)), radii[:, None], obs_c[None], None, obs_r[None])
    groups.append((ro, jnp.broadcast_to(moves[:, None], (radii.shape[0], obs_r.shape[0]))))
    groups.append((plane(centres, jac_centres, radii), arrays.robot_table_active[step] & arrays.has_table))
    # robot - blocks (the holding gripper excluded around its contact)
    rb = spheres(
        centres[:, None, None],
        at(jac_centres, s + (None, None)),
        radii[:, None, None],
        block_centres[None],
        at(jac_blocks, (None,)),
        block_radii[None],
    )
    groups.append((rb, arrays.robot_block_active[step][:, :, None] & valid[None]))
    # carried blocks - obstacles, table, other blocks
    bo = spheres(
        block_centres[:, :, None],
        at(jac_blocks, s * 2 + (None,)),
        block_radii[:, :, None],
        obs_c[None, None],
        None,
        obs_r[None, None],
    )
    groups.append((bo, (block_moving[:, None] & valid)[:, :, None] & jnp.ones_like(bo[0], bool)))
    groups.append((plane(block_centres, jac_blocks, block_radii), block_moving[:, None] & valid & arrays.has_table))
    bb = spheres(
        block_centres[:, :, None, None],
        at(jac_blocks, s * 2 + (None, None)),
        block_radii[:, :, None, None],
        block_centres[None, None],
        at(jac_blocks, (None, None)),
        block_radii[None, None],
    )
    bb_active = arrays.block_block_active[step][:, None, :, None] & valid[:, :, None, None] & valid[None, None]
    groups.append((bb, bb_active))
    # robot self-collision (includes arm - arm)
    i, j = robot.self_pairs[:, 0], robot.self_pairs[:, 1]
    self_pairs = spheres(centres[i], at(jac_centres, i), radii[i], centres[j], at(jac_centres, j), radii[j])
    groups.append((self_pairs, jnp.ones(i.shape, bool)))
    return [(clearance, active, jac) for (clearance, jac), active in groups]


def step_residuals(robot, arrays, q, step, grasps, h_rot, h_pos, w: Weights, sphere_mask=None) -> jax.Array:
    """Collision residuals r at one step, flattened: O_collision = sum r^2, r = sqrt(w) max(0, margin - d) unsmoothed.

    The least-squares form gives the Gauss-Newton Hessian 2 J^T J that the motion level's Newton uses.
    """
    out = []
    for k, (clearance, active) in enumerate(step_clearances(robot, arrays, q, step, grasps, h_rot, h_pos)):
        if sphere_mask is not None:
            active = active & _robot_mask(k, sphere_mask, robot, clearance.shape)
        residual = penetration_residual(clearance, w.collision_margin, w.collision_smoothing)
        out.append(jnp.where(active, residual, 0.0).ravel())
    return jnp.sqrt(w.collision) * jnp.concatenate(out)


def step_collision_gauss_newton(robot, arrays, q, step, grasps, h_rot, h_pos, w: Weights):
    """J^T J `(dof, dof)` and J^T r `(dof,)` of `step_residuals` (no sphere mask) at one step, r its residuals."""
    jtj = jnp.zeros((q.shape[0],) * 2, q.dtype)
    jtr = jnp.zeros(q.shape, q.dtype)
    scale = jnp.sqrt(w.collision)
    residual_of = lambda c: penetration_residual(c, w.collision_margin, w.collision_smoothing)  # noqa: E731
    for clearance, active, jac in step_clearance_jacobians(robot, arrays, q, step, grasps, h_rot, h_pos):
        # Elementwise, so a tangent of ones gives each residual's slope.
        residual, slope = jax.jvp(residual_of, (clearance,), (jnp.ones_like(clearance),))
        residual = scale * jnp.where(active, residual, 0.0).ravel()
        rows = ((scale * jnp.where(active, slope, 0.0))[..., None] * jac).reshape(-1, q.shape[0])
        jtj, jtr = jtj + rows.T @ rows, jtr + rows.T @ residual
    return jtj, jtr


PAIR_GROUPS = ("robot_obstacle", "robot_table", "robot_block", "block_obstacle", "block_table", "block_block", "self")


def step_collision_groups(robot, arrays, q, step, grasps, h_rot, h_pos, w: Weights) -> jax.Array:
    """Collision cost per pair group `(len(PAIR_GROUPS),)` at one step (for diagnostics)."""
    return jnp.stack(
        [
            w.collision * penetration_penalty(c, w.collision_margin, a, w.collision_smoothing)
            for c, a in step_clearances(robot, arrays, q, step, grasps, h_rot, h_pos)
        ]
    )


def step_collision(robot, arrays, q, step, grasps, h_rot, h_pos, w: Weights, sphere_mask=None):
    """O_collision at one step: sum of B-_margin(d) (objectives.collision) over the active sphere pairs."""
    return jnp.sum(jnp.square(step_residuals(robot, arrays, q, step, grasps, h_rot, h_pos, w, sphere_mask)))


def _robot_mask(k, sphere_mask, robot, shape):
    """Restrict pair groups to the given robot spheres (mid level: one arm alone, no carried blocks)."""
    if k in (0, 1):
        return sphere_mask.reshape(sphere_mask.shape + (1,) * (len(shape) - 1))
    if k == 2:
        return sphere_mask[:, None, None]
    if k == 6:
        i, j = robot.self_pairs[:, 0], robot.self_pairs[:, 1]
        return sphere_mask[i] & sphere_mask[j]
    return jnp.zeros(shape, bool)  # carried-block groups: their holders are not known at this level


def min_clearance(robot, arrays, q, step, grasps, h_rot, h_pos):
    """Smallest active clearance (m) at one step (+inf if nothing is active)."""
    return jnp.min(
        jnp.stack(
            [
                jnp.min(jnp.where(a, c, jnp.inf), initial=jnp.inf)
                for c, a in step_clearances(robot, arrays, q, step, grasps, h_rot, h_pos)
            ]
        )
    )


def limit_residuals(arrays: ProblemArrays, q, w: Weights):
    return joint_limit_residuals(q, arrays.q_min.astype(q.dtype), arrays.q_max.astype(q.dtype), w.limits_smoothing)


def limits(arrays: ProblemArrays, q, w: Weights):
    return joint_limits(q, arrays.q_min.astype(q.dtype), arrays.q_max.astype(q.dtype), w.limits_smoothing)
