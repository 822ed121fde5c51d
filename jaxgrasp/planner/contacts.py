"""The motion level's Gauss-Newton terms from the collision rows in contact only.

A step has hundreds of collision residuals (`ur5_pick_place`: 858), and within a 1 cm margin almost all of them
are zero, with zero Jacobian rows. jacfwd still pushes every joint's tangent through all of them: on a CPU that is
most of a motion round. Here one forward pass gives each step's moving sphere centres with their Jacobians and
every residual; the residuals above zero are gathered, `rows` at a time, and only their Jacobian rows are formed, by
the chain rule through the two centres of each pair. A loop takes as many chunks of `rows` as the step with the most
contacts needs (none where nothing is in contact), so the result equals the Jacobian of every row for any number of
contacts, with no branch: under `vmap` too, where a `lax.cond` would run both branches.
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

    It follows `terms.clearances_at` group by group (tests/test_dual_arm.py checks the rows it gives).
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


def contact_gauss_newton(robot, layout: Layout, q, x_top, params, rows: int) -> tuple[jax.Array, jax.Array]:
    """Gauss-Newton blocks `2 J^T J` `(T, dof, dof)` and gradient `2 J^T r` `(T, dof)` of every step's limit and
    collision residuals (`PlannerLevels.motion_step_residuals`), the collision rows formed for the residuals above
    zero only, `rows` of them per step at a time."""
    arrays, w = params
    grasps, h_rot, h_pos = terms.split_top(layout, arrays, x_top)
    a, b, on_table = (jnp.asarray(v) for v in pair_table(robot, layout, arrays))
    dtype, dof = q.dtype, q.shape[1]
    obstacles = arrays.obstacles.astype(dtype)
    fixed = jnp.concatenate([obstacles[:, :3], jnp.zeros((1, 3), dtype)])  # obstacles and the table: no Jacobian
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

    def step_points(q_i, t):
        """Every centre `(N, 3)` with its Jacobian `(N, 3, dof)`, and the step's residuals `(R,)`."""

        def with_value(q_):
            points = terms.step_points(robot, arrays, q_, t, grasps, h_rot, h_pos)
            return points, points

        (j_robot, j_blocks), (centres, block_centres) = jax.jacfwd(with_value, has_aux=True)(q_i)
        residuals = terms.step_residuals_at(robot, layout, arrays, centres, block_centres, t, w)
        p = jnp.concatenate([centres, block_centres.reshape(-1, 3), fixed])
        jac = jnp.concatenate([j_robot, j_blocks.reshape(-1, 3, dof), jnp.zeros((fixed.shape[0], 3, dof), dtype)])
        return p, jac, residuals

    def step_rows(p, jac, index):
        """The Jacobian rows `(rows, dof)` of the residuals `index`, from their two centres."""
        i_a, i_b = a[index], b[index]
        g_a, g_b = jax.vmap(jax.grad(row_residual, argnums=(0, 1)))(
            p[i_a], p[i_b], radius[i_a], radius[i_b], on_table[index]
        )
        return jnp.einsum("ki,kij->kj", g_a, jac[i_a]) + jnp.einsum("ki,kij->kj", g_b, jac[i_b])

    p, jac, residuals = jax.vmap(step_points)(q, jnp.arange(q.shape[0]))
    in_contact = residuals > 0
    rank = jnp.cumsum(in_contact, axis=1) - 1  # a residual's place among its step's contacts
    count = jnp.sum(in_contact, axis=1)
    residual_ids = jnp.arange(residuals.shape[1], dtype=jnp.int32)

    def chunk(c, acc):
        # Contacts c * rows to (c + 1) * rows - 1 of each step into the slots (a scatter: XLA:CPU's top_k took 5 ms).
        slot = jnp.where(in_contact & (rank >= c * rows), rank - c * rows, rows)
        index = jax.vmap(lambda s: jnp.zeros(rows, jnp.int32).at[s].set(residual_ids, mode="drop"))(slot)
        filled = c * rows + jnp.arange(rows) < count[:, None]
        r = jnp.where(filled, jnp.take_along_axis(residuals, index, axis=1), 0.0)
        j = jnp.where(filled[..., None], jax.vmap(step_rows)(p, jac, index), 0.0)
        blocks, gradient = acc
        return blocks + 2 * jnp.einsum("tki,tkj->tij", j, j), gradient + 2 * jnp.einsum("tki,tk->ti", j, r)

    limit_r, limit_j = jax.vmap(lambda q_i: _limit_rows(arrays, w, q_i))(q)
    start = 2 * jnp.einsum("tki,tkj->tij", limit_j, limit_j), 2 * jnp.einsum("tki,tk->ti", limit_j, limit_r)
    return jax.lax.fori_loop(0, (jnp.max(count) + rows - 1) // rows, chunk, start)


def _limit_rows(arrays, w, q_i):
    limit = lambda q_: jnp.sqrt(w.limits) * terms.limit_residuals(arrays, q_, w)  # noqa: E731
    return limit(q_i), jax.jacfwd(limit)(q_i)
