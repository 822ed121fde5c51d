"""The motion level's Gauss-Newton terms from the collision rows in contact only.

A step has hundreds of collision residuals (`ur5_pick_place`: 858), and within a 1 cm margin almost all of them
are zero, with zero Jacobian rows. jacfwd still pushes every joint's tangent through all of them: on a CPU that is
most of a motion round. Here one forward pass gives the step's moving sphere centres with their Jacobians and
every residual; the residuals above zero are gathered into `rows` slots, and only their Jacobian rows are formed,
by the chain rule through the two centres of each pair. This equals the Jacobian of every row exactly while no step
has more than `rows` residuals above zero; where one has, the round falls back to the full jacfwd (`lax.cond`).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from ..objectives import penetration_residual, sphere_clearance
from . import terms
from .layout import Layout, ProblemArrays


def pair_table(robot, layout: Layout, arrays: ProblemArrays) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For every collision residual of `terms.step_residuals`, in its order: the indices of its two centres among
    `[robot spheres (S), block spheres (B * kb), obstacles (O), the table (1)]`, and whether the second is the table.

    It follows `terms.clearances_at` group by group (tests/test_planner.py checks the two agree).
    """
    s = robot.num_spheres
    num_blocks, kb = arrays.block_sphere_radius.shape
    o = arrays.obstacles.shape[0]
    block0, obstacle0, table = s, s + num_blocks * kb, s + num_blocks * kb + o
    s_obs, s_tab, s_rb, b_rb, first, second = terms._group_index(layout)
    block = block0 + np.arange(num_blocks * kb).reshape(num_blocks, kb)
    obstacle = obstacle0 + np.arange(o)
    self_pairs = np.asarray(robot.self_pairs)
    groups = [
        np.broadcast_arrays(s_obs[:, None], obstacle[None]),
        np.broadcast_arrays(s_tab, table),
        np.broadcast_arrays(s_rb[:, None], block[b_rb]),
        np.broadcast_arrays(block[:, :, None], obstacle[None, None]),
        np.broadcast_arrays(block, table),
        np.broadcast_arrays(block[first][:, :, None], block[second][:, None]),
        (self_pairs[:, 0], self_pairs[:, 1]),
    ]
    a = np.concatenate([g[0].ravel() for g in groups]).astype(np.int32)
    b = np.concatenate([g[1].ravel() for g in groups]).astype(np.int32)
    return a, b, b == table


def collision_rows(robot, layout: Layout, arrays: ProblemArrays) -> int:
    """The number of collision residuals a step has."""
    return len(pair_table(robot, layout, arrays)[0])


def contact_gauss_newton(robot, layout: Layout, q, x_top, params, rows: int) -> tuple[jax.Array, ...]:
    """Gauss-Newton blocks `2 J^T J` `(T, dof, dof)` and gradient `2 J^T r` `(T, dof)` of every step's limit and
    collision residuals (`PlannerLevels.motion_step_residuals`), with the collision rows of each step's residuals
    above zero, gathered into `rows` slots; and whether some step has more above zero (then these are not exact)."""
    arrays, w = params
    grasps, h_rot, h_pos = terms.split_top(layout, arrays, x_top)
    a, b, on_table = (jnp.asarray(v) for v in pair_table(robot, layout, arrays))
    dtype = q.dtype
    obstacles = arrays.obstacles.astype(dtype)
    radius = jnp.concatenate(
        [
            robot.sphere_radius.astype(dtype),
            arrays.block_sphere_radius.astype(dtype).ravel(),
            obstacles[:, 3],
            jnp.zeros(1, dtype),
        ]
    )
    table = arrays.table_height.astype(dtype)

    def row_residual(p_a, p_b, r_a, r_b, plane):
        clearance = jnp.where(plane, p_a[2] - r_a - table, sphere_clearance(p_a, r_a, p_b, r_b))
        return jnp.sqrt(w.collision) * penetration_residual(clearance, w.collision_margin, w.collision_smoothing)

    def step(q_i, t):
        points = lambda q_: terms.step_points(robot, arrays, q_, t, grasps, h_rot, h_pos)  # noqa: E731
        (j_robot, j_blocks), (centres, block_centres) = jax.jacfwd(lambda q_: (points(q_), points(q_)), has_aux=True)(
            q_i
        )
        residuals = terms.step_residuals_at(robot, layout, arrays, centres, block_centres, t, w)
        in_contact = residuals > 0
        # The rows above zero, in order, gathered into `rows` slots (a cumulative count and a scatter: XLA:CPU's
        # top_k took 5 ms here, more than jacfwd through every row).
        slot = jnp.where(in_contact, jnp.cumsum(in_contact) - 1, rows)
        index = jnp.zeros(rows, jnp.int32).at[slot].set(jnp.arange(residuals.shape[0], dtype=jnp.int32), mode="drop")
        count = jnp.sum(in_contact)
        contact = jnp.where(jnp.arange(rows) < count, residuals[index], 0.0)
        fixed = jnp.concatenate([obstacles[:, :3], jnp.zeros((1, 3), dtype)])
        p = jnp.concatenate([centres, block_centres.reshape(-1, 3), fixed])
        jac = jnp.concatenate([j_robot, j_blocks.reshape(-1, 3, q_i.shape[0])])
        jac = jnp.concatenate([jac, jnp.zeros((fixed.shape[0], *jac.shape[1:]), dtype)])
        i_a, i_b = a[index], b[index]
        g_a, g_b = jax.vmap(jax.grad(row_residual, argnums=(0, 1)))(
            p[i_a], p[i_b], radius[i_a], radius[i_b], on_table[index]
        )
        rows_j = jnp.einsum("ki,kij->kj", g_a, jac[i_a]) + jnp.einsum("ki,kij->kj", g_b, jac[i_b])
        rows_j = jnp.where((contact > 0)[:, None], rows_j, 0.0)
        limit_r, limit_j = _limit_rows(arrays, w, q_i)
        blocks = 2 * (limit_j.T @ limit_j + rows_j.T @ rows_j)
        gradient = 2 * (limit_j.T @ limit_r + rows_j.T @ contact)
        return blocks, gradient, count

    blocks, gradient, in_contact = jax.vmap(step)(q, jnp.arange(q.shape[0]))
    return blocks, gradient, jnp.any(in_contact > rows)


def _limit_rows(arrays, w, q_i):
    limit = lambda q_: jnp.sqrt(w.limits) * terms.limit_residuals(arrays, q_, w)  # noqa: E731
    return limit(q_i), jax.jacfwd(limit)(q_i)
