"""How K starts share a device: vmapped together on an accelerator, one after the other on a CPU."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np


def default_chunk(devices: list) -> int | None:
    """Starts vmapped together on one device: all of them (None) on an accelerator, one at a time on a CPU.

    Vmapped starts run the nested Newton loops in lockstep (each loop until its slowest start is done).
    An accelerator runs the starts of a chunk in parallel; a CPU core runs them one after the other anyway,
    so there lockstep only adds work and the starts are solved in turn.
    """
    return 1 if devices[0].platform == "cpu" else None


def default_batch_loop(devices: list) -> str:
    """How a group of starts runs where a scene sets none: "auto" (nested for a small group, flat for a large one,
    `planner.solve.group_loop`) on an accelerator, "nested" on a CPU.

    A CPU solves its starts one at a time by default (`default_chunk`), where the two are the same choice, and
    vmapped groups there gain nothing from the flat loop (8 UR5 starts, 53.6 s flat against 55.9 s nested; with the
    dense motion solver at n = 16, 31.7 s against 14.2 s).
    """
    return "nested" if devices[0].platform == "cpu" else "auto"


def default_motion_solver(devices: list) -> str:
    """The motion level's linear solver where a scene sets none: "dense" on an accelerator, "banded" on a CPU.

    The banded factorisation is a scan over the time steps, O(n D^3) work in n small steps one after another;
    a CPU core does little else. An accelerator runs those steps at kernel-launch latency, and one dense
    Cholesky of the (n + 1) D matrix, O(n^3 D^3) work in a few kernels, takes less time there.
    """
    return "banded" if devices[0].platform == "cpu" else "dense"


def vmap_starts(fn: Callable) -> Callable:
    """`jax.vmap(fn)` over the leading axis of its arguments, except that a batch of one start calls `fn` on it
    directly (the CPU default, `default_chunk`).

    Why: vmap's rule for a while loop traces its body again until it knows which carries are batched, and the
    solve nests while loops three levels deep (Newton, line search, lower levels), so most of the time tracing
    a one-start solve went to batching an axis of size 1.
    """
    batched = jax.vmap(fn)

    def call(*args):
        if jax.tree.leaves(args)[0].shape[0] != 1:
            return batched(*args)
        return jax.tree.map(lambda a: a[None], fn(*jax.tree.map(lambda a: a[0], args)))

    return call


def map_starts(solve_group: Callable[[Any], Any], starts: Any, chunk: int | None) -> Any:
    """`solve_group` (a function of a batch of starts) over the leading axis of the pytree `starts`, `chunk`
    starts at a time (None: all at once); the groups run one after the other."""
    size = jax.tree.leaves(starts)[0].shape[0]
    chunk = min(chunk or size, size)
    full = size // chunk * chunk
    groups = jax.tree.map(lambda a: a[:full].reshape(size // chunk, chunk, *a.shape[1:]), starts)
    out = jax.tree.map(lambda a: a.reshape(full, *a.shape[2:]), jax.lax.map(solve_group, groups))
    if full == size:
        return out
    rest = solve_group(jax.tree.map(lambda a: a[full:], starts))
    return jax.tree.map(lambda a, b: jnp.concatenate([a, b]), out, rest)


def split_groups(per_start: tuple, group: int) -> list[tuple]:
    """Arrays with a leading start axis, cut into groups of `group` starts for one program to solve in turn;
    the last group is filled up with copies of the first start (real solves, whose outputs `join_groups` drops).
    """
    k = per_start[0].shape[0]
    padded = -(-k // group) * group
    filled = [np.concatenate([a, np.repeat(a[:1], padded - k, axis=0)]) for a in map(np.asarray, per_start)]
    return [tuple(a[i : i + group] for a in filled) for i in range(0, padded, group)]


def join_groups(outputs: list, starts: int) -> Any:
    """The groups' outputs (pytrees, leading start axis) as one of numpy arrays, the first `starts` of them."""
    outputs = jax.block_until_ready(outputs)
    return jax.tree.map(lambda *a: np.concatenate([np.asarray(x) for x in a])[:starts], *outputs)
