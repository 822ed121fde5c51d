"""Block-banded symmetric positive-definite linear algebra (block bandwidth 2).

A matrix with `n` block rows of size `D` is stored as three arrays of shape `(n, D, D)`:
`diag[i] = A[i, i]`, `sub1[i] = A[i, i-1]` (`sub1[0]` ignored) and `sub2[i] = A[i, i-2]`
(`sub2[0]`, `sub2[1]` ignored). Acceleration smoothness couples each time step with its two
neighbours on either side, so a trajectory Hessian has exactly this shape. Factorisation and solves
cost O(n D^3) instead of O(n^3 D^3). Built on `linalg`, so they vmap safely on a CPU and have no derivative
rule (differentiate a solve through `lax.custom_linear_solve`, as `BandedHessian.exact_solve` does).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from .linalg import cholesky, solve_triangular


class BandedBlocks(NamedTuple):
    diag: jax.Array  # (n, D, D)
    sub1: jax.Array  # (n, D, D)
    sub2: jax.Array  # (n, D, D)


class BandedCholesky(NamedTuple):
    """Lower block-banded factor L with A = L L^T, stored like `BandedBlocks`."""

    diag: jax.Array
    sub1: jax.Array
    sub2: jax.Array


def _mask_leading(blocks: BandedBlocks) -> BandedBlocks:
    n = blocks.diag.shape[0]
    rows = jnp.arange(n)[:, None, None]
    return BandedBlocks(blocks.diag, jnp.where(rows >= 1, blocks.sub1, 0.0), jnp.where(rows >= 2, blocks.sub2, 0.0))


def banded_matvec(blocks: BandedBlocks, x: jax.Array) -> jax.Array:
    """A @ x for x of shape `(n, D)` or `(n, D, k)`."""
    a = _mask_leading(blocks)
    xm = x if x.ndim == 3 else x[..., None]
    zero = jnp.zeros_like(xm[:1])
    x_prev1 = jnp.concatenate([zero, xm[:-1]])
    x_prev2 = jnp.concatenate([zero, zero, xm[:-2]])
    sub1_next = jnp.concatenate([a.sub1[1:], jnp.zeros_like(a.sub1[:1])])
    sub2_next = jnp.concatenate([a.sub2[2:], jnp.zeros_like(a.sub2[:2])])
    x_next1 = jnp.concatenate([xm[1:], zero])
    x_next2 = jnp.concatenate([xm[2:], zero, zero])
    y = (
        a.diag @ xm
        + a.sub1 @ x_prev1
        + a.sub2 @ x_prev2
        + jnp.swapaxes(sub1_next, -1, -2) @ x_next1
        + jnp.swapaxes(sub2_next, -1, -2) @ x_next2
    )
    return y if x.ndim == 3 else y[..., 0]


def banded_cholesky(blocks: BandedBlocks) -> BandedCholesky:
    """Block Cholesky factor by a scan over block rows (returns NaN blocks if A is not PD)."""
    a = _mask_leading(blocks)
    d = a.diag.shape[-1]
    eye = jnp.eye(d, dtype=a.diag.dtype)
    zero = jnp.zeros_like(eye)

    def row(carry, blocks_i):
        l_diag_prev, l_sub1_prev, l_diag_prev2 = carry
        a_diag, a_sub1, a_sub2 = blocks_i
        # L[i,i-2] L[i-2,i-2]^T = A[i,i-2]
        l_sub2 = solve_triangular(l_diag_prev2, a_sub2.T, lower=True).T
        # L[i,i-1] L[i-1,i-1]^T = A[i,i-1] - L[i,i-2] L[i-1,i-2]^T
        l_sub1 = solve_triangular(l_diag_prev, (a_sub1 - l_sub2 @ l_sub1_prev.T).T, lower=True).T
        l_diag = cholesky(a_diag - l_sub2 @ l_sub2.T - l_sub1 @ l_sub1.T)
        return (l_diag, l_sub1, l_diag_prev), (l_diag, l_sub1, l_sub2)

    _, (l_diag, l_sub1, l_sub2) = jax.lax.scan(row, (eye, zero, eye), (a.diag, a.sub1, a.sub2))
    return BandedCholesky(l_diag, l_sub1, l_sub2)


def banded_solve(factor: BandedCholesky, b: jax.Array) -> jax.Array:
    """Solve A x = b with A = L L^T, for b of shape `(n, D)` or `(n, D, k)`."""
    bm = b if b.ndim == 3 else b[..., None]
    zero = jnp.zeros_like(bm[0])

    def forward(carry, inputs):
        y_prev, y_prev2 = carry
        l_diag, l_sub1, l_sub2, b_i = inputs
        y = solve_triangular(l_diag, b_i - l_sub1 @ y_prev - l_sub2 @ y_prev2, lower=True)
        return (y, y_prev), y

    _, y = jax.lax.scan(forward, (zero, zero), (factor.diag, factor.sub1, factor.sub2, bm))
    sub1_next = jnp.concatenate([factor.sub1[1:], jnp.zeros_like(factor.sub1[:1])])
    sub2_next = jnp.concatenate([factor.sub2[2:], jnp.zeros_like(factor.sub2[:2])])

    def backward(carry, inputs):
        x_next, x_next2 = carry
        l_diag, l_sub1_next, l_sub2_next, y_i = inputs
        rhs = y_i - l_sub1_next.T @ x_next - l_sub2_next.T @ x_next2
        x = solve_triangular(l_diag, rhs, lower=True, transpose=True)
        return (x, x_next), x

    _, x = jax.lax.scan(backward, (zero, zero), (factor.diag, sub1_next, sub2_next, y), reverse=True)
    return x if b.ndim == 3 else x[..., 0]


def banded_to_dense(blocks: BandedBlocks) -> jax.Array:
    """The full `(n D, n D)` matrix (for tests and small problems)."""
    a = _mask_leading(blocks)
    n, d, _ = a.diag.shape
    full = jnp.zeros((n, d, n, d), a.diag.dtype)
    idx = jnp.arange(n)
    full = full.at[idx, :, idx, :].set(a.diag)
    full = full.at[idx[1:], :, idx[:-1], :].set(a.sub1[1:])
    full = full.at[idx[:-1], :, idx[1:], :].set(jnp.swapaxes(a.sub1[1:], -1, -2))
    full = full.at[idx[2:], :, idx[:-2], :].set(a.sub2[2:])
    full = full.at[idx[:-2], :, idx[2:], :].set(jnp.swapaxes(a.sub2[2:], -1, -2))
    return full.reshape(n * d, n * d)
