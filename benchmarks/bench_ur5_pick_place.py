"""UR5 pick-and-place planning benchmark (CPU): compile time, time per top-level iteration, iterations and
total time to convergence, for several horizons n, and the growth exponent of the per-iteration time.

    .venv/bin/python benchmarks/bench_ur5_pick_place.py --steps 16 32 64 128 --repeats 3
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

from jaxgrasp import PlanningProblem, load_scene  # noqa: E402

SCENE = Path(__file__).resolve().parent.parent / "assets" / "scenes" / "ur5_pick_place.toml"


def with_steps(scene, steps: int):
    tasks = tuple(dataclasses.replace(t, pick_step=0, place_step=steps) for t in scene.tasks)
    return dataclasses.replace(scene, steps=steps, tasks=tasks)


def run(steps: int, repeats: int) -> dict:
    problem = PlanningProblem(with_steps(load_scene(SCENE), steps))
    t0 = time.perf_counter()
    first = problem.solve()
    first_time = time.perf_counter() - t0
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = problem.solve()
        times.append(time.perf_counter() - t0)
    solve = statistics.median(times)
    return dict(
        steps=steps,
        compile_s=first_time - solve,
        solve_s=solve,
        iterations=result.iterations,
        per_iteration_ms=1e3 * solve / max(result.iterations, 1),
        status=result.status,
        inner=int(np.sum(result.history["inner_iterations"])),
        first_status=first.status,
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, nargs="+", default=[16, 32, 64, 128])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    rows = [run(n, args.repeats) for n in args.steps]
    print(
        "| n | compile (s) | solve to convergence (s, median) | top iterations | inner Newton steps | "
        "time per top iteration (ms) | status |"
    )
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['steps']} | {r['compile_s']:.1f} | {r['solve_s']:.3f} | {r['iterations']} | {r['inner']} | "
            f"{r['per_iteration_ms']:.1f} | {r['status']} |"
        )
    if len(rows) > 1:
        n = np.log([r["steps"] for r in rows])
        t = np.log([r["per_iteration_ms"] for r in rows])
        slope = np.polyfit(n, t, 1)[0]
        print(f"\ngrowth exponent of the time per top iteration in n (least-squares fit, log-log): {slope:.2f}")


if __name__ == "__main__":
    main()
