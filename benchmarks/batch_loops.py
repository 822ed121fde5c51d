"""Flat against nested batch loops (and line-search trials), side by side in one process: the same starts,
the same device.

Every (loop, trials, K) batch is compiled first, several at once in threads (the compiles take minutes on a GPU and
overlap well), then the batches are solved one after the other, each `--repeats` times, so no timed solve
shares the device with a compile or another solve. Prints one line per batch, with the device memory XLA
assigns its program, and, with `--out`, writes the rows as JSON. `--repeats 0` only compiles: the memory of
each K, to size a batch before a device is at hand. `--timing-lock PATH` holds an exclusive lock on PATH while
solving, so that runs started at once (other builds of the library, other XLA flags) compile together and time
alone.

    python3 benchmarks/batch_loops.py --platform gpu --dtype float32 --starts 1 64 1024 --loops flat nested
    python3 benchmarks/batch_loops.py --platform gpu --loops flat --starts 1024 --line-search-trials 1 8
    python3 benchmarks/batch_loops.py --platform gpu --loops flat --starts 1024 --system-shares 0.125 \
        --lower-shares 1 0.5
    python3 benchmarks/batch_loops.py --platform gpu --loops flat --starts 1024 --gather-widths 1 2 3
    python3 benchmarks/batch_loops.py --platform gpu --loops flat --starts 1024 --motion-hessians gauss_newton exact
"""

from __future__ import annotations

import argparse
import concurrent.futures
import contextlib
import dataclasses
import fcntl
import itertools
import json
import statistics
import time
from pathlib import Path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default="ur5_pick_place", help="bundled scene name or .toml path")
    parser.add_argument("--starts", type=int, nargs="+", default=[1, 64])
    parser.add_argument("--loops", nargs="+", choices=("flat", "nested"), default=["flat", "nested"])
    parser.add_argument(
        "--nested-starts", type=int, nargs="+", default=None, help="K for the nested loop (default: --starts)"
    )
    parser.add_argument("--dtype", choices=("float32", "float64"), default="float32")
    parser.add_argument("--platform", choices=("cpu", "gpu"), default=None)
    parser.add_argument("--steps", type=int, default=None, help="n (default: the scene's own)")
    parser.add_argument("--max-iterations", type=int, default=None, help="top-level cap (default: the scene's)")
    parser.add_argument(
        "--system-quorum", type=float, default=0.0, help="flat loop: waiting share before top-level systems run"
    )
    parser.add_argument(
        "--system-shares",
        type=float,
        nargs="+",
        default=[None],
        help="flat loop: top-level systems per loop iteration as a share of the starts, one batch of each "
        "(default: the scene's)",
    )
    parser.add_argument(
        "--lower-shares",
        type=float,
        nargs="+",
        default=[None],
        help="flat loop: lower-level rounds per loop iteration as a share of the lanes, one batch of each "
        "(default: the scene's)",
    )
    parser.add_argument(
        "--gather-widths",
        type=int,
        nargs="+",
        default=[None],
        help="flat loop: batch widths per gathered piece, one batch of each (default: the scene's)",
    )
    parser.add_argument(
        "--line-search-trials",
        type=int,
        nargs="+",
        default=[None],
        help="top level's step sizes per round, one batch of each (default: the device's)",
    )
    parser.add_argument(
        "--motion-hessians",
        nargs="+",
        choices=("exact", "gauss_newton"),
        default=[None],
        help="the motion level's Newton blocks, one batch of each (default: the scene's)",
    )
    parser.add_argument(
        "--repeats", type=int, default=3, help="timed solves per batch (the median is reported); 0: compile only"
    )
    parser.add_argument(
        "--repeat-seconds",
        type=float,
        default=float("inf"),
        help="no further repeat of a batch once its solves took this long (the big batches of a short device call)",
    )
    parser.add_argument("--motion-solver", choices=("banded", "dense"), default=None, help="default: the device's")
    parser.add_argument(
        "--chunk", type=int, default=None, help="starts solved together per device; 0: all (default: the device's)"
    )
    parser.add_argument(
        "--contact-rows", type=int, default=None, help="motion Gauss-Newton rows per chunk (default: the device's)"
    )
    parser.add_argument("--jobs", type=int, default=4, help="compiles at once")
    parser.add_argument("--out", default=None, help="write the rows as JSON here")
    parser.add_argument("--timing-lock", default=None, help="solve only while holding an exclusive lock on this file")
    args = parser.parse_args()
    import jax

    if args.platform:
        jax.config.update("jax_platforms", {"cpu": "cpu", "gpu": "cuda"}[args.platform])
    jax.config.update("jax_enable_x64", args.dtype == "float64")
    import numpy as np

    from jaxgrasp.bench import BenchSettings, bench_problem, load_suite
    from jaxgrasp.planner.batch import compile_starts, solve_starts, starts_memory
    from jaxgrasp.scene import with_steps

    (scene,) = load_suite([args.scene], 0, args.steps)
    if args.steps is not None:
        scene = with_steps(scene, args.steps)
    # The quorum through the scene's solver table, which the bench's own options read.
    scene = dataclasses.replace(scene, solver={**scene.solver, "system_quorum": args.system_quorum})
    # A variant is (loop, line-search trials, motion Hessian, system share, lower share, gather widths); each is
    # one problem, compiled for each of its K. The shares and widths are the flat loop's.
    shares = list(itertools.product(args.system_shares, args.lower_shares, args.gather_widths))
    variants = [
        (loop, trials, hessian, *(share if loop == "flat" else (None, None, None)))
        for loop, trials, hessian, share in itertools.product(
            args.loops, args.line_search_trials, args.motion_hessians, shares
        )
    ]
    variants = list(dict.fromkeys(variants))
    problems = {}
    for variant in variants:
        loop, trials, hessian, system_share, lower_share, widths = variant
        solver = dict(scene.solver)
        for name, share in (("system_share", system_share), ("lower_share", lower_share), ("gather_widths", widths)):
            if share is not None:
                solver[name] = share
        problems[variant] = bench_problem(
            dataclasses.replace(scene, solver=solver),
            BenchSettings(
                tuple(args.starts),
                max_iterations=args.max_iterations,
                line_search_trials=trials,
                motion_solver=args.motion_solver,
                motion_hessian=hessian,
                batch_loop=loop,
                contact_rows=args.contact_rows,
            ),
        )
    chunk = "auto" if args.chunk is None else (args.chunk or None)
    nested_starts = args.starts if args.nested_starts is None else args.nested_starts
    # Smallest batches first, so that a run cut short still has its side-by-side pairs.
    batches = sorted(
        (
            (variant, k)
            for variant, k in itertools.product(variants, sorted(set(args.starts) | set(nested_starts)))
            if k in (nested_starts if variant[0] == "nested" else args.starts)
        ),
        key=lambda b: b[1],
    )

    def compile_batch(batch):
        # A batch that cannot be built (too large for the device, or out of memory while XLA autotunes it beside
        # other compiles) is reported and left out; the others still run.
        try:
            return compile_starts(problems[batch[0]], batch[1], chunk=chunk)
        except (jax.errors.JaxRuntimeError, ValueError) as error:
            print(f"{_label(batch[0])} K={batch[1]}: left out, {str(error).splitlines()[0]}", flush=True)
            return None

    t0 = time.perf_counter()
    with concurrent.futures.ThreadPoolExecutor(args.jobs) as pool:
        compile_s = dict(zip(batches, pool.map(compile_batch, batches), strict=True))
    batches = [b for b in batches if compile_s[b] is not None]
    print(f"compiled {len(batches)} batches in {time.perf_counter() - t0:.0f} s", flush=True)
    memory = {(v, k): starts_memory(problems[v], k, chunk=chunk) for v, k in batches}  # compiled above
    for v, k in batches:
        m = memory[v, k]
        print(
            f"{_label(v)} K={k}: device memory {m['temp'] / 2**20:.1f} MiB temporaries, "
            f"{(m['argument'] + m['output']) / 2**20:.2f} MiB arguments and outputs",
            flush=True,
        )
    if args.repeats == 0:
        if args.out:
            rows = [dict(loop=v[0], K=k, compile_s=compile_s[v, k], memory=memory[v, k]) for v, k in batches]
            Path(args.out).write_text(json.dumps(rows, indent=1))
        return
    with _locked(args.timing_lock):
        rows = []
        for v, k in batches:
            runs = []
            while len(runs) < args.repeats and sum(r.solve_s for r in runs) < args.repeat_seconds:
                runs.append(solve_starts(problems[v], k, chunk=chunk))
            out = runs[0]
            walls = [r.solve_s for r in runs]
            row = dict(
                loop=v[0],
                variant=_label(v),
                K=k,
                wall_s=statistics.median(walls),
                walls_s=walls,
                compile_s=compile_s[v, k],
                memory=memory[v, k],
                successes=int(out.success.sum()),
                iterations_median=float(np.median(out.iterations)),
                iterations_max=int(out.iterations.max()),
                best_objective=float(np.min(np.where(out.success, out.objective, np.inf))),
                objectives=[float(f) for f in out.objective],
                statuses=list(out.status),
                options={
                    name: getattr(problems[v].options, name)
                    for name in (
                        "line_search_trials",
                        "motion_solver",
                        "motion_hessian",
                        "batch_loop",
                        "system_quorum",
                        "system_share",
                        "lower_share",
                        "gather_widths",
                        "contact_rows",
                        "max_iterations",
                    )
                },
                device=jax.devices()[0].device_kind,
                chunk=chunk,
                dtype=args.dtype,
            )
            rows.append(row)
            print(
                f"{_label(v)} K={k}: {row['wall_s']:.3f} s median of {len(walls)} "
                f"({', '.join(f'{w:.3f}' for w in walls)}), compile {row['compile_s']:.0f} s, "
                f"{row['successes']}/{k} succeeded, top-level iterations median {row['iterations_median']:.0f} "
                f"max {row['iterations_max']}, best objective {row['best_objective']:.7g}",
                flush=True,
            )
            if args.out:  # after every batch, so that a run cut short keeps its finished rows
                Path(args.out).write_text(json.dumps(rows, indent=1))
    for v in variants:
        base = next((r["wall_s"] for r in rows if r["variant"] == _label(v) and r["K"] == 1), None)
        for r in rows:
            if r["variant"] == _label(v) and base:
                print(f"{_label(v)} K={r['K']}: {r['wall_s'] / base:.2f} x its K = 1")


@contextlib.contextmanager
def _locked(path: str | None):
    """An exclusive lock on the file `path` while the block runs (none without a path)."""
    if path is None:
        yield
        return
    with open(path, "a") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        yield


def _label(variant) -> str:
    loop, trials, hessian, system_share, lower_share, widths = variant
    label = loop + ("" if trials is None else f" trials={trials}")
    label += "" if hessian is None else f" motion_hessian={hessian}"
    label += "" if system_share is None else f" system_share={system_share:g}"
    label += "" if lower_share is None else f" lower_share={lower_share:g}"
    return label + ("" if widths is None else f" gather_widths={widths}")


if __name__ == "__main__":
    main()
