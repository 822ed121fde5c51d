"""The paper's dual-arm YuMi scenes (CPU): for each, n, variables per level, compile time, time per top-level
iteration, iterations, total time to convergence and the plan's quality (IK, clearance, grasps in blocks).

    .venv/bin/python benchmarks/bench_yumi_scenes.py --steps 12 --repeats 1
    .venv/bin/python benchmarks/bench_yumi_scenes.py --scenes yumi_pyramid --steps 24 40

`--steps` rescales each scene's timeline (`jaxgrasp.scene.with_steps`); without it the scene's own n is used.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

from jaxgrasp import PlanningProblem, load_scene  # noqa: E402
from jaxgrasp.scene import with_steps  # noqa: E402

SCENES = Path(__file__).resolve().parent.parent / "assets" / "scenes"
PAPER_SCENES = ("yumi_pyramid", "yumi_triple_truss", "yumi_truss_handover", "yumi_flip")


def grasps_inside(problem: PlanningProblem, result) -> bool:
    half = np.asarray(problem.arrays.block_half)
    xy = np.array([[g["x"], g["y"]] for g in result.grasps])
    return bool(np.all(np.abs(xy) <= half))


def run(name: str, steps: int | None, repeats: int) -> dict:
    scene = load_scene(SCENES / f"{name}.toml")
    if steps is not None:
        scene = with_steps(scene, steps)
    problem = PlanningProblem(scene)
    t0 = time.perf_counter()
    problem.solve()
    first = time.perf_counter() - t0
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = problem.solve()
        times.append(time.perf_counter() - t0)
    solve = statistics.median(times)
    return dict(
        scene=name,
        steps=scene.steps,
        top=problem.layout.num_top,
        pose=problem.layout.pose_size,
        motion=(scene.steps + 1) * problem.robot.dof,
        compile_s=first - solve,
        solve_s=solve,
        iterations=result.iterations,
        inner=int(np.sum(result.history["inner_iterations"])),
        per_iteration_s=solve / max(result.iterations, 1),
        status=result.status,
        ik_mm=float(result.ik_position_error_mm.max()),
        ik_deg=float(result.ik_angle_error_deg.max()),
        clearance_mm=1e3 * result.min_clearance,
        inside=grasps_inside(problem, result),
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", nargs="+", default=list(PAPER_SCENES))
    parser.add_argument("--steps", type=int, nargs="+", default=[None])
    parser.add_argument("--repeats", type=int, default=1)
    args = parser.parse_args()
    print(
        "| scene | n | variables (grasp / keyframe / motion) | compile (s) | solve (s) | top iterations | "
        "inner Newton steps | time per top iteration (s) | status | IK max (mm / deg) | min clearance (mm) | "
        "grasps in blocks |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for name in args.scenes:
        for steps in args.steps:
            r = run(name, steps, args.repeats)
            print(
                f"| {r['scene']} | {r['steps']} | {r['top']} / {r['pose']} / {r['motion']} | {r['compile_s']:.0f} | "
                f"{r['solve_s']:.1f} | {r['iterations']} | {r['inner']} | {r['per_iteration_s']:.2f} | {r['status']} | "
                f"{r['ik_mm']:.3f} / {r['ik_deg']:.3f} | {r['clearance_mm']:.1f} | {'yes' if r['inside'] else 'no'} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
