"""Multi-start solves sharded over devices: every start's outcome, not just the best one.

The K initial guesses of `PlanningProblem.start_guesses` are split over a 1-D mesh of devices (axis
"starts"); each device solves its own shard through `jax.shard_map`, `chunk` starts together at a time
(`starts.map_starts`, `solve.solve_group`). With the automatic partitioner instead, the vmapped while-loops of the
solve would take one cross-device reduction per iteration (is any start still running?) and every device
would run until the slowest start of the whole batch; in `shard_map` each device's loops stop with its own
slowest start.
"""

from __future__ import annotations

import dataclasses
import functools
import time

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding
from jax.sharding import PartitionSpec as P

from .aot import compiled
from .memory import check_fits, program_sizes
from .plan import PlanningProblem, _solve, _status
from .result import STATUS_NAMES, feasible
from .screening import Screening, at_guesses, motion_capped, solve_screened, top_steps
from .solve import group_loop, home_pose
from .starts import default_chunk

AXIS = "starts"


@dataclasses.dataclass(frozen=True)
class StartsOutput:
    """Outcomes of K starts (numpy arrays with a leading axis K) and the batch timings."""

    objective: np.ndarray  # (K,) final top-level objective
    status: tuple[str, ...]  # per start: a solver status name, or "infeasible" (see PlanResult.status)
    solver_status: tuple[str, ...]  # per start: why the top-level loop stopped, feasible or not
    iterations: np.ndarray  # (K,) top-level Newton iterations
    grad_norm: np.ndarray  # (K,) final top-level gradient norm
    ik_position_error_mm: np.ndarray  # (K, keyframes)
    ik_angle_error_deg: np.ndarray  # (K, keyframes)
    min_clearance: np.ndarray  # (K,) m, smallest active sphere clearance over the trajectory
    x_top: np.ndarray  # (K, num_top) final grasps (and handover poses)
    compile_s: float  # compiling the batched solve (0 when this batch shape was compiled before)
    solve_s: float  # running it, to the last start's end (block_until_ready)
    num_devices: int
    screen_round_s: float | None = None  # a screened batch's screening round alone, within solve_s

    @property
    def success(self) -> np.ndarray:
        """(K,) bool: converged, IK within 1 mm / 1 degree and no penetration."""
        return np.array([s == "converged" for s in self.status])


def solve_starts(
    problem: PlanningProblem,
    starts: int,
    devices: list | None = None,
    chunk: int | None | str = "auto",
    screen: Screening | None = None,
) -> StartsOutput:
    """Solve `starts` initial guesses of `problem` at once, sharded over `devices` (default: all local ones).

    K is padded up to a multiple of the device count with copies of the first guess (real solves, whose
    outputs are dropped), so every device gets the same static shard shape. Each device solves its shard
    `chunk` starts at a time (together; None: the whole shard at once; "auto": `default_chunk`).
    With `screen` (and more starts than it keeps), every start first runs `screen.iterations` top-level
    iterations and only the `screen.keep` best go on (`screening`); the time then covers both rounds.
    """
    devices, chunk = _devices_and_chunk(starts, devices, chunk)
    guesses, offsets = problem.start_guesses(starts)
    cold = _cold(problem, guesses, offsets)
    round_s = None
    if screen is None or starts <= screen.keep:
        run, compile_s = _prepare(problem, None, devices, chunk, cold)
        t0 = time.perf_counter()
        out = jax.device_get(run(cold))
        solve_s = time.perf_counter() - t0
    else:
        # The kept starts use no more devices than there are of them.
        def prepare(cap, start, motion_cap):
            return _prepare(problem, cap, devices[: start[0].shape[0]], chunk, start, motion_cap)

        out, compile_s, solve_s, round_s = solve_screened(prepare, cold, screen)
    ik_mm, ik_deg = 1e3 * out.ik_position_error, np.degrees(out.ik_angle_error)
    min_clearance = out.clearance.min(axis=1)
    status = tuple(_status(int(out.status[i]), feasible(ik_mm[i], ik_deg[i], min_clearance[i])) for i in range(starts))
    return StartsOutput(
        objective=out.objective,
        status=status,
        solver_status=tuple(STATUS_NAMES[int(c)] for c in out.status),
        iterations=out.iterations,
        grad_norm=out.grad_norm,
        ik_position_error_mm=ik_mm,
        ik_angle_error_deg=ik_deg,
        min_clearance=min_clearance,
        x_top=out.x_top,
        compile_s=compile_s,
        solve_s=solve_s,
        num_devices=len(devices),
        screen_round_s=round_s,
    )


def compile_starts(
    problem: PlanningProblem, starts: int, devices: list | None = None, chunk: int | None | str = "auto"
) -> float:
    """Compile `solve_starts` for these arguments ahead of time (thread-safe: compiles may overlap); the seconds
    it took, 0 when compiled before."""
    devices, chunk = _devices_and_chunk(starts, devices, chunk)
    guesses, offsets = problem.start_guesses(starts)
    return _prepare(problem, None, devices, chunk, _cold(problem, guesses, offsets))[1]


def _devices_and_chunk(starts: int, devices, chunk):
    if starts < 1:
        raise ValueError(f"starts = {starts}: expected at least 1")
    devices = list(jax.local_devices() if devices is None else devices)
    if chunk == "auto":
        chunk = default_chunk(devices)
    if chunk is not None and chunk < 1:
        raise ValueError(f"chunk = {chunk}: expected at least 1 (or None for the whole shard)")
    return devices, chunk


def _cold(problem: PlanningProblem, guesses, offsets):
    """Start arrays (x_top0, x_pose0, x_motion0, offsets, warm) of cold starts from these guesses."""
    home = home_pose(problem.layout, problem.arrays)
    x_pose0 = jnp.broadcast_to(home, (guesses.shape[0], *home.shape))
    return guesses, x_pose0, jnp.zeros_like(offsets), offsets, False


def _prepare(problem: PlanningProblem, cap: int | None, devices, chunk, start, motion_cap: int | None = None):
    """`start`'s batch solved sharded over `devices` with the top level capped at `cap` iterations (None: the
    options' cap; traced, so both screening rounds of a shape share a program) and each trajectory at `motion_cap`
    (None: the options' cap; `screening.motion_capped`): a function that runs the compiled program on start arrays
    of `start`'s shapes (numpy or device arrays) and returns the real starts' outputs as device arrays without
    waiting for them, and the seconds compiling took (0 if cached)."""
    executable, place, compile_s = _program(problem, cap, devices, chunk, start, motion_cap)
    k = start[0].shape[0]

    def run(starts):
        out = executable(*place(starts))
        return out if out.objective.shape[0] == k else jax.tree.map(lambda a: a[:k], out)  # padded starts dropped

    return run, compile_s


def _program(problem: PlanningProblem, cap: int | None, devices, chunk, start, motion_cap: int | None = None):
    """The compiled sharded solve, a function that puts start arrays of `start`'s shapes on the devices as its
    arguments, and the seconds compiling took (0 if cached). The starts are padded up to a multiple of the device
    count with copies of the first."""
    mesh = Mesh(np.array(devices), (AXIS,))
    k = start[0].shape[0]
    padded = -(-k // len(devices)) * len(devices)
    dtype = problem.arrays.q_home.dtype
    along, replicated = NamedSharding(mesh, P(AXIS)), NamedSharding(mesh, P())
    # Put once: between a screened batch's two rounds every host operation delays the continuation.
    shared = jax.device_put((problem.arrays, problem.weights), replicated)
    cap_arg = jax.device_put(top_steps(problem.static_options, cap), replicated)

    def padded_copy(a):
        a = jnp.asarray(a)
        # Unpadded arrays skip the concatenation: between a screened batch's two rounds each eager op is host time.
        return a if padded == k else jnp.concatenate([a, jnp.repeat(a[:1], padded - k, axis=0)])

    def place(starts):
        *per_start, warm = starts
        per_start = [jax.device_put(padded_copy(a).astype(dtype), along) for a in per_start]
        return (*shared, *per_start, jax.device_put(jnp.bool_(warm), replicated), cap_arg)

    shard = padded // len(devices)
    options = motion_capped(problem.static_options, motion_cap)
    # A round's batch has a shape or a mesh of its own: it shares no program with the kept starts' continuation.
    evaluate = at_guesses(cap, True, options, min(chunk or shard, shard))
    static = (problem.levels, _named_loop(options, shard, chunk), mesh, chunk, evaluate)
    executable, compile_s = compiled(_sharded_solve, static, place(start))
    fix = "pass a smaller --chunk (solve_starts' chunk: starts solved together per device), {fitting} at most"
    check_fits(executable, devices[0], shard if chunk is None else min(chunk, shard), fix)
    return executable, place, compile_s


def _named_loop(options, shard: int, chunk: int | None):
    """`options` with the loop that "auto" picks for a shard's groups named, so that options which differ only in
    naming it share a program; unchanged where the groups of `starts.map_starts` (`chunk` starts, then the rest)
    would pick different loops."""
    group = min(chunk or shard, shard)
    loops = {group_loop(options.batch_loop, size) for size in {group, shard % group or group}}
    return options.replace(batch_loop=loops.pop()) if len(loops) == 1 else options


def starts_memory(
    problem: PlanningProblem, starts: int, devices: list | None = None, chunk: int | None | str = "auto"
) -> dict[str, int]:
    """Bytes per device that XLA's buffer assignment gives `solve_starts`' program (compiled if not yet), as
    `memory.program_sizes` reads them."""
    return program_sizes(_starts_program(problem, starts, devices, chunk))


def program_text(
    problem: PlanningProblem, starts: int, devices: list | None = None, chunk: int | None | str = "auto"
) -> str:
    """The optimized HLO of `solve_starts`' program (compiled if not yet): each instruction's `op_name` is the
    JAX name stack it came from, which a profile's kernels are attributed by."""
    return _starts_program(problem, starts, devices, chunk).as_text()


def _starts_program(problem: PlanningProblem, starts: int, devices, chunk):
    devices, chunk = _devices_and_chunk(starts, devices, chunk)
    guesses, offsets = problem.start_guesses(starts)
    return _program(problem, None, devices, chunk, _cold(problem, guesses, offsets))[0]


def _sharded_solve(levels, options, mesh: Mesh, chunk: int | None, evaluate: bool, arrays, weights, *starts):
    """`plan._solve` on every device's shard of the starts (x_top0, x_pose0, x_motion0, offsets, warm, cap)."""
    shard = functools.partial(_solve, levels, options, chunk, evaluate)
    # check_vma=False: the solver's while-loops start their carries from constants (inf, zeros), which
    # shard_map types as replicated while the loop bodies make them per-device; the shards never
    # communicate, so that check has nothing to protect here.
    along = (P(AXIS),) * 4
    batched = jax.shard_map(shard, mesh=mesh, in_specs=(P(), P(), *along, P(), P()), out_specs=P(AXIS), check_vma=False)
    return batched(arrays, weights, *starts)
