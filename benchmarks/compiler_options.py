"""One start's solve compiled under two sets of XLA compiler options in one process, then timed alternately.

Runs in separate processes, one after the other, drift with whatever else the machine runs: on the 2-core CI
machine that once showed a 40% gain which, timed alternately in one process, was none (benchmarks/RESULTS.md,
session 47). The first set is XLA's defaults; each `--option NAME=VALUE` goes into the second (booleans as
true/false, integers as digits).

    python3 benchmarks/compiler_options.py --option xla_cpu_use_fusion_emitters=false --repeats 15
"""

from __future__ import annotations

import argparse
import functools
import json
import statistics
import time

import jax
import jax.numpy as jnp


def parse_option(text: str) -> tuple[str, bool | int | str]:
    name, _, value = text.partition("=")
    if not name or not value:
        raise argparse.ArgumentTypeError(f"--option {text!r}: expected NAME=VALUE")
    parsed = {"true": True, "false": False}.get(value.lower(), int(value) if value.isdigit() else value)
    return name, parsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], epilog=__doc__.split("\n\n")[-1])
    parser.add_argument("--scene", default="assets/scenes/ur5_pick_place.toml")
    parser.add_argument("--option", type=parse_option, action="append", required=True, help="NAME=VALUE")
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--out", default=None, help="write the times as JSON here")
    args = parser.parse_args()

    from jaxgrasp import PlanningProblem
    from jaxgrasp.planner.aot import full_precision
    from jaxgrasp.planner.plan import _solve
    from jaxgrasp.planner.screening import top_steps

    problem = PlanningProblem(args.scene)
    x_top0, x_pose0, x_motion0, offsets, warm = problem._starts(1, None, None)
    dtype = problem.arrays.q_home.dtype
    starts = [jnp.asarray(a).astype(dtype) for a in (x_top0, x_pose0, x_motion0, offsets)]
    solve_args = (problem.arrays, problem.weights, *starts, jnp.bool_(warm), top_steps(problem.static_options, None))
    # The one-start program of `PlanningProblem.solve` on this device (nested loop, the group all at once).
    static = (problem.levels, problem.static_options.replace(batch_loop="nested"), None)
    lowered = jax.jit(full_precision(functools.partial(_solve, *static))).lower(*solve_args)
    sets = {"defaults": None, "options": dict(args.option)}
    programs, compile_s = {}, {}
    for name, options in sets.items():
        t0 = time.perf_counter()
        programs[name] = lowered.compile(compiler_options=options)
        compile_s[name] = time.perf_counter() - t0
        jax.block_until_ready(programs[name](*solve_args))  # a program's first run is slow (RESULTS.md, session 43)
    times = {name: [] for name in programs}
    objective = {}
    for _ in range(args.repeats):
        for name, program in programs.items():
            t0 = time.perf_counter()
            out = jax.block_until_ready(program(*solve_args))
            times[name].append(time.perf_counter() - t0)
            objective[name] = float(out.objective[0])
    rows = {
        name: dict(
            options=sets[name],
            compile_s=compile_s[name],
            median_s=statistics.median(times[name]),
            min_s=min(times[name]),
            objective=objective[name],
            times_s=times[name],
        )
        for name in programs
    }
    for name, row in rows.items():
        print(
            f"{name:9s} compile {row['compile_s']:6.1f} s  solve median {row['median_s']:.4f} s"
            f"  fastest {row['min_s']:.4f} s  objective {row['objective']:.10f}  {row['options'] or ''}"
        )
    if args.out:
        with open(args.out, "w") as f:
            json.dump(dict(scene=args.scene, repeats=args.repeats, device=jax.devices()[0].device_kind, rows=rows), f)


if __name__ == "__main__":
    main()
