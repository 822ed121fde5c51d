"""Where a multi-start batch spends its time: device busy time, kernel launches and the costliest kernels.

For each K, top-level `line_search_trials` m and motion solver, the batch is compiled and solved once, then
solved again under `jax.profiler.trace`; the Perfetto trace is read back and summarised per top-level iteration of
the slowest start (the loop count the batch runs in lockstep). `--max-iterations` keeps the trace small. A
device busy time far below the wall time means the solve is bound by launch latency and loop control, not
by arithmetic.

    python3 benchmarks/profile_starts.py --platform gpu --dtype float32 --starts 1 64 --line-search-trials 8 \
        --motion-solver banded dense
"""

from __future__ import annotations

import argparse
import collections
import gzip
import itertools
import json
import tempfile
import time
from pathlib import Path


def device_events(trace_dir: Path) -> list[dict]:
    """Complete ('X') events on the device tracks of the Perfetto trace written under `trace_dir`."""
    (path,) = trace_dir.glob("plugins/profile/*/perfetto_trace.json.gz")
    data = json.loads(gzip.open(path).read())
    events = data["traceEvents"] if isinstance(data, dict) else data
    names = {e["pid"]: e["args"]["name"] for e in events if e.get("ph") == "M" and e.get("name") == "process_name"}
    device = {pid for pid, name in names.items() if "/device:" in name}
    return [e for e in events if e.get("ph") == "X" and e.get("pid") in device]


def busy_seconds(events: list[dict]) -> float:
    """Length of the union of the events' intervals (kernels on several streams overlap)."""
    spans = sorted((e["ts"], e["ts"] + e["dur"]) for e in events)
    total, end = 0.0, -float("inf")
    for start, stop in spans:
        if stop > end:
            total += stop - max(start, end)
            end = stop
    return total * 1e-6


def profile(problem, k: int, top: int) -> dict:
    import jax

    from jaxgrasp.planner.batch import solve_starts

    first = solve_starts(problem, k)  # compiles
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        with jax.profiler.trace(tmp, create_perfetto_trace=True):
            out = solve_starts(problem, k)
        wall = time.perf_counter() - t0
        events = device_events(Path(tmp))
    per_name = collections.defaultdict(lambda: [0, 0.0])
    for e in events:
        per_name[e["name"]][0] += 1
        per_name[e["name"]][1] += e["dur"] * 1e-6
    iterations = int(out.iterations.max())
    return dict(
        K=k,
        compile_s=first.compile_s,
        solve_s=first.solve_s,  # untraced: the profiler slows the host side down
        wall_traced_s=wall,
        device_busy_s=busy_seconds(events),
        kernels=len(events),
        top_iterations_max=iterations,
        top_iterations_median=float(sorted(out.iterations)[len(out.iterations) // 2]),
        kernels_per_iteration=len(events) / max(iterations, 1),
        successes=int(out.success.sum()),
        objectives=[float(f) for f in out.objective],
        costliest=sorted(([n, c, s] for n, (c, s) in per_name.items()), key=lambda r: -r[2])[:top],
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default="ur5_pick_place", help="bundled scene name or .toml path")
    parser.add_argument("--starts", type=int, nargs="+", default=[1, 64])
    parser.add_argument("--line-search-trials", type=int, nargs="+", default=[1])
    parser.add_argument("--motion-solver", nargs="+", choices=("banded", "dense"), default=["banded"])
    parser.add_argument("--dtype", choices=("float32", "float64"), default="float32")
    parser.add_argument("--platform", choices=("cpu", "gpu"), default=None)
    parser.add_argument("--steps", type=int, default=None, help="n (default: the scene's own)")
    parser.add_argument(
        "--max-iterations", type=int, default=5, help="top-level iterations (few: a trace holds every kernel)"
    )
    parser.add_argument("--top", type=int, default=8, help="kernels listed per run")
    parser.add_argument("--out", default=None, help="write the rows as JSON here")
    args = parser.parse_args()
    import jax

    if args.platform:
        jax.config.update("jax_platforms", {"cpu": "cpu", "gpu": "cuda"}[args.platform])
    jax.config.update("jax_enable_x64", args.dtype == "float64")
    from jaxgrasp.bench import BenchSettings, bench_problem, load_suite
    from jaxgrasp.scene import with_steps

    (scene,) = load_suite([args.scene], 0, args.steps)
    if args.steps is not None:
        scene = with_steps(scene, args.steps)
    rows = []
    for m, solver in itertools.product(args.line_search_trials, args.motion_solver):
        settings = BenchSettings(
            tuple(args.starts), max_iterations=args.max_iterations, line_search_trials=m, motion_solver=solver
        )
        problem = bench_problem(scene, settings)
        for k in args.starts:
            row = dict(line_search_trials=m, motion_solver=solver, **profile(problem, k, args.top))
            rows.append(row)
            print(
                f"m={m} {solver} K={k}: solve {row['solve_s']:.3f} s (compile {row['compile_s']:.1f} s), device busy "
                f"{row['device_busy_s']:.3f} s of {row['wall_traced_s']:.3f} s traced, {row['kernels']} kernels "
                f"({row['kernels_per_iteration']:.0f} per top-level iteration, {row['top_iterations_max']} "
                f"iterations), {row['successes']}/{k} succeeded, best objective {min(row['objectives']):.7g}",
                flush=True,
            )
            for name, count, seconds in row["costliest"]:
                print(f"    {seconds:8.4f} s {count:7d}x  {name[:100]}")
    if args.out:
        Path(args.out).write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
