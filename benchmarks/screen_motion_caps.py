"""How a screening round ranks its starts when each trajectory's Newton iterations are capped (`--screen
ITERATIONS:KEEP:MOTION`), against the round without that cap.

A batch on an accelerator runs its loop until its slowest start is done, so the round's slowest trajectories set
its time; a cap bounds them, and the capped trajectories are ranked where the cap left them. For each cap this
prints the round's time, the trajectories' Newton steps per start (median, 90th and 99th percentile, max), the share
of starts whose lower levels converged, the kept starts, and how many of the uncapped round's best 10 and best 50
starts stay among the capped round's best 10 and 50. On a CPU the starts run one after the other, so the cap saves
almost nothing there: this script measures the ranking, the GPU bench measures the time (benchmarks/RESULTS.md).

    python3 benchmarks/screen_motion_caps.py --starts 1024 --caps 12 8 6
    python3 benchmarks/screen_motion_caps.py --starts 1024 --caps 4

At most three caps a run: each is a program of its own beside the uncapped one, and on this CPU the fifth program
of 1024 starts in one process stopped XLA's JIT ("LLVM ERROR: Unable to allocate section memory").
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

MAX_CAPS = 3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], epilog=__doc__.split("\n\n")[-1])
    parser.add_argument("--scene", default="ur5_pick_place", help="bundled scene name or .toml path")
    parser.add_argument("--starts", type=int, default=1024)
    parser.add_argument("--iterations", type=int, default=0, help="the round's top-level iterations (ITERATIONS)")
    parser.add_argument("--keep", type=int, default=2, help="KEEP, for the kept starts shown")
    parser.add_argument("--caps", type=int, nargs="+", default=[12, 8, 6], help="MOTION caps to compare")
    parser.add_argument("--dtype", choices=("float32", "float64"), default="float32")
    parser.add_argument("--platform", choices=("cpu", "gpu"), default=None)
    parser.add_argument("--out", default=None, help="write every cap's per-start objectives as JSON here")
    args = parser.parse_args()
    if len(args.caps) > MAX_CAPS:
        parser.error(
            f"--caps: {len(args.caps)} caps given, at most {MAX_CAPS} a run (XLA:CPU runs out of JIT memory past "
            "that); split them over runs"
        )
    import jax

    if args.platform:
        jax.config.update("jax_platforms", {"cpu": "cpu", "gpu": "cuda"}[args.platform])
    jax.config.update("jax_enable_x64", args.dtype == "float64")
    from jaxgrasp.bench import BenchSettings, bench_problem, load_suite
    from jaxgrasp.planner.batch import _cold, _devices_and_chunk, _prepare
    from jaxgrasp.planner.screening import kept_starts

    k = args.starts
    (scene,) = load_suite([args.scene], 0, None)
    problem = bench_problem(scene, BenchSettings((k,)))
    devices, chunk = _devices_and_chunk(k, None, "auto")
    cold = _cold(problem, *problem.start_guesses(k))
    own = problem.static_options.max_motion_iterations
    print(f"{scene.name}, {k} starts, {args.dtype} on {jax.devices()[0].device_kind}; the options' own cap: {own}")
    print("| MOTION | compile (s) | round (s) | steps p50 / p90 / p99 / max | converged | kept | best 10 | best 50 |")
    print("|---:|---:|---:|---|---:|---|---:|---:|")
    rows, uncapped = {}, None
    for cap in [None, *args.caps]:
        run, compile_s = _prepare(problem, args.iterations, devices, chunk, cold, cap)
        jax.device_get(run(cold))  # the first run after a compile is slow on a GPU
        t0 = time.perf_counter()
        out = jax.device_get(run(cold))
        round_s = time.perf_counter() - t0
        objective = np.asarray(out.objective)
        steps = np.asarray(out.history.lower_iterations[:, 0])  # both lower levels' Newton steps, first evaluation
        if uncapped is None:
            uncapped = objective
        order, order0 = np.argsort(objective, kind="stable"), np.argsort(uncapped, kind="stable")
        same10, same50 = (len(set(order[:n]) & set(order0[:n])) for n in (10, 50))
        p50, p90, p99 = np.percentile(steps, [50, 90, 99])
        kept = kept_starts(objective, args.keep).tolist()
        print(
            f"| {cap or f'{own} (none)'} | {compile_s:.0f} | {round_s:.3f} | {p50:.0f} / {p90:.0f} / {p99:.0f} / "
            f"{steps.max()} | {np.mean(out.lower_ok):.3f} | {kept} | {same10} | {same50} |",
            flush=True,
        )
        rows[str(cap)] = dict(round_s=round_s, kept=kept, objective=objective.tolist(), steps=steps.tolist())
    if args.out:
        Path(args.out).write_text(json.dumps(dict(scene=scene.name, starts=k, dtype=args.dtype, caps=rows)))


if __name__ == "__main__":
    main()
