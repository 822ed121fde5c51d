"""Cholesky, LU and triangular solves whose vmapped batches cannot deadlock XLA's CPU thread pool.

jaxlib 0.10.2 splits a batched LAPACK factorisation or triangular solve whose work passes 2e5 flop into tasks on
the CPU's intra-op thread pool and blocks the calling thread until they finish. XLA runs independent operations
at once on that same pool, so two such calls can each hold a pool thread while waiting for tasks queued behind
the other: on a 2-core machine a vmapped group of starts hung so, for good. Under `vmap` on a CPU these wrappers
solve the batch in pieces below that size, one piece after another (`lax.map(batch_size=...)`), so LAPACK runs
each piece on the calling thread; unbatched calls, and every other platform, get the plain operation.

The wrappers have no differentiation rule (`custom_vmap` has none): factor a `lax.stop_gradient` of the matrix
and solve through `lax.custom_linear_solve`, as `jnp.linalg.solve` does, where derivatives must pass.
"""

from __future__ import annotations

import functools
import math

import jax
import jax.numpy as jnp
from jax.custom_batching import custom_vmap

# jaxlib's kMinWorkPerTask: a batch whose flop estimate lies below it runs on the calling thread.
LAPACK_PARALLEL_FLOP = 200_000


def _in_serial_pieces(op, flop_per_item: int, *args):
    """op(*args) for args with equal leading batch dimensions (each arg's last two are its own), in pieces whose
    flop estimate stays below `LAPACK_PARALLEL_FLOP` on a CPU."""
    lead = args[0].shape[:-2]
    count = math.prod(lead)
    per_piece = max(1, (LAPACK_PARALLEL_FLOP - 1) // max(flop_per_item, 1))
    if count <= per_piece:
        return op(*args)
    flat = [a.reshape(count, *a.shape[-2:]) for a in args]

    def in_pieces(*flat):
        return jax.lax.map(lambda item: op(*item), tuple(flat), batch_size=per_piece)

    out = jax.lax.platform_dependent(*flat, cpu=in_pieces, default=op)
    return jax.tree.map(lambda o: o.reshape(*lead, *o.shape[1:]), out)


def _batch_safe(op, flop):
    """`op` as a custom_vmap function: a vmapped call becomes one call on explicit leading batch dimensions, which
    `_in_serial_pieces` splits (nested vmaps fold in one after another)."""

    @custom_vmap
    def batch_safe(*args):
        return _in_serial_pieces(op, flop(*(a.shape[-2:] for a in args)), *args)

    @batch_safe.def_vmap
    def _rule(axis_size, in_batched, *args):
        pairs = zip(args, in_batched, strict=True)
        args = [a if batched else jnp.broadcast_to(a, (axis_size, *a.shape)) for a, batched in pairs]
        out = batch_safe(*args)
        return out, jax.tree.map(lambda _: True, out)

    return batch_safe


cholesky = _batch_safe(jnp.linalg.cholesky, lambda a: a[0] ** 3 // 3)
cholesky.__doc__ = "Lower Cholesky factor of `(n, n)` a (NaN where a is not positive definite)."


@functools.cache
def _triangular(lower: bool, transpose: bool):
    def op(a, b):
        return jax.scipy.linalg.solve_triangular(a, b, lower=lower, trans="T" if transpose else 0)

    return _batch_safe(op, lambda a, b: b[0] * b[0] * b[1])


def solve_triangular(a: jax.Array, b: jax.Array, *, lower: bool, transpose: bool = False) -> jax.Array:
    """x with a x = b (a^T x = b if `transpose`) for triangular `(n, n)` a and `(n, k)` b."""
    return _triangular(lower, transpose)(a, b)


def _lu_op(a):
    lu, pivots = jax.scipy.linalg.lu_factor(a)
    return lu, pivots[..., None]  # 2-D, so that every output carries the batch in front of its own two dimensions


_lu_factor = _batch_safe(_lu_op, lambda a: a[0] ** 3)


@functools.cache
def _lu_solve(transpose: bool):
    def op(lu, pivots, b):
        return jax.scipy.linalg.lu_solve((lu, pivots[..., 0]), b, trans=1 if transpose else 0)

    return _batch_safe(op, lambda lu, pivots, b: 2 * b[0] * b[0] * b[1])


def solve(a: jax.Array, b: jax.Array) -> jax.Array:
    """x with a x = b for `(n, n)` a and `(n, k)` b, by LU; differentiable in a and b (as `jnp.linalg.solve`)."""
    lu, pivots = _lu_factor(jax.lax.stop_gradient(a))
    return jax.lax.custom_linear_solve(
        lambda x: a @ x,
        b,
        solve=lambda _, r: _lu_solve(False)(lu, pivots, r),
        transpose_solve=lambda _, r: _lu_solve(True)(lu, pivots, r),
    )
