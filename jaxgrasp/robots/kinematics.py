"""Lean forward kinematics over the arrays of the robot's `mjx.Model`.

`mjx.kinematics` is general (and is the reference these functions are tested equal to), but the planner
evaluates kinematics and its derivatives thousands of times per solve. Here the fixed tree is unrolled at
trace time into a straight line of 3x3 products, which composes well with vmap, jacfwd and hessian
(benchmarks/RESULTS.md has the measured costs).
Frames are rotation matrices `R_world_body` and positions `p_world_body`.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from .robot import HINGE, Robot


def quat_to_matrix(quat: jax.Array) -> jax.Array:
    """Rotation matrices `(*batch, 3, 3)` from unit quaternions `(*batch, 4)` (w, x, y, z)."""
    w, x, y, z = jnp.moveaxis(quat, -1, 0)
    return jnp.stack(
        [
            jnp.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            jnp.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            jnp.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def axis_angle_to_matrix(axis: jax.Array, angle: jax.Array) -> jax.Array:
    """Rodrigues' formula for a unit `axis` (3,) and a scalar `angle`."""
    k = jnp.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]], dtype=angle.dtype)
    return jnp.eye(3, dtype=angle.dtype) + jnp.sin(angle) * k + (1 - jnp.cos(angle)) * (k @ k)


def body_poses(robot: Robot, qpos: jax.Array) -> tuple[jax.Array, jax.Array]:
    """World frames of all bodies for one full `qpos` `(nq,)`.

    Returns `Rs_world_body` `(nbody, 3, 3)` and `ps_world_body` `(nbody, 3)`, equal to MuJoCo's
    `xmat`/`xpos`. Hinge angles and slide offsets are measured from `qpos0`, as in MuJoCo.
    """
    m = robot.mjx_model
    dtype = qpos.dtype
    body_pos = jnp.asarray(m.body_pos, dtype)
    body_rot = quat_to_matrix(jnp.asarray(m.body_quat, dtype))
    jnt_axis = jnp.asarray(m.jnt_axis, dtype)
    jnt_pos = jnp.asarray(m.jnt_pos, dtype)
    qpos0 = jnp.asarray(m.qpos0, dtype)
    tree = robot.tree
    rots = [jnp.eye(3, dtype=dtype)]
    poss = [jnp.zeros(3, dtype)]
    for b in range(1, len(tree.parent)):
        r_parent, p_parent = rots[tree.parent[b]], poss[tree.parent[b]]
        r = r_parent @ body_rot[b]
        p = p_parent + r_parent @ body_pos[b]
        for j in tree.body_joints[b]:
            adr = tree.joint_qposadr[j]
            value = qpos[adr] - qpos0[adr]
            if tree.joint_type[j] == HINGE:
                anchor = p + r @ jnt_pos[j]
                r = r @ axis_angle_to_matrix(jnt_axis[j], value)
                p = anchor - r @ jnt_pos[j]
            else:  # slide (robot_from_mjmodel admits no other joint type)
                p = p + r @ (jnt_axis[j] * value)
        rots.append(r)
        poss.append(p)
    return jnp.stack(rots), jnp.stack(poss)


def _poses(robot: Robot, q: jax.Array) -> tuple[jax.Array, jax.Array]:
    return body_poses(robot, robot.qpos_from_q(q))


def tcp_poses(robot: Robot, q: jax.Array) -> tuple[jax.Array, jax.Array]:
    """TCP frames of every arm for a planning configuration `q` `(dof,)`.

    Returns `Rs_world_tcp` `(num_arms, 3, 3)` and `ps_world_tcp` `(num_arms, 3)`.
    """
    rots, poss = _poses(robot, q)
    return _sites(robot, rots, poss, [arm.tcp_site for arm in robot.arms])


def _sites(robot: Robot, rots: jax.Array, poss: jax.Array, sites: list[int]):
    m = robot.mjx_model
    dtype = rots.dtype
    bodies = jnp.asarray([int(m.site_bodyid[s]) for s in sites])
    site_pos = jnp.asarray(m.site_pos, dtype)[jnp.asarray(sites)]
    site_rot = quat_to_matrix(jnp.asarray(m.site_quat, dtype)[jnp.asarray(sites)])
    r_body, p_body = rots[bodies], poss[bodies]
    return r_body @ site_rot, p_body + jnp.einsum("sij,sj->si", r_body, site_pos)


def sphere_centers(robot: Robot, q: jax.Array) -> jax.Array:
    """World centres `(S, 3)` of the robot's collision spheres for a configuration `q` `(dof,)`."""
    rots, poss = _poses(robot, q)
    return sphere_centers_from_poses(robot, rots, poss)


def sphere_centers_from_poses(robot: Robot, rots: jax.Array, poss: jax.Array) -> jax.Array:
    body = jnp.asarray(robot.sphere_body)
    return poss[body] + jnp.einsum("sij,sj->si", rots[body], robot.sphere_local.astype(rots.dtype))


def tcp_and_spheres(robot: Robot, q: jax.Array) -> tuple[jax.Array, jax.Array, jax.Array]:
    """TCP rotations `(A, 3, 3)`, TCP positions `(A, 3)` and sphere centres `(S, 3)` from one FK pass."""
    rots, poss = _poses(robot, q)
    r_tcp, p_tcp = _sites(robot, rots, poss, [arm.tcp_site for arm in robot.arms])
    return r_tcp, p_tcp, sphere_centers_from_poses(robot, rots, poss)
