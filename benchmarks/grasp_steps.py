"""One start per scene, for each top-level step bound (`max_grasp_step`): status, iterations, lower-level work, time.

Every bound runs the same scenes one after the other in this process (one compile per bound: the UR5 scenes are
padded to one layout). Per scene it prints the status, top-level iterations, objective, the Newton steps spent
in the lower levels (every line-search trial's keyframe and trajectory re-solves, the work a long top step
wastes), the solve time after compilation, and the first accepted step sizes; then a Markdown table, a row per bound.
float64, CPU. A scene with `exact_hessian = true` (the YuMi flip, the truss with a handover) compiles a program
so large that a second one in the same process can exhaust Linux's default `vm.max_map_count` (LLVM: "Cannot
allocate memory"): there, give each bound its own process.

    .venv/bin/python benchmarks/grasp_steps.py --scenes random:20 ur5_pick_place ur5_blocked_center --bounds 1e9 0.05
    .venv/bin/python benchmarks/grasp_steps.py --scenes yumi_pyramid --bundled-steps 12 --bounds 1e9 0.05
"""

from __future__ import annotations

import argparse
import statistics

import jax

jax.config.update("jax_enable_x64", True)
import numpy as np  # noqa: E402

from jaxgrasp.bench import load_suite  # noqa: E402
from jaxgrasp.bench.suite import MAX_OBSTACLES, pad_obstacles  # noqa: E402
from jaxgrasp.planner import PlanningProblem, scene_options  # noqa: E402
from jaxgrasp.scene import with_steps  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", nargs="+", default=["random:20", "ur5_pick_place", "ur5_blocked_center"])
    parser.add_argument("--bounds", type=float, nargs="+", default=[1e9, 0.05], help="max_grasp_step values (m)")
    parser.add_argument("--steps", type=int, default=32, help="n of the random tasks")
    parser.add_argument("--bundled-steps", type=int, help="rescale the other scenes' timelines to n (default: theirs)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    suite = []
    for spec in args.scenes:
        loaded = load_suite([spec], args.seed, args.steps)
        if args.bundled_steps and not spec.startswith("random:"):
            loaded = [with_steps(s, args.bundled_steps) for s in loaded]
        suite += loaded
    scenes = [pad_obstacles(s, MAX_OBSTACLES) if s.robot == "ur5" else s for s in suite]
    summary = []
    for bound in args.bounds:
        rows = []
        for scene in scenes:
            problem = PlanningProblem(scene, scene_options(scene).replace(max_grasp_step=bound))
            result = problem.solve()
            steps = np.asarray(result.history["step_size"])[1 : result.iterations + 1]
            lower = int(np.sum(result.history["inner_iterations"]))
            rows.append((result, lower))
            print(
                f"bound {bound:g} {scene.name:20s} {result.status:20s} iterations {result.iterations:2d} "
                f"objective {result.objective:.6f} lower steps {lower:5d} solve {result.solve_time_s:6.2f} s "
                f"clearance {1e3 * result.min_clearance:5.1f} mm "
                f"first steps {np.array2string(steps[:8], precision=3)}",
                flush=True,
            )
        summary.append(
            (
                bound,
                sum(r.feasible for r, _ in rows),
                sum(r.status == "converged" for r, _ in rows),
                sum(lower for _, lower in rows),
                sum(r.iterations for r, _ in rows),
                statistics.median(r.solve_time_s for r, _ in rows),
                sum(r.solve_time_s for r, _ in rows),
            )
        )
    print(f"\n{len(scenes)} scenes, one start each\n")
    print("| max_grasp_step (m) | feasible | converged | lower-level Newton steps | top-level iterations |", end="")
    print(" median solve (s) | sum of solves (s) |")
    print("|---:|---:|---:|---:|---:|---:|---:|")
    for bound, feasible, converged, lower, iterations, median, total in summary:
        print(f"| {bound:g} | {feasible} | {converged} | {lower} | {iterations} | {median:.2f} | {total:.1f} |")


if __name__ == "__main__":
    main()
