"""Sequential baseline: grasp, then IK, then motion, each solved once with nothing passed back up.

What most pick-and-place pipelines do: the grasp is chosen first (the block centre), the keyframes are
solved for it (the pose level alone, from home), then the trajectory for those keyframes (the motion level
alone, from straight lines between them). The planner's own level objectives are solved, so the result is
judged by the same costs, IK residuals and clearances, and its objective is the top-level objective there.
"""

from __future__ import annotations

import functools
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from ..multilevel import History, MultilevelProblem, Status
from ..planner import PlanningProblem, PlanOptions, PlanResult
from ..planner.aot import compiled
from ..planner.layout import ProblemArrays
from ..planner.levels import PlannerLevels, tolerances
from ..planner.options import Weights
from ..planner.solve import SolveOutput, diagnostics, home_pose, initial_motion
from ..scene import Scene
from .inputs import top_variables


def sequential(scene: Scene | str | Path, options: PlanOptions | None = None, x_top=None) -> PlanResult:
    """Grasp at `x_top` (default: block centres), then the pose level alone, then the motion level alone.

    Args:
        scene: a `Scene` or the path of a scene file.
        options: planner options (None: the scene's `[solver]` table).
        x_top: `(num_top,)` grasps (x, y, theta each) then handover pose offsets (6 each).

    Returns:
        A `PlanResult` with one history entry (the top-level objective at the result; `inner_iterations`
        counts the Newton steps of both solves) and `solver_status` from the pose solve, or from the motion
        solve if the pose solve converged.
    """
    problem = PlanningProblem(scene, options)
    x = top_variables(problem, x_top)
    static, args = (problem.levels, problem.static_options), (problem.arrays, problem.weights, x)
    executable, compile_s = compiled(sequential_core, static, args)
    t0 = time.perf_counter()
    out = jax.tree.map(lambda a: np.asarray(a)[None], executable(*args))  # a batch of one, as `solve` has
    return problem._result(out, time.perf_counter() - t0, compile_s)


@functools.partial(jax.jit, static_argnums=(0, 1))
def sequential_core(
    levels: PlannerLevels, options: PlanOptions, arrays: ProblemArrays, weights: Weights, x_top: jax.Array
) -> SolveOutput:
    """The pose level solved alone for `x_top`, then the motion level alone for those keyframes (pure)."""
    params = (arrays, weights)
    stack = levels.problem(options)
    pose_alone = MultilevelProblem((stack.levels[1],))  # the pose level as a one-level problem
    x_pose, _, pose = pose_alone.solve_level(
        0, home_pose(levels.layout, arrays), (), (x_top,), params, (weights.tol_pose,)
    )
    x_motion, _, motion = stack.solve_level(
        0, initial_motion(levels.layout, arrays, x_pose), (), (x_pose, x_top), params, tolerances(weights)
    )
    d = diagnostics(levels, arrays, weights, x_top, x_pose, x_motion)
    objective = levels.grasp_objective(x_top, (x_motion, x_pose), (), params)
    dtype = objective.dtype
    return SolveOutput(
        x_top=x_top,
        x_pose=x_pose,
        trajectory=d.trajectory,
        objective=objective,
        status=jnp.where(pose.status != Status.CONVERGED, pose.status, motion.status),
        iterations=jnp.int32(0),
        grad_norm=jnp.asarray(jnp.nan, dtype),  # the grasp level is not solved
        lower_ok=motion.status == Status.CONVERGED,
        history=History(
            objective[None],
            jnp.full(1, jnp.nan, dtype),
            jnp.zeros(1, dtype),
            (pose.iterations + motion.iterations)[None],
        ),
        costs=d.costs,
        ik_position_error=d.ik_position_error,
        ik_angle_error=d.ik_angle_error,
        clearance=d.clearance,
    )
