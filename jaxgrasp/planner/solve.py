"""One jitted solve: (problem arrays, weights, initial grasp guess) -> solution and diagnostics."""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..multilevel import History, NewtonOptions, Solution, newton, solve_flat
from ..objectives import rotation_angle
from ..robots.kinematics import tcp_and_spheres
from . import terms
from .layout import Layout, ProblemArrays
from .levels import PlannerLevels, tolerances
from .options import PlanOptions, Weights
from .starts import vmap_starts


class SolveOutput(NamedTuple):
    """Everything one solve returns (arrays; a leading axis per start under vmap)."""

    x_top: jax.Array
    x_pose: jax.Array
    trajectory: jax.Array  # (n + 1, dof)
    objective: jax.Array
    status: jax.Array  # multilevel.Status of the top level
    iterations: jax.Array
    grad_norm: jax.Array
    lower_ok: jax.Array
    history: History
    costs: dict[str, jax.Array]
    ik_position_error: jax.Array  # (Kf,) m
    ik_angle_error: jax.Array  # (Kf,) rad
    clearance: jax.Array  # (n + 1,) smallest active clearance per step, m


def interpolation_matrices(layout: Layout) -> list[np.ndarray]:
    """Per arm, M `(n + 1, K_arm)` so that M @ X_arm linearly interpolates the arm's keyframes in time."""
    T = layout.num_steps + 1
    out = []
    for a in range(len(layout.arm_joints)):
        kfs = layout.keyframes_of_arm(a)
        steps = np.array([layout.keyframes[k].step for k in kfs])
        m = np.zeros((T, len(kfs)))
        for i in range(T):
            if len(kfs) == 0:
                continue
            right = np.searchsorted(steps, i)
            if right == 0:
                m[i, 0] = 1
            elif right == len(kfs):
                m[i, -1] = 1
            else:
                s0, s1 = steps[right - 1], steps[right]
                t = (i - s0) / (s1 - s0)
                m[i, right - 1], m[i, right] = 1 - t, t
        out.append(m)
    return out


def initial_motion(layout: Layout, arrays: ProblemArrays, x_pose: jax.Array) -> jax.Array:
    """Keyframes joined by straight lines in joint space (arms without keyframes stay home)."""
    q = jnp.broadcast_to(arrays.q_home.astype(x_pose.dtype), (layout.num_steps + 1, layout.dof))
    offset = 0
    for a, m in enumerate(interpolation_matrices(layout)):
        joints = np.array(layout.arm_joints[a])
        k = m.shape[1]
        if k:
            block = x_pose[offset : offset + k * len(joints)].reshape(k, len(joints))
            q = q.at[:, joints].set(jnp.asarray(m, x_pose.dtype) @ block)
        offset += k * len(joints)
    return q


def home_pose(layout: Layout, arrays: ProblemArrays) -> jax.Array:
    return jnp.concatenate([arrays.q_home[jnp.asarray(layout.arm_joints[k.arm])] for k in layout.keyframes])


def lower_warm_start(
    levels: PlannerLevels,
    options: PlanOptions,
    arrays: ProblemArrays,
    weights: Weights,
    x_top: jax.Array,
    x_pose0: jax.Array,
):
    """Warm starts for the lower levels: keyframes solved for x_top, joined by straight lines."""
    params = (arrays, weights)
    pose_level = levels.problem(options).levels[1]
    no_lower = newton.LowerReport(jnp.bool_(True), jnp.int32(0))
    x_pose, _, _ = newton.newton_minimize(
        lambda x, aux: (pose_level.objective(x, (), (x_top,), params), aux, no_lower),
        lambda x, aux: pose_level.hessian.newton_system(pose_level.objective, None, x, (), (x_top,), params),
        x_pose0,
        (),
        weights.tol_pose,
        NewtonOptions(max_steps=options.max_pose_iterations),
    )
    return initial_motion(levels.layout, arrays, x_pose), x_pose


@functools.partial(jax.jit, static_argnums=(0, 1))
def solve_core(
    levels: PlannerLevels,
    options: PlanOptions,
    arrays: ProblemArrays,
    weights: Weights,
    x_top0: jax.Array,
    x_pose0: jax.Array,
    x_motion0: jax.Array | None = None,
    motion_offset: jax.Array | None = None,
    top_steps: jax.Array | None = None,
) -> SolveOutput:
    """Solve the trilevel problem from a grasp guess `x_top0` and keyframe guess `x_pose0` (pure, vmappable).

    Without `x_motion0` the keyframes are first solved for `x_top0` and joined by straight lines, plus
    `motion_offset` `(n + 1, dof)` (multi-start perturbations of the trajectory guess). `top_steps` (traced;
    None: `options.max_iterations`) caps the top-level iterations.
    """
    if x_motion0 is None:
        x_motion0, x_pose0 = cold_lower_start(levels, options, arrays, weights, x_top0, x_pose0, motion_offset)
    problem = levels.problem(options)
    sol = problem.solve(x_top0, (x_motion0, x_pose0), (arrays, weights), tolerances(weights), top_steps)
    return _output(levels, arrays, weights, sol)


def cold_lower_start(levels, options, arrays, weights, x_top0, x_pose0, motion_offset=None):
    """(x_motion0, x_pose0) for a grasp guess: its keyframes solved, joined by straight lines, plus the offset."""
    with jax.named_scope("plan_cold_start"):  # a profile attributes the kernels to it (benchmarks/profile_starts.py)
        x_motion0, x_pose0 = lower_warm_start(levels, options, arrays, weights, x_top0, x_pose0)
    if motion_offset is not None:
        x_motion0 = x_motion0 + jnp.where(arrays.pinned, 0.0, motion_offset)
    return x_motion0, x_pose0


# The largest group "auto" runs nested. On an H100 (float32, one line-search trial a round) nested was faster
# for 1 and 16 starts (55 against 62 ms, 0.30 against 0.44 s) and flat for 1024 (21.4 against 33.5 s, eight
# trials); between 16 and 1024 the two were not compared (benchmarks/RESULTS.md).
NESTED_GROUP_MAX = 16


def group_loop(batch_loop: str, group: int) -> str:
    """The loop a group of `group` starts runs with option `batch_loop`; "auto" is nested for up to
    `NESTED_GROUP_MAX` starts and flat for more.

    Nested loops run in lockstep, each as long as its slowest start, which the flat loop avoids at the price of
    its bookkeeping: a few starts run faster nested, many faster flat. On a CPU, 8 vmapped starts ran 53.6 s
    flat against 55.9 s nested (banded motion solver), 31.7 s against 14.2 s (dense, n = 16).
    """
    if batch_loop != "auto":
        return batch_loop
    return "nested" if group <= NESTED_GROUP_MAX else "flat"


def solve_group(
    levels: PlannerLevels,
    options: PlanOptions,
    arrays: ProblemArrays,
    weights: Weights,
    x_top0: jax.Array,
    x_pose0: jax.Array,
    x_motion0: jax.Array,
    top_steps: jax.Array | None = None,
    at_guesses: bool = False,
) -> SolveOutput:
    """Solve a group of starts (leading axis) from their lower warm starts, by `group_loop`: "flat"
    (`multilevel.solve_flat`, no start waits on another's inner loops) or "nested" (`vmap` of `solve_core`).
    The same plans either way; only the time differs. `top_steps` as in `solve_core`.

    `at_guesses` (static): the starts at their grasp guesses instead, the levels below solved for each and the top
    objective there (`MultilevelProblem.evaluate`, vmapped), with the outputs of `top_steps` = 0. The program holds
    no top-level loop or Newton system: vmapped starts run the lower levels' loops in lockstep, without the flat
    loop's bookkeeping (`screening.at_guesses` says where that pays)."""
    problem = levels.problem(options)
    params, tols = (arrays, weights), tolerances(weights)
    if at_guesses:

        def evaluated(x_top, x_pose, x_motion):
            return _output(levels, arrays, weights, problem.evaluate(x_top, (x_motion, x_pose), params, tols))

        return vmap_starts(evaluated)(x_top0, x_pose0, x_motion0)
    if group_loop(options.batch_loop, x_top0.shape[0]) == "nested":
        one = functools.partial(solve_core, levels, options, arrays, weights, top_steps=top_steps)
        return vmap_starts(one)(x_top0, x_pose0, x_motion0)
    lowers = (x_motion0, x_pose0)
    quorum, shares = options.system_quorum, (options.system_share, options.lower_share)
    sol = solve_flat(problem, x_top0, lowers, params, tols, quorum, top_steps, *shares, options.gather_widths)
    return jax.vmap(lambda s: _output(levels, arrays, weights, s))(sol)


def _output(levels, arrays, weights, sol: Solution) -> SolveOutput:
    x_motion, x_pose, x_top = sol.xs
    with jax.named_scope("plan_diagnostics"):
        d = diagnostics(levels, arrays, weights, x_top, x_pose, x_motion)
    return SolveOutput(
        x_top=x_top,
        x_pose=x_pose,
        trajectory=d.trajectory,
        objective=sol.stats.objective,
        status=sol.stats.status,
        iterations=sol.stats.iterations,
        grad_norm=sol.stats.grad_norm,
        lower_ok=sol.lower_ok,
        history=sol.stats.history,
        costs=d.costs,
        ik_position_error=d.ik_position_error,
        ik_angle_error=d.ik_angle_error,
        clearance=d.clearance,
    )


class Diagnostics(NamedTuple):
    """What a plan is judged by, at any point (x_top, x_pose, x_motion)."""

    trajectory: jax.Array  # (n + 1, dof)
    costs: dict[str, jax.Array]  # the top level's terms, collision also split by pair group
    ik_position_error: jax.Array  # (Kf,) m
    ik_angle_error: jax.Array  # (Kf,) rad
    clearance: jax.Array  # (n + 1,) smallest active clearance per step, m


def diagnostics(
    levels: PlannerLevels,
    arrays: ProblemArrays,
    weights: Weights,
    x_top: jax.Array,
    x_pose: jax.Array,
    x_motion: jax.Array,
) -> Diagnostics:
    """Costs, IK residuals at the keyframes and clearance per step of a point (x_top, x_pose, x_motion)."""
    layout, robot = levels.layout, levels.robot
    q = terms.trajectory(arrays, x_motion, x_pose)
    costs = levels.grasp_terms(x_top, x_motion, x_pose, (arrays, weights))
    q_kf = terms.keyframe_configurations(layout, arrays, x_pose)
    r_t, p_t = terms.keyframe_targets(layout, arrays, x_top)
    r_tcp, p_tcp, _ = jax.vmap(lambda qk: tcp_and_spheres(robot, qk))(q_kf)
    arms = jnp.asarray([k.arm for k in layout.keyframes])
    idx = jnp.arange(len(layout.keyframes))
    pos_err = jnp.linalg.norm(p_tcp[idx, arms] - p_t, axis=-1)
    ang_err = rotation_angle(r_tcp[idx, arms], r_t)
    grasps, h_rot, h_pos = terms.split_top(layout, arrays, x_top)
    clearance = jax.vmap(lambda qi, s: terms.min_clearance(robot, layout, arrays, qi, s, grasps, h_rot, h_pos))(
        q, jnp.arange(q.shape[0])
    )
    step_groups = jax.vmap(
        lambda qi, s: terms.step_collision_groups(robot, layout, arrays, qi, s, grasps, h_rot, h_pos, weights)
    )
    groups = jnp.sum(step_groups(q, jnp.arange(q.shape[0])), axis=0)
    costs = {**costs, **{f"collision_{name}": groups[i] for i, name in enumerate(terms.PAIR_GROUPS)}}
    return Diagnostics(q, costs, pos_err, ang_err, clearance)
