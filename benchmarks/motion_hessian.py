"""The motion level's Newton steps from Gauss-Newton against exact Hessian blocks (option `motion_hessian`), on
`jaxgrasp bench`'s seeded random UR5 tasks, one start each: both variants compiled first, then solved in turn
task by task (`--repeats` times each, interleaved), so that a slow spell of the machine hits both alike.

    .venv/bin/python benchmarks/motion_hessian.py --tasks 20 --steps 32 --out benchmarks/results/motion_hessian.json

Prints a line per (task, variant): median wall time, objective, status, top-level iterations and the Newton
steps of the levels below; then per variant the sum and median over the tasks.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

from jaxgrasp import PlanningProblem  # noqa: E402
from jaxgrasp.bench import random_task  # noqa: E402
from jaxgrasp.bench.suite import MAX_OBSTACLES, pad_obstacles  # noqa: E402
from jaxgrasp.planner.options import MOTION_HESSIANS  # noqa: E402
from jaxgrasp.planner.plan import scene_options  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--steps", type=int, default=32)
    parser.add_argument("--repeats", type=int, default=2, help="timed solves per task and variant (median)")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()

    rows = []
    for i in range(args.tasks):
        # Padded to the same obstacle count, every task runs the same two programs.
        scene = pad_obstacles(random_task(args.seed, i, args.steps), MAX_OBSTACLES)
        problems = {v: PlanningProblem(scene, scene_options(scene).replace(motion_hessian=v)) for v in MOTION_HESSIANS}
        results, times = {}, {v: [] for v in MOTION_HESSIANS}
        for problem in problems.values():
            problem.solve()  # compiles (the first task) and warms up
        for _ in range(args.repeats):
            for v, problem in problems.items():
                t0 = time.perf_counter()
                results[v] = problem.solve()
                times[v].append(time.perf_counter() - t0)
        for v, r in results.items():
            row = dict(
                task=scene.name,
                motion_hessian=v,
                wall_s=statistics.median(times[v]),
                objective=float(r.objective),
                status=r.status,
                iterations=int(r.iterations),
                lower_newton_steps=int(np.nansum(r.history["inner_iterations"])),
            )
            rows.append(row)
            print(
                f"{row['task']} {v:12s} {row['wall_s']:.2f} s  objective {row['objective']:.8g}  {row['status']}  "
                f"{row['iterations']} iterations, {row['lower_newton_steps']} lower Newton steps",
                flush=True,
            )
    summary = {}
    for v in MOTION_HESSIANS:
        mine = [r for r in rows if r["motion_hessian"] == v]
        summary[v] = dict(
            sum_s=round(sum(r["wall_s"] for r in mine), 2),
            median_s=round(statistics.median(r["wall_s"] for r in mine), 3),
            lower_newton_steps=sum(r["lower_newton_steps"] for r in mine),
        )
        print(v, json.dumps(summary[v]))
    if args.out:
        args.out.write_text(
            json.dumps(dict(args=vars(args) | {"out": str(args.out)}, summary=summary, rows=rows), indent=1)
        )


if __name__ == "__main__":
    main()
