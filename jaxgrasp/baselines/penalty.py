"""Penalty-method baseline (paper sec. VI-A): the trilevel problem as one unconstrained problem.

The lower levels are replaced by their first-order optimality conditions, squared and added to the top
objective; all variables z = (x_top, x_pose, the free entries of x_motion) are optimised at once:

    F(z) = O_grasp(z) + mu (||dO_pose/dx_pose||^2 + ||dO_motion/dx_motion||^2).

Newton's method on F with the Gauss-Newton approximation of the penalty's Hessian, 2 mu J^T J (J: the
Jacobian of the lower gradients in z, i.e. rows of the lower levels' Hessians), plus the exact Hessian of
O_grasp; eigenvalues are taken in magnitude and floored as in the planner's dense levels, and an Armijo
line search (`multilevel.newton`) keeps F decreasing. The objective and the penalty are recorded per
iteration, the comparison of the paper's inset.
"""

from __future__ import annotations

import dataclasses
import functools
import numbers
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from ..errors import JaxgraspError
from ..multilevel import DenseHessian, History, NewtonOptions
from ..multilevel.newton import LowerReport, newton_minimize
from ..multilevel.strategies import clip_eigenvalues
from ..planner import PlanningProblem, PlanOptions, PlanResult
from ..planner.aot import compiled, full_precision
from ..planner.inputs import checked_array
from ..planner.layout import Layout, ProblemArrays
from ..planner.levels import PlannerLevels
from ..planner.options import MAX_ITERATIONS, Weights
from ..planner.solve import SolveOutput, diagnostics, home_pose, lower_warm_start
from ..scene import Scene
from .inputs import top_variables


@dataclasses.dataclass(frozen=True)
class _Split:
    """Where each variable lives in z (static): sizes of x_top and x_pose, the trajectory's shape."""

    num_top: int
    pose_size: int
    motion_shape: tuple[int, int]


def penalty_method(
    scene: Scene | str | Path,
    options: PlanOptions | None = None,
    penalty_weight: float = 1e-3,
    max_iterations: int | None = None,
    x_top0=None,
) -> PlanResult:
    """Minimise O_grasp + mu (squared lower-level gradients) over all variables at once.

    It starts where the planner starts: `x_top0` (default: the scene's grasp guess), the keyframes solved
    for it (the pose level from home) and straight lines between them, so both methods share iteration 0.
    It stops when ||dF/dz|| <= `tol_grasp`, when a full step gains (or would gain) less than `objective_rtol`
    (relative; `multilevel.newton.stops`), or after `max_iterations` (default `options.max_iterations`;
    static). The default mu = 1e-3 gave
    feasible plans near the planner's on the UR5 blocked-centre scene at n = 12 and 32; 1e-2 and above made
    F stiffer (infeasible after 60 iterations at n = 32), 1e-4 left the lower levels further from stationary.

    Args:
        scene: a `Scene` or the path of a scene file.
        options: planner options (None: the scene's `[solver]` table): weights, `tol_grasp`, `objective_rtol`.
        penalty_weight: mu > 0 (traced: changing it does not recompile).
        max_iterations: Newton iterations at most.
        x_top0: `(num_top,)` initial grasps (x, y, theta each) then handover pose offsets (6 each).

    Returns:
        A `PlanResult` whose history holds, per iteration, `objective` (O_grasp) and `penalty` (their sum is
        what is minimised), `grad_norm` (of F) and `step_size`.
    """
    problem = PlanningProblem(scene, options)
    number = isinstance(penalty_weight, numbers.Real) and not isinstance(penalty_weight, bool)
    if not (number and np.isfinite(penalty_weight) and penalty_weight > 0):
        raise JaxgraspError(f"penalty_weight = {penalty_weight!r}: expected a finite number > 0")
    cap = problem.options.max_iterations if max_iterations is None else max_iterations
    if isinstance(cap, bool) or not isinstance(cap, numbers.Integral) or not 1 <= cap <= MAX_ITERATIONS:
        raise JaxgraspError(f"max_iterations = {cap!r}: expected an integer from 1 to {MAX_ITERATIONS}")
    cap = int(cap)
    x_top = problem.x_top_init if x_top0 is None else top_variables(problem, x_top0)
    static = (problem.levels, dataclasses.replace(problem.static_options, max_iterations=cap))
    args = (problem.arrays, problem.weights, jnp.asarray(penalty_weight, x_top.dtype), x_top, _free_entries(problem))
    executable, compile_s = compiled(_penalty_core, static, args)
    t0 = time.perf_counter()
    out, penalty = jax.block_until_ready(executable(*args))
    out = jax.tree.map(lambda a: np.asarray(a)[None], out)  # a batch of one, as `PlanningProblem.solve` has
    result = problem._result(out, time.perf_counter() - t0, compile_s)
    result.history["penalty"] = np.asarray(penalty)[: result.iterations + 1]
    return result


def penalty_terms(
    problem: PlanningProblem, x_top, x_pose, trajectory, penalty_weight: float = 1e-3
) -> tuple[float, float]:
    """(O_grasp, mu * squared lower-level gradients) at a point, e.g. a planner result's.

    Args:
        x_top: `(num_top,)`; x_pose: `(pose_size,)`; trajectory: `(n + 1, dof)` (its keyframe entries are
            not motion variables: x_pose holds them).
    """
    layout = problem.layout
    free = _free_entries(problem)
    parts = [
        checked_array("x_top", x_top, (layout.num_top,)),
        checked_array("x_pose", x_pose, (layout.pose_size,)),
        checked_array("trajectory", trajectory, (layout.num_steps + 1, layout.dof)).ravel()[free],
    ]
    z = jnp.asarray(np.concatenate(parts), problem.arrays.q_home.dtype)
    mu = jnp.asarray(penalty_weight, z.dtype)
    top, penalty = _terms_jit(problem.levels, _split(layout), problem.arrays, problem.weights, mu, free, z)
    return float(top), float(penalty)


def _split(layout: Layout) -> _Split:
    return _Split(layout.num_top, layout.pose_size, (layout.num_steps + 1, layout.dof))


def _free_entries(problem: PlanningProblem) -> jax.Array:
    """Flat indices of the trajectory entries that are motion variables (the others are keyframe values)."""
    return jnp.asarray(np.flatnonzero(~np.asarray(problem.arrays.pinned)))


def _unpack(split: _Split, free: jax.Array, z: jax.Array):
    x_top, x_pose = z[: split.num_top], z[split.num_top : split.num_top + split.pose_size]
    # Keyframe entries of x_motion are placeholders that the keyframes replace: zeros.
    x_motion = jnp.zeros(np.prod(split.motion_shape), z.dtype).at[free].set(z[split.num_top + split.pose_size :])
    return x_top, x_pose, x_motion.reshape(split.motion_shape)


def _lower_gradients(levels: PlannerLevels, split: _Split, params, free, z) -> jax.Array:
    """dO_pose/dx_pose and dO_motion/d(free x_motion), stacked `(pose_size + free,)`."""
    x_top, x_pose, x_motion = _unpack(split, free, z)
    g_pose = jax.grad(levels.pose_objective)(x_pose, (), (x_top,), params)
    g_motion = jax.grad(levels.motion_objective)(x_motion, (), (x_pose, x_top), params)
    return jnp.concatenate([g_pose, g_motion.ravel()[free]])


def _terms(levels: PlannerLevels, split: _Split, arrays, weights, mu, free, z):
    params = (arrays, weights)
    x_top, x_pose, x_motion = _unpack(split, free, z)
    top = levels.grasp_objective(x_top, (x_motion, x_pose), (), params)
    return top, mu * jnp.sum(_lower_gradients(levels, split, params, free, z) ** 2)


_terms_jit = jax.jit(full_precision(_terms), static_argnums=(0, 1))


@functools.partial(jax.jit, static_argnums=(0, 1))
def _penalty_core(
    levels: PlannerLevels,
    options: PlanOptions,
    arrays: ProblemArrays,
    weights: Weights,
    mu: jax.Array,
    x_top0: jax.Array,
    free: jax.Array,
) -> tuple[SolveOutput, jax.Array]:
    """Newton on F from the planner's start; returns the solution and the penalty per iteration `(max + 1,)`."""
    layout = levels.layout
    params = (arrays, weights)
    split = _split(layout)
    x_motion0, x_pose0 = lower_warm_start(levels, options, arrays, weights, x_top0, home_pose(layout, arrays))
    z0 = jnp.concatenate([x_top0, x_pose0, x_motion0.ravel()[free]])
    size = options.max_iterations + 1
    eig = DenseHessian()
    ok = LowerReport(jnp.bool_(True), jnp.int32(0))

    def value(z, record):
        # `record` rides along as the loop's warm-start slot: each accepted iterate writes its (O_grasp, penalty)
        # at the next index, so the split of F is kept per iteration without a second pass.
        top, penalty = _terms(levels, split, arrays, weights, mu, free, z)
        count, rows = record
        return top + penalty, (count + 1, rows.at[count].set(jnp.stack([top, penalty]))), ok

    def system(z, record):
        top = lambda v: _terms(levels, split, arrays, weights, mu, free, v)[0]  # noqa: E731
        r = jnp.sqrt(mu) * _lower_gradients(levels, split, params, free, z)
        jac = jnp.sqrt(mu) * jax.jacfwd(lambda v: _lower_gradients(levels, split, params, free, v))(z)
        g = jax.grad(top)(z) + 2 * jac.T @ r
        lam, vec = clip_eigenvalues(jax.hessian(top)(z) + 2 * jac.T @ jac, eig.eig_rel, eig.eig_abs)
        return g, -(vec @ ((vec.T @ g) / lam))

    record0 = (jnp.int32(0), jnp.full((size, 2), jnp.nan, z0.dtype))
    z, (_, rows), stats = newton_minimize(
        value,
        system,
        z0,
        record0,
        weights.tol_grasp,
        NewtonOptions(max_steps=options.max_iterations, objective_rtol=options.objective_rtol),
    )
    # A last step whose line search failed counts as an iteration but wrote no record: z is the previous one.
    last = jnp.stack(_terms(levels, split, arrays, weights, mu, free, z))
    rows = rows.at[stats.iterations].set(last)
    x_top, x_pose, x_motion = _unpack(split, free, z)
    d = diagnostics(levels, arrays, weights, x_top, x_pose, x_motion)
    h = stats.history
    out = SolveOutput(
        x_top=x_top,
        x_pose=x_pose,
        trajectory=d.trajectory,
        objective=last[0],
        status=stats.status,
        iterations=stats.iterations,
        grad_norm=stats.grad_norm,
        lower_ok=stats.lower_ok,
        history=History(rows[:, 0], h.grad_norm, h.step_size, h.lower_iterations),
        costs=d.costs,
        ik_position_error=d.ik_position_error,
        ik_angle_error=d.ik_angle_error,
        clearance=d.clearance,
    )
    return out, rows[:, 1]
