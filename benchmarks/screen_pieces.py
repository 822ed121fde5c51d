"""Where a screened batch's time goes: its screening round and its kept starts' continuation, each timed alone
and then in turn as `--screen` runs them.

A screened batch (`jaxgrasp bench --screen ITERATIONS:KEEP`) runs two programs: the round, K starts capped at
ITERATIONS top-level iterations, and the continuation, the KEEP kept starts warm-started from where the round left
them. It times each alone, then both in turn with the host's work between them ("prepare": the kept starts
picked and their arrays gathered; until session 48 also the continuation's program looked up and checked against
the device's memory). That is how the screened batch's missing 0.5 s on a GPU was found: not in either program but
in the prepare, where XLA's memory analysis was read again before every run (benchmarks/RESULTS.md, session 45).

Both programs compile at once in two threads; `jaxgrasp bench --screen` compiles them one after the other. That
saved no time (405 s at once on an H200, against session 43's 407 s one after the other on another H200), so the
bench keeps its order. On a CPU each is a loop over the one-start program, compiled for its own number of
starts.

    python3 benchmarks/screen_pieces.py --platform gpu --dtype float32 --starts 1024 --screen 0:2 --repeats 4
"""

from __future__ import annotations

import argparse
import concurrent.futures
import json
import statistics
import time
from pathlib import Path


def _timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default="ur5_pick_place", help="bundled scene name or .toml path")
    parser.add_argument("--starts", type=int, default=1024)
    parser.add_argument("--screen", default="0:2", metavar="ITERATIONS:KEEP")
    parser.add_argument("--steps", type=int, default=None, help="n (default: the scene's own)")
    parser.add_argument("--dtype", choices=("float32", "float64"), default="float32")
    parser.add_argument("--platform", choices=("cpu", "gpu"), default=None)
    parser.add_argument("--repeats", type=int, default=4)
    parser.add_argument("--out", default=None, help="write the timings as JSON here")
    args = parser.parse_args()
    import jax

    if args.platform:
        jax.config.update("jax_platforms", {"cpu": "cpu", "gpu": "cuda"}[args.platform])
    jax.config.update("jax_enable_x64", args.dtype == "float64")
    from jaxgrasp.bench import BenchSettings, bench_problem, load_suite
    from jaxgrasp.planner import Screening
    from jaxgrasp.planner.batch import _cold, _devices_and_chunk, _prepare
    from jaxgrasp.planner.screening import RANKED, continuation_starts

    screen = Screening.parse(args.screen)
    k = args.starts
    (scene,) = load_suite([args.scene], 0, args.steps)
    problem = bench_problem(scene, BenchSettings((k,)))
    devices, chunk = _devices_and_chunk(k, None, "auto")
    cold = _cold(problem, *problem.start_guesses(k))
    placeholder = (*(a[: screen.keep] for a in cold[:4]), False)
    keep_devices = devices[: screen.keep]  # as solve_starts gives the continuation

    t0 = time.perf_counter()
    with concurrent.futures.ThreadPoolExecutor(2) as pool:
        round_job = pool.submit(_prepare, problem, screen.iterations, devices, chunk, cold, screen.motion_iterations)
        continuation_job = pool.submit(_prepare, problem, None, keep_devices, chunk, placeholder)
        (first_round, round_compile), (continuation, continuation_compile) = (
            round_job.result(),
            continuation_job.result(),
        )
    print(
        f"compiled in {time.perf_counter() - t0:.1f} s (round {round_compile:.1f} s, continuation "
        f"{continuation_compile:.1f} s, at once) on {jax.devices()[0].device_kind}",
        flush=True,
    )

    def round_():
        return jax.device_get(first_round(cold))

    screened, first_s = _timed(round_)
    kept, warm = continuation_starts(screened, screen.keep)
    _, continuation_first_s = _timed(lambda: jax.device_get(continuation(warm)))
    alone = dict(
        round=[_timed(round_)[1] for _ in range(args.repeats)],
        continuation=[_timed(lambda: jax.device_get(continuation(warm)))[1] for _ in range(args.repeats)],
    )
    in_turn = []  # as `screening.solve_screened` runs them
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        out = first_round(cold)
        ranked = out._replace(**jax.device_get({name: getattr(out, name) for name in RANKED}))
        t1 = time.perf_counter()
        kept, warm = continuation_starts(ranked, screen.keep)
        t2 = time.perf_counter()
        continued = continuation(warm)
        jax.device_get(out)
        continued = jax.device_get(continued)
        t3 = time.perf_counter()
        in_turn.append(dict(round=t1 - t0, prepare=t2 - t1, continuation=t3 - t2))
    row = dict(
        scene=scene.name,
        K=k,
        screen=str(screen),
        dtype=args.dtype,
        device_kind=jax.devices()[0].device_kind,
        compile_s=dict(round=round_compile, continuation=continuation_compile),
        first_s=dict(round=first_s, continuation=continuation_first_s),
        alone_s=alone,
        in_turn_s=in_turn,
        kept_iterations=[int(i) for i in continued.iterations],
    )
    print(f"first runs: round {first_s:.3f} s, continuation {continuation_first_s:.3f} s")
    for name, times in alone.items():
        print(f"{name} alone: median {statistics.median(times):.3f} s of {', '.join(f'{t:.3f}' for t in times)}")
    for name in ("round", "prepare", "continuation"):
        times = [run[name] for run in in_turn]
        print(f"{name} in turn: median {statistics.median(times):.3f} s of {', '.join(f'{t:.3f}' for t in times)}")
    print(f"kept starts' continued iterations: {row['kept_iterations']}")
    if args.out:
        Path(args.out).write_text(json.dumps(row, indent=1))


if __name__ == "__main__":
    main()
