"""The motion level's Newton terms (Gauss-Newton or exact blocks), its gradient and the top level's Newton matrix
from the collision rows in contact only.

A step has hundreds of collision residuals (`ur5_pick_place`: 858), and within a 1 cm margin almost all of them
are zero, with zero Jacobian rows and zero curvature. jacfwd (and the exact blocks' forward over reverse) still push
every joint's tangent through all of them: on a CPU that is most of a motion round. Here one forward pass gives each
step's moving sphere centres with their Jacobians and every residual; the residuals above zero are gathered, `rows`
at a time, and only their Jacobian rows (and curvature) are formed, by the chain rule through the two centres of
each pair. A loop takes as many chunks of `rows` as the step with the most contacts needs (none where nothing is in
contact), so the result equals that through every row for any number of contacts, with no branch: under `vmap`
too, where a `lax.cond` would run both branches.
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
    self_pairs = robot.self_pair_index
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


def contact_gradient(robot, layout: Layout, q, x_top, params, rows: int) -> jax.Array:
    """Every step's gradient `(T, dof)` of its limit and collision terms, `2 J^T r` from the residuals above zero
    only (`contact_newton_terms` without the blocks).

    Its forward derivative, which the motion level's sensitivities take in the uppers, is exact too: a residual at
    zero has a zero derivative. It pushes its tangents through the contacts' gathers, where reverse mode through
    every pair runs the transposes of every pair's gathers (scatter-adds: a quarter of the device time of 1024 GPU
    starts; on the YuMi pyramid the sensitivities take half the time on a CPU; benchmarks/RESULTS.md, session 38).
    """
    return _contact_terms(robot, layout, q, x_top, params, rows, exact=False, blocks=False)[1]


def contact_newton_terms(
    robot, layout: Layout, q, x_top, params, rows: int, exact: bool = False
) -> tuple[jax.Array, jax.Array]:
    """Every step's block `(T, dof, dof)` and gradient `(T, dof)` of its limit and collision terms (the sum of
    squares of `PlannerLevels.motion_step_residuals`), the collision rows formed for the residuals above zero only,
    `rows` of them per step at a time.

    The block is Gauss-Newton's `2 J^T J`, or with `exact` the true Hessian `2 J^T J + 2 sum_i r_i d^2 r_i`: each
    contact's curvature through its pair's two centres, `Jc^T (d^2 r_i / dc^2) Jc`, plus the centres' own curvature
    in q, which is one Hessian per step of `sum_n lambda_n . c_n(q)` with `lambda_n = sum_i r_i dr_i/dc_n` (only the
    pairs in contact weigh it, so it needs no pass through the others).
    """
    return _contact_terms(robot, layout, q, x_top, params, rows, exact, blocks=True)


def contact_top_terms(robot, layout: Layout, q, dq, x_top, params, rows: int) -> tuple[jax.Array, jax.Array]:
    """The collision terms' gradient `(k,)` and exact Hessian `(k, k)` in the top-level variables along the lower
    solutions' linearised map: in v at 0 of sum_t sum_i r_i(q_t + dq_t v, x_top + v)^2, with `dq` `(T, dof, k)` the
    trajectory's sensitivities to x_top, from the residuals above zero only.

    The top level's Newton matrix is this Hessian plus that of its terms without pairs; through every pair it was
    `jax.hessian`, reverse mode through each pair's gathers inside forward mode (benchmarks/RESULTS.md, session 39).
    """
    arrays, _ = params

    def points(v, t):
        return _moving_centres(robot, layout, arrays, q[t] + dq[t] @ v, t, x_top + v)

    v = jnp.zeros((q.shape[0], x_top.shape[0]), q.dtype)
    blocks, gradient = _collision_terms(robot, layout, params, points, v, rows, exact=True, blocks=True)
    return jnp.sum(gradient, axis=0), jnp.sum(blocks, axis=0)


def _contact_terms(robot, layout: Layout, q, x_top, params, rows: int, exact: bool, blocks: bool):
    """`(blocks, gradient)` of `contact_newton_terms`, the blocks None unless `blocks` (static)."""
    arrays, w = params
    points = lambda q_i, t: _moving_centres(robot, layout, arrays, q_i, t, x_top)  # noqa: E731
    collision_blocks, gradient = _collision_terms(robot, layout, params, points, q, rows, exact, blocks)
    limit_r, limit_j = jax.vmap(lambda q_i: _limit_rows(arrays, w, q_i))(q)
    gradient = gradient + 2 * jnp.einsum("tki,tk->ti", limit_j, limit_r)
    if not blocks:
        return None, gradient
    if exact:
        limit_sum = lambda q_i: jnp.sum(jnp.square(terms.weighted_limit_residuals(arrays, q_i, w)))  # noqa: E731
        limit_blocks = jax.vmap(jax.hessian(limit_sum))(q)
    else:
        limit_blocks = 2 * jnp.einsum("tki,tkj->tij", limit_j, limit_j)
    return collision_blocks + limit_blocks, gradient


def _moving_centres(robot, layout: Layout, arrays: ProblemArrays, q_i, t, x_top) -> jax.Array:
    """Step `t`'s moving sphere centres `(S + B * kb, 3)`: the robot's at `q_i`, then the blocks' (carried ones in
    the grasps of `x_top`)."""
    grasps, h_rot, h_pos = terms.split_top(layout, arrays, x_top)
    centres, block_centres = terms.step_points(robot, arrays, q_i, t, grasps, h_rot, h_pos)
    return jnp.concatenate([centres, block_centres.reshape(-1, 3)])


def _collision_terms(robot, layout: Layout, params, points, v, rows: int, exact: bool, blocks: bool):
    """Every step's collision gradient `(T, m)` and, with `blocks` (static), Hessian block `(T, m, m)` (exact ones
    with `exact`, else Gauss-Newton's) in its variables `v[t]` `(m,)`, of which `points(v[t], t)` gives the moving
    centres `(S + B * kb, 3)` (the robot's, then the blocks'), formed for the residuals above zero only."""
    arrays, w = params
    a, b, on_table = (jnp.asarray(t) for t in pair_table(robot, layout, arrays))
    dtype, (T, m) = v.dtype, v.shape
    steps = jnp.arange(T)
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

    def row_residual(pair, r_a, r_b, plane):
        """One residual from its two centres `pair = (c_a, c_b)` `(6,)`."""
        p_a, p_b = pair[:3], pair[3:]
        clearance = jnp.where(plane, p_a[2] - r_a - table, sphere_clearance(p_a, r_a, p_b, r_b))
        return jnp.sqrt(w.collision) * penetration_residual(clearance, w.collision_margin, w.collision_smoothing)

    moving = robot.num_spheres + arrays.block_sphere_radius.size

    def step_points(v_i, t):
        """Every centre `(N, 3)` with its Jacobian `(N, 3, m)`, and the step's residuals `(R,)`."""
        with_value = lambda v_: (points(v_, t),) * 2  # noqa: E731
        jac, p = jax.jacfwd(with_value, has_aux=True)(v_i)
        centres, block_centres = p[: robot.num_spheres], p[robot.num_spheres :]
        block_centres = block_centres.reshape(arrays.block_sphere_radius.shape + (3,))
        residuals = terms.step_residuals_at(robot, layout, arrays, centres, block_centres, t, w)
        p = jnp.concatenate([p, fixed])
        return p, jnp.concatenate([jac, jnp.zeros((fixed.shape[0], 3, m), dtype)]), residuals

    def step_rows(p, jac, index, r, filled):
        """The residuals `index`' Jacobian rows `(rows, m)`, their curvature through their centres (`exact`) and
        their weights `r_i dr_i/dc` on the centres `(N, 3)`, from their two centres; zero where not `filled`."""
        i_a, i_b = a[index], b[index]
        pair = jnp.concatenate([p[i_a], p[i_b]], axis=1)
        j_pair = jnp.concatenate([jac[i_a], jac[i_b]], axis=1)  # (rows, 6, m)
        args = (pair, radius[i_a], radius[i_b], on_table[index])
        if exact:  # the gradient as the primal of its own Jacobian: one pass for both
            gradient_twice = lambda *row: (jax.grad(row_residual)(*row),) * 2  # noqa: E731
            h, g = jax.vmap(jax.jacfwd(gradient_twice, has_aux=True))(*args)
        else:
            g = jax.vmap(jax.grad(row_residual))(*args)
        j = jnp.where(filled[:, None], jnp.einsum("ki,kij->kj", g, j_pair), 0.0)
        if not exact:
            return j, None, None
        curvature = jnp.einsum("k,kai,kab,kbj->ij", r, j_pair, h, j_pair)
        lam = jnp.zeros_like(p).at[i_a].add(r[:, None] * g[:, :3]).at[i_b].add(r[:, None] * g[:, 3:])
        return j, curvature, lam

    p, jac, residuals = jax.vmap(step_points)(v, steps)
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
        j, curvature, lam = jax.vmap(step_rows)(p, jac, index, r, filled)
        gradient = acc[1] + 2 * jnp.einsum("tki,tk->ti", j, r)
        if not blocks:
            return acc[0], gradient
        gauss_newton = acc[0] + 2 * jnp.einsum("tki,tkj->tij", j, j)
        if not exact:
            return gauss_newton, gradient
        return gauss_newton + 2 * curvature, gradient, acc[2] + lam  # the centres' weights, for their curvature in v

    zero_blocks = jnp.zeros((T, m, m), dtype) if blocks else None
    start = (zero_blocks, jnp.zeros((T, m), dtype)) + ((jnp.zeros_like(p),) if exact else ())
    out = jax.lax.fori_loop(0, (jnp.max(count) + rows - 1) // rows, chunk, start)
    if not exact:
        return out
    collision_blocks, gradient, lam = out
    weighed = lambda v_i, t, lam_i: jnp.vdot(lam_i[:moving], points(v_i, t))  # noqa: E731
    return collision_blocks + 2 * jax.vmap(jax.hessian(weighed))(v, steps, lam), gradient


def _limit_rows(arrays, w, q_i):
    """One step's weighted limit residuals and their Jacobian."""
    residuals = lambda q_: terms.weighted_limit_residuals(arrays, q_, w)  # noqa: E731
    return residuals(q_i), jax.jacfwd(residuals)(q_i)
