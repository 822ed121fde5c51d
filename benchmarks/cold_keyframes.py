"""Keyframe IK from the home pose over random grasps: how often the pose level misses its targets, by step bound.

Every plan (and every start of a multi-start batch) first solves its keyframes from the robot's home pose for
the initial grasp, then joins them by straight lines (`planner.solve.lower_warm_start`). This script draws
grasps around each scene's initial guess (x, y uniform over 0.8 of the in-block region, theta within
+-0.3 rad, as far as `start_guesses` perturbs them and a little more), solves the keyframes cold for each,
once per `--max-pose-step` value, and counts the grasps whose keyframes miss their TCP targets (by more than
1 mm or 1 degree: often a compromise with a keyframe's collision term, which the top level then resolves by
moving the grasp; by more than 20 mm), or end with a joint past its limit; and of the keyframes that miss, how
many are within the collision margin of something (their collision term is positive), else stopped before the
pose level's gradient tolerance, else neither. float64, CPU.

    .venv/bin/python benchmarks/cold_keyframes.py --scenes ur5_pick_place ur5_blocked_center random:20 --grasps 40
"""

from __future__ import annotations

import argparse
import functools
import time

import jax

jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from jaxgrasp import PlanOptions  # noqa: E402
from jaxgrasp.bench import load_suite  # noqa: E402
from jaxgrasp.bench.suite import MAX_OBSTACLES, pad_obstacles  # noqa: E402
from jaxgrasp.planner import PlanningProblem  # noqa: E402
from jaxgrasp.planner.solve import diagnostics, home_pose, lower_warm_start  # noqa: E402


@functools.partial(jax.jit, static_argnums=(0, 1))
def keyframe_errors(levels, options, arrays, weights, x_top):
    """Keyframes solved from home for the grasp x_top: TCP position (m) and angle (rad) errors per keyframe,
    whether a joint ended past its limit, whether each keyframe is within the collision margin (its collision
    term is positive) and whether the pose level met its gradient tolerance."""
    x_motion, x_pose = lower_warm_start(levels, options, arrays, weights, x_top, home_pose(levels.layout, arrays))
    d = diagnostics(levels, arrays, weights, x_top, x_pose, x_motion)
    q = d.trajectory[arrays.pin_step, arrays.pin_joint]  # the keyframe joints, wherever they are pinned
    past_limit = jnp.any((q < arrays.q_min[arrays.pin_joint]) | (q > arrays.q_max[arrays.pin_joint]))
    pose_level = levels.problem(options).levels[1]
    gradient = jax.grad(pose_level.objective)(x_pose, (), (x_top,), (arrays, weights))
    converged = jnp.linalg.norm(gradient) <= weights.tol_pose
    contact = levels.keyframe_collisions(x_pose, x_top, (arrays, weights)) > 0
    return d.ik_position_error, d.ik_angle_error, past_limit, contact, converged


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", nargs="+", default=["ur5_pick_place", "ur5_blocked_center", "random:20"])
    parser.add_argument("--grasps", type=int, default=40, help="random grasps per scene (plus the initial one)")
    parser.add_argument("--max-pose-step", type=float, nargs="+", default=[0.5, float("inf")])
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    # Padded to the random tasks' obstacle count, the UR5 scenes share one layout: one compile per bound.
    scenes = [
        pad_obstacles(s, MAX_OBSTACLES) if s.robot == "ur5" else s for s in load_suite(args.scenes, args.seed, None)
    ]
    columns = ("max_pose_step (rad)", "grasps with a keyframe off by > 1 mm or 1 deg", "off by > 20 mm")
    columns += ("past a joint limit", "worst miss (mm)", "off keyframes: in contact, else not converged, else neither")
    print("| " + " | ".join((*columns, "s per grasp")) + " |")
    print("|---|---:|---:|---:|---:|---|---:|")
    for bound in args.max_pose_step:
        counts, causes, worst, seconds, far_in = np.zeros(3, int), np.zeros(4, int), 0.0, [], []
        for scene in scenes:
            problem = PlanningProblem(scene, PlanOptions().replace(max_pose_step=bound))
            solve = functools.partial(keyframe_errors, problem.levels, problem.static_options, problem.arrays)
            grasps = random_grasps(problem, args.grasps, args.seed)
            jax.block_until_ready(solve(problem.weights, grasps[0]))  # compiled once per layout
            t0 = time.perf_counter()
            errors = [jax.tree.map(np.asarray, solve(problem.weights, x)) for x in grasps]
            seconds.append((time.perf_counter() - t0) / len(grasps))
            position, angle, past, contact, converged = (np.stack(e) for e in zip(*errors, strict=True))
            off_keyframe = (position > 1e-3) | (np.degrees(angle) > 1.0)  # (grasps, keyframes)
            miss_mm = 1e3 * position.max(axis=1)
            off, far = off_keyframe.any(axis=1), miss_mm > 20.0
            counts += (off.sum(), far.sum(), past.sum())
            unconverged = off_keyframe & ~contact & ~converged[:, None]
            neither = off_keyframe & ~contact & converged[:, None]
            causes += (off_keyframe.sum(), (off_keyframe & contact).sum(), unconverged.sum(), neither.sum())
            far_in += [f"{scene.name} ({far.sum()})"] if far.any() else []
            worst = max(worst, miss_mm.max())
        total = len(scenes) * (args.grasps + 1)
        cells = [f"{c}/{total}" for c in counts]
        split = f"{causes[1]}, {causes[2]}, {causes[3]} of {causes[0]}"
        print(f"| {bound:g} | {' | '.join(cells)} | {worst:.1f} | {split} | {np.median(seconds):.3f} |", flush=True)
        print(f"<!-- max_pose_step {bound:g}: off by > 20 mm in {', '.join(far_in) or 'no scene'} -->", flush=True)


def random_grasps(problem: PlanningProblem, count: int, seed: int) -> list[jax.Array]:
    """The initial guess, then `count` grasps moved over 0.8 of each block side and turned by up to 0.3 rad."""
    x0 = np.asarray(problem.x_top_init)
    rng = np.random.default_rng(seed)
    g, half = problem.layout.num_grasps, np.asarray(problem.arrays.block_half)
    grasps = [x0]
    for _ in range(count):
        x = x0.copy()
        top = x[: 3 * g].reshape(g, 3)  # a view: handover poses stay at their guess
        top[:, :2] += rng.uniform(-0.8, 0.8, size=(g, 2)) * half
        top[:, 2] += rng.uniform(-0.3, 0.3, size=g)
        grasps.append(x)
    return [jnp.asarray(x) for x in grasps]


if __name__ == "__main__":
    main()
