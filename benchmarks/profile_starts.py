"""Where a multi-start batch spends its time: device busy time, kernel launches, the costliest kernels, and the
device time of each piece of the solver (the `jax.named_scope`s of the flat loop: `flat_top_system`,
`flat_round_motion`, ...).

For each K, top-level `line_search_trials` m and motion solver, the batch is compiled and solved once, then
solved again under `jax.profiler.trace`; the Perfetto trace is read back and summarised per top-level iteration of
the slowest start. Each kernel is attributed to the solver piece in its HLO instruction's `op_name` (read from the
compiled program's text), and the chain of solver scopes below it (`level_sensitivities`, `level_exact_blocks`,
...) with the operation breaks the costliest pieces down. `--max-iterations` (default: the scene's own cap) keeps
a trace small. A device busy time far below
the wall time means the solve is bound by launch latency and loop control, not by arithmetic.

    python3 benchmarks/profile_starts.py --platform gpu --dtype float32 --starts 1 64 --line-search-trials 8 \
        --motion-solver banded dense --max-iterations 5
    python3 benchmarks/profile_starts.py --platform gpu --dtype float32 --starts 1 1024 --line-search-trials 1 \
        --motion-solver dense --batch-loop flat --gather-widths 3 --contact-rows 64
"""

from __future__ import annotations

import argparse
import collections
import gzip
import itertools
import json
import re
import tempfile
import time
from pathlib import Path
from typing import NamedTuple

import numpy as np

# The solver's scopes: `flat_` for the pieces of the flat loop (`multilevel.flat`; a kernel outside every one is
# loop control), `plan_` for the planner's own pieces around it (the cold start's keyframes, the diagnostics),
# `level_solve_` for a level's Newton loop (nested loops), `level_` for the parts of a level's Newton system.
_SCOPE = re.compile(r"\b(?:flat|plan|level)_\w+")
_NAME = re.compile(r"^\s*(ROOT\s+)?%([\w.\-]+) = ")
_HEADER = re.compile(r"^(?:ENTRY\s+)?%([\w.\-]+) ")
_OP_NAME = re.compile(r'op_name="([^"]*)"')
_CALLS = re.compile(r"calls=%([\w.\-]+)")


def device_events(trace_dir: Path) -> list[dict]:
    """Complete ('X') events on the device tracks of the Perfetto trace written under `trace_dir`; on a CPU,
    which has no device track, the host's events of XLA's compiled instructions (they name an `hlo_op`)."""
    (path,) = trace_dir.glob("plugins/profile/*/perfetto_trace.json.gz")
    data = json.loads(gzip.open(path).read())
    events = data["traceEvents"] if isinstance(data, dict) else data
    names = {e["pid"]: e["args"]["name"] for e in events if e.get("ph") == "M" and e.get("name") == "process_name"}
    device = {pid for pid, name in names.items() if "/device:" in name}
    if device:
        return [e for e in events if e.get("ph") == "X" and e.get("pid") in device]
    return [e for e in events if e.get("ph") == "X" and "hlo_op" in e.get("args", {})]


def _op_name(event: dict, names: dict[str, str]) -> str | None:
    """The name stack of the HLO instruction an event ran: its own `name` argument where the trace gives one, else
    looked up by its `hlo_op` argument, else by the kernel's name (kernels inside a command buffer, a CUDA graph,
    carry only the buffer's `hlo_op`)."""
    args = event.get("args", {})
    if "/" in args.get("name", ""):
        return args["name"]
    return names.get(args.get("hlo_op", "")) or names.get(event["name"])


def busy_seconds(events: list[dict]) -> float:
    """Length of the union of the events' intervals (kernels on several streams overlap)."""
    spans = sorted((e["ts"], e["ts"] + e["dur"]) for e in events)
    total, end = 0.0, -float("inf")
    for start, stop in spans:
        if stop > end:
            total += stop - max(start, end)
            end = stop
    return total * 1e-6


def op_names(hlo_text: str) -> dict[str, str]:
    """HLO instruction name -> its `op_name` (the JAX name stack), from a compiled program's text. A fusion
    without one of its own takes its fused computation's root's."""
    own, calls, roots = {}, {}, {}
    computation = None
    for line in hlo_text.splitlines():
        match = _NAME.match(line)
        if not match:
            if head := _HEADER.match(line):
                computation = head.group(1)
            continue
        root, name = match.groups()
        if op_name := _OP_NAME.search(line):
            own[name] = op_name.group(1)
            if root and computation:
                roots[computation] = op_name.group(1)
        if called := _CALLS.search(line):
            calls[name] = called.group(1)
    for name, called in calls.items():
        if name not in own and called in roots:
            own[name] = roots[called]
    # A GPU kernel is named after its fusion with the dots as underscores (`input_scatter_fusion_154`).
    return {**{name.replace(".", "_"): op for name, op in own.items()}, **own}


def self_seconds(events: list[dict]) -> list[float]:
    """Each event's duration less its children's on the same track (a CPU's conditional and while events hold
    their branches' and bodies'; a GPU's kernels hold none), so that sums over events count each moment once."""
    own = [e["dur"] for e in events]
    track = [(e["pid"], e["tid"]) for e in events]
    order = sorted(range(len(events)), key=lambda i: (track[i], events[i]["ts"], -events[i]["dur"]))
    stack: list[int] = []
    for i in order:
        while stack and (
            track[stack[-1]] != track[i] or events[stack[-1]]["ts"] + events[stack[-1]]["dur"] <= events[i]["ts"]
        ):
            stack.pop()
        if stack:
            own[stack[-1]] -= events[i]["dur"]
        stack.append(i)
    return [1e-6 * max(d, 0) for d in own]


def scope_of(op_name: str) -> tuple[str, str]:
    """The solver piece of a name stack, and the chain of every solver scope in it (`flat_*`, `level_*`) with the
    operation at its end (`flat_top_system/level_sensitivities/level_exact_blocks/dot_general`). The piece is
    the flat loop's or the planner's scope (`flat_round_motion`, `plan_cold_start`; transformations wrap a scope's
    name: `vmap(flat_round_motion)`), else the innermost level solve's (`level_solve_motion`, nested loops)."""
    parts = op_name.split("/")
    scopes = list(dict.fromkeys(m.group(0) for part in parts for m in _SCOPE.finditer(part)))
    flat = [scope for scope in scopes if scope.startswith(("flat_", "plan_"))]
    nested = [scope for scope in scopes if scope.startswith("level_solve_")]
    if not (flat or nested):
        return "(loop control)", "(loop control)/" + parts[-1]
    return (flat[0] if flat else nested[-1]), "/".join([*scopes, parts[-1]])


def scope_times(events: list[dict], names: dict[str, str]) -> tuple[dict, dict]:
    """Device seconds and kernel counts per solver piece, and per chain of solver scopes and operation."""
    coarse = collections.defaultdict(lambda: [0, 0.0])
    fine = collections.defaultdict(lambda: [0, 0.0])
    for e, seconds in zip(events, self_seconds(events), strict=True):
        top, detail = scope_of(_op_name(e, names) or "")
        for table, key in ((coarse, top), (fine, detail)):
            table[key][0] += 1
            table[key][1] += seconds
    return coarse, fine


def _rows(table: dict, top: int | None = None) -> list[list]:
    rows = sorted(([name, count, seconds] for name, (count, seconds) in table.items()), key=lambda r: -r[2])
    return rows if top is None else rows[:top]


class _Round(NamedTuple):
    objective: np.ndarray
    iterations: np.ndarray
    success: None  # a round stopped by its cap is not judged
    compile_s: float
    solve_s: float


def _solver(problem, k: int, screen_round: int | None):
    """solve() -> the batch's outputs: `solve_starts`, or with `screen_round` only the first round of a screened
    batch (every start capped at that many top-level iterations; the full solve's program, the cap traced). The
    kept starts' continuation is left out: a few starts' solve, timed apart before (one start, about 0.07 s)."""
    import jax

    from jaxgrasp.planner.batch import _cold, _devices_and_chunk, _prepare, solve_starts

    if screen_round is None:
        return lambda: solve_starts(problem, k)
    devices, chunk = _devices_and_chunk(k, None, "auto")
    cold = _cold(problem, *problem.start_guesses(k))
    run, compile_s = _prepare(problem, screen_round, devices, chunk, cold)

    def solve():
        t0 = time.perf_counter()
        out = jax.device_get(run(cold))
        return _Round(out.objective, out.iterations, None, compile_s, time.perf_counter() - t0)

    return solve


def profile(problem, k: int, top: int, out_dir: Path | None = None, screen_round: int | None = None) -> dict:
    """One batch's row (`screen_round`: its screening round alone, `_solver`)."""
    import jax

    from jaxgrasp.planner.batch import program_text

    solve = _solver(problem, k, screen_round)
    first = solve()  # the first solve after a compile is slower than the next ones
    timed = solve()
    text = program_text(problem, k)
    names = op_names(text)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        with jax.profiler.trace(tmp, create_perfetto_trace=True):
            out = solve()
        wall = time.perf_counter() - t0
        events = device_events(Path(tmp))
    per_name = collections.defaultdict(lambda: [0, 0.0])
    for e, seconds in zip(events, self_seconds(events), strict=True):
        per_name[e["name"]][0] += 1
        per_name[e["name"]][1] += seconds
    coarse, fine = scope_times(events, names)
    if out_dir is not None:  # what the attribution read, to redo it elsewhere
        (out_dir / f"program_K{k}.hlo.txt.gz").write_bytes(gzip.compress(text.encode()))
        kernels = collections.Counter(e.get("args", {}).get("hlo_op", e["name"]) for e in events)
        (out_dir / f"kernels_K{k}.json").write_text(
            json.dumps(
                {"per_kernel": _rows(per_name), "hlo_ops": kernels, "args_sample": [e.get("args") for e in events[:20]]}
            )
        )
    iterations = int(out.iterations.max())
    return dict(
        K=k,
        compile_s=first.compile_s,
        first_solve_s=first.solve_s,
        solve_s=timed.solve_s,  # untraced: the profiler slows the host side down
        wall_traced_s=wall,
        device_busy_s=busy_seconds(events),
        kernels=len(events),
        top_iterations_max=iterations,
        top_iterations_median=float(sorted(out.iterations)[len(out.iterations) // 2]),
        kernels_per_iteration=len(events) / max(iterations, 1),
        successes=None if out.success is None else int(out.success.sum()),
        objectives=[float(f) for f in out.objective],
        costliest=_rows(per_name, top),
        scopes=_rows(coarse),
        scope_details=_rows(fine, 4 * top),
        unattributed_kernels=sum(1 for e in events if _op_name(e, names) is None),
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default="ur5_pick_place", help="bundled scene name or .toml path")
    parser.add_argument("--starts", type=int, nargs="+", default=[1, 64])
    parser.add_argument("--line-search-trials", type=int, nargs="+", default=[1])
    parser.add_argument("--motion-solver", nargs="+", choices=("banded", "dense"), default=["banded"])
    parser.add_argument("--batch-loop", choices=("auto", "flat", "nested"), default=None)
    parser.add_argument("--gather-widths", type=int, default=None, help="the flat loop's batch widths")
    parser.add_argument("--contact-rows", type=int, default=None, help="the motion level's gathered rows")
    parser.add_argument("--dtype", choices=("float32", "float64"), default="float32")
    parser.add_argument("--platform", choices=("cpu", "gpu"), default=None)
    parser.add_argument("--steps", type=int, default=None, help="n (default: the scene's own)")
    parser.add_argument(
        "--max-iterations",
        type=int,
        default=None,
        help="top-level cap (default: the scene's; a trace holds each kernel)",
    )
    parser.add_argument(
        "--screen-round",
        type=int,
        default=None,
        metavar="ITERATIONS",
        help="profile only the first round of a screened batch (jaxgrasp bench --screen ITERATIONS:KEEP)",
    )
    parser.add_argument("--top", type=int, default=8, help="kernels listed per run")
    parser.add_argument("--out", default=None, help="write the rows as JSON here")
    parser.add_argument(
        "--dump", type=Path, default=None, help="write each program's HLO text and kernel counts into this folder"
    )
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
            tuple(args.starts),
            max_iterations=args.max_iterations,
            line_search_trials=m,
            motion_solver=solver,
            batch_loop=args.batch_loop,
            gather_widths=args.gather_widths,
            contact_rows=args.contact_rows,
        )
        problem = bench_problem(scene, settings)
        for k in args.starts:
            row = profile(problem, k, args.top, args.dump, args.screen_round)
            row = dict(line_search_trials=m, motion_solver=solver, screen_round=args.screen_round, **row)
            rows.append(row)
            print(
                f"m={m} {solver} K={k}: solve {row['solve_s']:.3f} s (first {row['first_solve_s']:.3f} s, compile "
                f"{row['compile_s']:.1f} s), device busy "
                f"{row['device_busy_s']:.3f} s of {row['wall_traced_s']:.3f} s traced, {row['kernels']} kernels "
                f"({row['kernels_per_iteration']:.0f} per top-level iteration, {row['top_iterations_max']} "
                f"iterations), {row['successes']}/{k} succeeded, best objective {min(row['objectives']):.7g}",
                flush=True,
            )
            for name, count, seconds in row["costliest"]:
                print(f"    {seconds:8.4f} s {count:7d}x  {name[:100]}")
            print(f"  per solver scope ({row['unattributed_kernels']} kernels without an HLO name):")
            for name, count, seconds in row["scopes"]:
                print(f"    {seconds:8.4f} s {count:7d}x  {name}")
            for name, count, seconds in row["scope_details"]:
                print(f"      {seconds:8.4f} s {count:7d}x  {name[:140]}")
            if args.out:  # after every batch, so that a run cut short keeps its finished rows
                Path(args.out).write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
