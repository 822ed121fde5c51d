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
import time

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding
from jax.sharding import PartitionSpec as P

from .aot import compiled
from .plan import PlanningProblem, _status
from .result import STATUS_NAMES, feasible
from .solve import cold_lower_start, home_pose, solve_group
from .starts import default_chunk, map_starts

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

    @property
    def success(self) -> np.ndarray:
        """(K,) bool: converged, IK within 1 mm / 1 degree and no penetration."""
        return np.array([s == "converged" for s in self.status])


def solve_starts(
    problem: PlanningProblem, starts: int, devices: list | None = None, chunk: int | None | str = "auto"
) -> StartsOutput:
    """Solve `starts` initial guesses of `problem` at once, sharded over `devices` (default: all local ones).

    K is padded up to a multiple of the device count with copies of the first guess (real solves, whose
    outputs are dropped), so every device gets the same static shard shape. Each device solves its shard
    `chunk` starts at a time (together; None: the whole shard at once; "auto": `default_chunk`).
    """
    devices, static, args = _starts_args(problem, starts, devices, chunk)
    executable, compile_s = compiled(_sharded_solve, static, args)
    t0 = time.perf_counter()
    out = jax.block_until_ready(executable(*args))
    solve_s = time.perf_counter() - t0
    out = jax.tree.map(lambda a: np.asarray(a)[:starts], out)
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
    )


def compile_starts(
    problem: PlanningProblem, starts: int, devices: list | None = None, chunk: int | None | str = "auto"
) -> float:
    """Compile `solve_starts` for these arguments ahead of time (thread-safe: compiles may overlap); the seconds
    it took, 0 when compiled before."""
    _, static, args = _starts_args(problem, starts, devices, chunk)
    return compiled(_sharded_solve, static, args)[1]


def _starts_args(problem: PlanningProblem, starts: int, devices, chunk):
    """The devices, the static arguments and the (sharded) traced arguments of a `starts`-start solve."""
    if starts < 1:
        raise ValueError(f"starts = {starts}: expected at least 1")
    devices = list(jax.local_devices() if devices is None else devices)
    if chunk == "auto":
        chunk = default_chunk(devices)
    if chunk is not None and chunk < 1:
        raise ValueError(f"chunk = {chunk}: expected at least 1 (or None for the whole shard)")
    mesh = Mesh(np.array(devices), (AXIS,))
    guesses, offsets = problem.start_guesses(starts)
    padded = -(-starts // len(devices)) * len(devices)
    guesses = jnp.concatenate([guesses, jnp.repeat(guesses[:1], padded - starts, axis=0)])
    offsets = jnp.concatenate([offsets, jnp.repeat(offsets[:1], padded - starts, axis=0)]).astype(guesses.dtype)
    along, replicated = NamedSharding(mesh, P(AXIS)), NamedSharding(mesh, P())
    args = (
        jax.device_put(problem.arrays, replicated),
        jax.device_put(problem.weights, replicated),
        jax.device_put(guesses, along),
        jax.device_put(offsets, along),
    )
    return devices, (problem.levels, problem.static_options, mesh, chunk), args


def _sharded_solve(levels, options, mesh: Mesh, chunk: int | None, arrays, weights, x_top0, offsets):
    def shard(arrays, weights, x_top0, offsets):  # one device's starts
        x_pose0 = home_pose(levels.layout, arrays)

        def group(starts):
            x_top, offset = starts
            motion, pose = jax.vmap(lambda x, o: cold_lower_start(levels, options, arrays, weights, x, x_pose0, o))(
                x_top, offset
            )
            return solve_group(levels, options, arrays, weights, x_top, pose, motion)

        return map_starts(group, (x_top0, offsets), chunk)

    # check_vma=False: the solver's while-loops start their carries from constants (inf, zeros), which
    # shard_map types as replicated while the loop bodies make them per-device; the shards never
    # communicate, so that check has nothing to protect here.
    batched = jax.shard_map(shard, mesh=mesh, in_specs=(P(), P(), P(AXIS), P(AXIS)), out_specs=P(AXIS), check_vma=False)
    return batched(arrays, weights, x_top0, offsets)
