"""The public planning API: scene -> problem -> one jitted (multi-start) solve -> `PlanResult`."""

from __future__ import annotations

import dataclasses
import functools
import time
from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..errors import JaxgraspError
from ..robots import Robot, load_robot
from ..scene import Scene
from ..scene.rotations import quat_from_matrix
from . import terms
from .aot import compiled, full_precision
from .inputs import (
    TOP_LAYOUT,
    checked_array,
    checked_options,
    checked_scene,
    checked_screen,
    checked_starts,
    checked_top_starts,
    checked_warm,
)
from .layout import Layout, ProblemArrays, build_problem
from .levels import PlannerLevels, tolerances
from .memory import check_fits, warn_of_few_memory_maps
from .options import PlanOptions, Weights, solver_options
from .precision import reachable_tolerances
from .result import STATUS_NAMES, PlanResult, feasible
from .screening import SCREENED_OUT, Screening, at_guesses, motion_capped, solve_screened, top_steps
from .solve import SolveOutput, cold_lower_start, group_loop, home_pose, lower_warm_start, solve_group
from .starts import (
    default_batch_loop,
    default_chunk,
    default_motion_solver,
    join_groups,
    map_starts,
    split_groups,
    vmap_starts,
)

# rad: standard deviation of a start's mid-trajectory joint offset. With 8 starts on the 20 random UR5 tasks
# (seed 0) 0.4 solved one task more than 0.1 (17 against 16) and lost none: a larger bump can put the first
# trajectory guess on the other side of an obstacle. Smoothness pulls any bump back, so most starts end alike.
TRAJECTORY_BUMP = 0.4

_LEVELS: dict[tuple[int, Layout], PlannerLevels] = {}


def _levels(robot: Robot, layout: Layout) -> PlannerLevels:
    # One PlannerLevels per (robot, layout): jit caches by its identity, so a scene that only moves
    # obstacles or targets reuses the compiled solve.
    key = (id(robot), layout)
    if key not in _LEVELS:
        _LEVELS[key] = PlannerLevels(robot, layout)
    return _LEVELS[key]


def scene_options(scene: Scene) -> PlanOptions:
    """A scene's planner options: its `[solver]` table, and the device's defaults for what the table leaves out."""
    options = solver_options(scene)
    devices = jax.devices()
    if "motion_solver" not in scene.solver:
        options = options.replace(motion_solver=default_motion_solver(devices))
    if "batch_loop" not in scene.solver:
        options = options.replace(batch_loop=default_batch_loop(devices))
    return options


class PlanningProblem:
    """A scene analysed for planning: layout, arrays and the three levels.

    Besides `solve`, it exposes the top-level objective with the lower levels re-solved and its exact total
    gradient, for checking derivatives or plotting the objective over grasps.
    """

    def __init__(self, scene: Scene | str | Path, options: PlanOptions | None = None):
        self.scene = checked_scene(scene)
        options = checked_options(options) or scene_options(self.scene)
        self.robot = load_robot(self.scene.robot)
        self.layout, self.arrays = build_problem(self.scene, self.robot, options)
        # In float32 (JAX's default) the lower levels' default tolerances lie under the rounding floor: every
        # lower solve would run to its cap, ten times the work, and report not converged (docs/cli.md, "float32").
        weights = reachable_tolerances(options.weights, self.layout.num_steps, self.arrays.q_home.dtype)
        self.options = dataclasses.replace(options, weights=weights)
        if options.exact_hessian:
            warn_of_few_memory_maps()
        self.levels = _levels(self.robot, self.layout)
        # Weights are traced; only the caps and counts are static.
        self.static_options = dataclasses.replace(self.options, weights=Weights())

    @property
    def weights(self) -> Weights:
        return jax.tree.map(lambda v: jnp.asarray(v, dtype=self.arrays.q_home.dtype), self.options.weights)

    @property
    def x_top_init(self) -> jax.Array:
        return self.arrays.x_top_init

    # -- derivatives of the top level -------------------------------------------------------------------
    # The lower levels can have several local minima (a trajectory passing an obstacle left or right). Solved
    # from the initial guess they may land on another branch than a plan's own solver did, which continued
    # from its previous iterate; `warm=result` starts them from that plan's trajectory and keyframes instead.
    def top_objective(self, x_top: jax.Array, warm: PlanResult | None = None) -> jax.Array:
        """O_grasp(x_top) with the pose and motion levels re-solved (from the initial guess, or from `warm`);
        evaluated by `top_derivatives`, whose one program also carries the tangents (cheap beside the re-solve)."""
        return self.top_derivatives(x_top, warm).objective

    def top_gradient(self, x_top: jax.Array, warm: PlanResult | None = None) -> jax.Array:
        """Exact total gradient dO_grasp/dx_top through the re-solved lower levels (implicit sensitivities)."""
        return self.top_derivatives(x_top, warm).gradient

    def top_derivatives(self, x_top: jax.Array, warm: PlanResult | None = None) -> TopDerivatives:
        """The re-solved objective, its total gradient, the lower solutions and their sensitivities to x_top
        (lower levels started as in `top_objective`), from one compiled program."""
        dtype = self.arrays.q_home.dtype
        x_top = checked_array("x_top", x_top, (self.layout.num_top,), TOP_LAYOUT)
        warm = self._checked_warm(warm)
        if warm is None:  # placeholders, unused: the program solves the keyframes and trajectory for x_top
            x_motion = jnp.zeros((self.layout.num_steps + 1, self.layout.dof), dtype)
            x_pose = home_pose(self.layout, self.arrays)
        else:  # the motion level's pinned entries are placeholders (zero at its optimum); the keyframes hold them
            x_motion = jnp.where(self.arrays.pinned, 0.0, jnp.asarray(warm.trajectory, dtype))
            x_pose = jnp.asarray(warm.x_pose, dtype)
        return _top_derivatives(
            self.levels,
            self.static_options,
            self.arrays,
            self.weights,
            jnp.asarray(x_top, dtype),
            (x_motion, x_pose),
            jnp.bool_(warm is not None),
        )

    # -- solving ----------------------------------------------------------------------------------------
    def start_guesses(self, starts: int) -> tuple[jax.Array, jax.Array]:
        """Initial guesses for `starts` solves: grasps `(starts, num_top)` and trajectory offsets
        `(starts, n + 1, dof)`. The first start is the default guess; the others are seeded perturbations
        (grasps moved along the block, turned, handover poses shifted; smooth joint-space bumps on the
        straight-line trajectory guess)."""
        x0 = np.asarray(self.x_top_init)
        rng = np.random.default_rng(self.options.seed)
        half = np.asarray(self.arrays.block_half)
        T, dof = self.layout.num_steps + 1, self.layout.dof
        bump = np.sin(np.pi * np.arange(T) / (T - 1))[:, None]  # zero at both ends
        guesses, offsets = [x0], [np.zeros((T, dof))]
        for _ in range(starts - 1):
            x = x0.copy()
            g = self.layout.num_grasps
            grasps = x[: 3 * g].reshape(g, 3)
            grasps[:, :2] += rng.uniform(-0.6, 0.6, size=(g, 2)) * half
            grasps[:, 2] += rng.uniform(-0.3, 0.3, size=g)
            h = x[3 * g :].reshape(-1, 6)
            h[:, :3] += rng.normal(0, 0.03, size=h[:, :3].shape)
            h[:, 3:] += rng.normal(0, 0.2, size=h[:, 3:].shape)
            guesses.append(x)
            offsets.append(bump * rng.normal(0, TRAJECTORY_BUMP, size=(1, dof)))
        return jnp.asarray(np.stack(guesses)), jnp.asarray(np.stack(offsets))

    def solve(
        self,
        starts: int = 1,
        x_top0: jax.Array | None = None,
        warm: PlanResult | None = None,
        screen: Screening | None = None,
    ) -> PlanResult:
        """Plan with `starts` initial guesses (vmapped together on an accelerator; on a CPU one after the other, by
        the one-start program, so that every K uses the same executable); returns the best.

        `warm`: a previous result whose grasps, keyframes and trajectory start this solve (interactive use).
        `screen`: with more starts than it keeps, every start runs `screen.iterations` top-level iterations and
        only the `screen.keep` best go on to the full cap (`planner.screening`; on a CPU both rounds run one program,
        unless `screen.motion_iterations` caps the round's trajectories).
        The result's `compile_time_s` is the ahead-of-time compilation of this batch shape (0 when a problem
        of the same layout compiled it before) and `solve_time_s` the solve alone.
        """
        start = self._starts(starts, x_top0, warm)
        if checked_screen(screen) is not None and start[0].shape[0] > screen.keep:
            out, compile_s, elapsed, _ = solve_screened(self._prepare, start, screen)
            return self._result(out, elapsed, compile_s)
        run, compile_s = self._prepare(None, start)
        t0 = time.perf_counter()
        out = jax.device_get(run(start))
        return self._result(out, time.perf_counter() - t0, compile_s)

    def compile(self, starts: int = 1, warm: PlanResult | None = None) -> float:
        """Compile the solve of `starts` starts (or a warm start) ahead of time; returns the seconds it took."""
        return self._prepare(None, self._starts(starts, None, warm))[1]

    def _prepare(self, cap: int | None, start: tuple, motion_cap: int | None = None):
        """The solve of `start`'s batch (x_top0, x_pose0, x_motion0, offsets, warm) with the top level capped at
        `cap` (None: the options' cap; a traced argument, so every cap runs one program) and each trajectory at
        `motion_cap` (None: the options' cap; `screening.motion_capped`): a function from start arrays of those
        shapes to the outputs (numpy, or device arrays where one group holds every start), and the seconds
        compiling took."""
        # Starts vmapped together on an accelerator; on a CPU one at a time (`starts.default_chunk`), each by a run
        # of the one-start program, so that no K needs a compile of its own.
        k = start[0].shape[0]
        group = default_chunk(jax.devices()) or k
        dtype = self.arrays.q_home.dtype
        shared = (self.arrays, self.weights)
        cap_arg = top_steps(self.static_options, cap)

        def groups(starts):
            return split_groups(tuple(jnp.asarray(a).astype(dtype) for a in starts[:4]), group)

        # The loop "auto" picks for this group size, named: options that differ only in naming it share a program.
        options = motion_capped(self.static_options, motion_cap)
        loop = group_loop(options.batch_loop, group)
        # One start at a time with uncapped trajectories: the one-start program, which the continuation runs too.
        own_program = group > 1 or options != self.static_options
        evaluate = at_guesses(cap, own_program, options, group)
        static = (self.levels, options.replace(batch_loop=loop), None, evaluate)  # a group's starts all at once
        executable, compile_s = compiled(_solve, static, (*shared, *groups(start)[0], jnp.bool_(start[4]), cap_arg))
        fix = "solve at most {fitting} starts at a time on this device"
        check_fits(executable, jax.devices()[0], group, fix)

        def run(starts):
            flags = (jnp.bool_(starts[4]), cap_arg)
            outputs = [executable(*shared, *g, *flags) for g in groups(starts)]
            # One group of all the starts (an accelerator's): its device arrays, which the caller need not wait for.
            return outputs[0] if group == k else join_groups(outputs, k)

        return run, compile_s

    def _checked_warm(self, warm) -> PlanResult | None:
        shape = (self.layout.num_steps + 1, self.layout.dof)
        return checked_warm(warm, self.layout.num_top, self.layout.pose_size, shape)

    def _starts(self, starts, x_top0, warm) -> tuple:
        """Start arrays (x_top0, x_pose0, x_motion0, offsets, warm): `starts` guesses, the given grasps, or a plan."""
        T, dof = self.layout.num_steps + 1, self.layout.dof
        starts, warm = checked_starts(starts), self._checked_warm(warm)
        given = [name for name, value in (("x_top0", x_top0), ("warm", warm)) if value is not None]
        if starts != 1:
            given.insert(0, f"starts = {starts}")
        if len(given) > 1:
            raise JaxgraspError(f"{' and '.join(given)}: pass one way of starting, not both")
        if warm is not None:
            x_top0, x_pose0, x_motion0 = (jnp.asarray(a)[None] for a in (warm.x_top, warm.x_pose, warm.trajectory))
            return x_top0, x_pose0, x_motion0, jnp.zeros_like(x_motion0), True
        if x_top0 is None:
            guesses, offsets = self.start_guesses(starts)
        else:
            guesses = jnp.asarray(checked_top_starts(x_top0, self.layout.num_top))
            offsets = jnp.zeros((guesses.shape[0], T, dof))
        home = home_pose(self.layout, self.arrays)
        x_pose0 = jnp.broadcast_to(home, (guesses.shape[0], *home.shape))
        return guesses, x_pose0, jnp.zeros_like(offsets), offsets, False  # x_motion0 unused: keyframes are joined

    def _result(self, out: SolveOutput, elapsed: float, compile_s: float) -> PlanResult:
        k = out.objective.shape[0]
        feas = np.array(
            [
                feasible(1e3 * out.ik_position_error[i], np.degrees(out.ik_angle_error[i]), out.clearance[i].min())
                for i in range(k)
            ]
        )
        score = np.where(np.isfinite(out.objective), out.objective, np.inf) + np.where(feas, 0.0, 1e12)
        score = np.where(out.status == SCREENED_OUT, np.inf, score)  # a kept start always exists
        best = int(np.argmin(score))
        o = jax.tree.map(lambda a: a[best], out)
        statuses = [_status(int(out.status[i]), bool(feas[i])) for i in range(k)]
        layout, scene, robot = self.layout, self.scene, self.robot
        grasps, h_rot, h_pos = (np.asarray(a) for a in terms.split_top(layout, self.arrays, jnp.asarray(o.x_top)))
        n_it = int(o.iterations) + 1
        offset, keyframes = 0, []
        for kf in layout.keyframes:
            size = len(layout.arm_joints[kf.arm])
            keyframes.append(
                dict(
                    arm=robot.arms[kf.arm].name,
                    step=kf.step,
                    kind=kf.kind,
                    task=kf.task,
                    q=o.x_pose[offset : offset + size],
                )
            )
            offset += size
        handovers, h = [], 0
        for t, task in enumerate(scene.tasks):
            for ho in task.handovers:
                handovers.append(
                    dict(
                        task=t,
                        block=task.block,
                        step=ho.step,
                        to_arm=ho.arm,
                        position=h_pos[h],
                        quat=quat_from_matrix(h_rot[h]),
                    )
                )
                h += 1
        return PlanResult(
            scene=scene.name,
            robot=robot.name,
            status=statuses[best],
            solver_status=STATUS_NAMES[int(o.status)],
            grasps=[
                dict(
                    task=t,
                    block=scene.tasks[t].block,
                    arm=robot.arms[a].name,
                    x=float(g[0]),
                    y=float(g[1]),
                    theta=float(g[2]),
                    inside=bool(np.all(np.abs(g[:2]) <= half)),
                )
                for (t, a), g, half in zip(layout.grasp_owner, grasps, np.asarray(self.arrays.block_half), strict=True)
            ],
            handovers=handovers,
            keyframes=keyframes,
            joint_names=list(robot.joint_names),
            arm_joints={arm.name: list(cols) for arm, cols in zip(robot.arms, layout.arm_joints, strict=True)},
            trajectory=o.trajectory,
            objective=float(o.objective),
            iterations=int(o.iterations),
            history=dict(
                objective=o.history.objective[:n_it],
                grad_norm=o.history.grad_norm[:n_it],
                step_size=o.history.step_size[:n_it],
                inner_iterations=o.history.lower_iterations[:n_it],
            ),
            costs={name: float(v) for name, v in o.costs.items()},
            ik_position_error_mm=1e3 * o.ik_position_error,
            ik_angle_error_deg=np.degrees(o.ik_angle_error),
            clearance=o.clearance,
            solve_time_s=elapsed,
            compile_time_s=compile_s,
            starts=dict(objectives=out.objective, statuses=statuses, best=best),
            x_top=o.x_top,
            x_pose=o.x_pose,
        )


def _status(solver_status: int, is_feasible: bool) -> str:
    screened_out = solver_status == SCREENED_OUT  # stopped early by design: its feasibility was not the point
    return STATUS_NAMES[solver_status] if is_feasible or screened_out else "infeasible"


def plan(scene: Scene | str, options: PlanOptions | None = None, starts: int = 1) -> PlanResult:
    """Plan grasps, keyframe configurations and trajectories for a scene (a `Scene` or a TOML path)."""
    return PlanningProblem(scene, options).solve(starts=starts)


def replan(previous: PlanResult, scene: Scene | str, options: PlanOptions | None = None) -> PlanResult:
    """Re-solve a changed scene (same tasks, moved obstacles or targets) warm-started from `previous`."""
    return PlanningProblem(scene, options).solve(warm=previous)


# -- the multi-start solve, compiled by `aot.compiled` ----------------------------------------------------
def _solve(levels, options, chunk, evaluate, arrays, weights, x_top0, x_pose0, x_motion0, offsets, warm, cap):
    """Cold and warm starts in one program, so a replan reuses the plan's executable; `chunk` starts solved together
    at a time (`starts.map_starts`, `solve.solve_group`).

    `warm` (traced, shared by all starts) picks the lower levels' start: the given keyframes and trajectory, or
    (cold) keyframes solved for each grasp guess from `x_pose0`, joined by straight lines plus `offsets`.
    `cap` (traced) caps the top-level iterations, so a screening round runs the full solve's program; with
    `evaluate` (static; `screening.at_guesses`) the program is a round at the guesses instead
    (`solve.solve_group`'s `at_guesses`, the outputs of a cap of 0) and `cap` goes unused.
    """

    def lower_start(x_top, x_pose, x_motion, offset):
        def cold():
            return cold_lower_start(levels, options, arrays, weights, x_top, x_pose, offset)

        return jax.lax.cond(warm, lambda: (x_motion, x_pose), cold)

    def group(starts):
        x_top, x_pose, x_motion, offset = starts
        motion, pose = vmap_starts(lower_start)(x_top, x_pose, x_motion, offset)
        return solve_group(levels, options, arrays, weights, x_top, pose, motion, cap, at_guesses=evaluate)

    return map_starts(group, (x_top0, x_pose0, x_motion0, offsets), chunk)


# -- derivatives of the top level, compiled -------------------------------------------------------------
class TopDerivatives(NamedTuple):
    """The top objective re-solved at x_top and its derivatives through the lower levels' implicit solutions."""

    objective: jax.Array  # O_grasp(x_top, x_motion*(x_top), x_pose*(x_top))
    gradient: jax.Array  # (num_top,) dO_grasp/dx_top
    x_motion: jax.Array  # (n + 1, dof) the re-solved trajectory
    x_pose: jax.Array  # (pose dims,) the re-solved keyframes
    d_motion: jax.Array  # (n + 1, dof, num_top) dx_motion*/dx_top
    d_pose: jax.Array  # (pose dims, num_top) dx_pose*/dx_top


@functools.partial(jax.jit, static_argnums=(0, 1))
@full_precision
def _top_derivatives(levels, options, arrays, weights, x_top, lowers, warm):
    # One forward-mode pass gives all of them: the objective and the lower solutions ride along as values, and
    # their tangents along each top coordinate are the implicit sensitivities. Cold and warm starts are one
    # program too (`warm` is traced), so all of these compile once per layout.
    problem = levels.problem(options)
    params, tols = (arrays, weights), tolerances(weights)

    def cold():  # a start, not a function of x_top: no derivative flows through it
        return lower_warm_start(levels, options, arrays, weights, jax.lax.stop_gradient(x_top), lowers[1])

    lowers = jax.lax.cond(warm, lambda: lowers, cold)

    def solved(x):
        (x_motion, x_pose), _ = problem.solve_below(2, x, lowers, (), params, tols)
        values = (problem.levels[2].objective(x, (x_motion, x_pose), (), params), x_motion, x_pose)
        return values, values

    (gradient, d_motion, d_pose), (objective, x_motion, x_pose) = jax.jacfwd(solved, has_aux=True)(x_top)
    return TopDerivatives(objective, gradient, x_motion, x_pose, d_motion, d_pose)


def block_trajectories(problem: PlanningProblem, result: PlanResult) -> tuple[np.ndarray, np.ndarray]:
    """World poses of every block at every step of a plan: rotations `(T, B, 3, 3)`, positions `(T, B, 3)`."""
    return tuple(
        np.asarray(a)
        for a in _block_poses(problem.levels, problem.arrays, jnp.asarray(result.x_top), jnp.asarray(result.trajectory))
    )


@functools.partial(jax.jit, static_argnums=0)
@full_precision
def _block_poses(levels: PlannerLevels, arrays: ProblemArrays, x_top, q):
    from ..robots.kinematics import tcp_and_spheres

    grasps, h_rot, h_pos = terms.split_top(levels.layout, arrays, x_top)

    def at_step(q_i, step):
        r_tcp, p_tcp, _ = tcp_and_spheres(levels.robot, q_i)
        return terms.block_poses(arrays, step, grasps, h_rot, h_pos, r_tcp, p_tcp)

    return jax.vmap(at_step)(q, jnp.arange(q.shape[0]))
