"""One-sided quadratic barriers max(0, h)^2, optionally with a C2 onset.

The paper's barriers (joint limits B+ / B-, the collision penalty B-_margin) are squared hinges: their
curvature jumps from 0 to 2 where h crosses 0, so a lower level's solution is not differentiable where such a
term switches on, and the top level's total gradient jumps there. `smoothing` delta > 0 makes the onset C2:
h^3 / (3 delta) for 0 < h < delta, then h^2 - delta h + delta^2 / 3 (the hinge shifted by delta / 2 to first order).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def hinge_residual(depth: jax.Array, smoothing: float = 0.0) -> jax.Array:
    """r >= 0 with r^2 the barrier of `depth` h, elementwise; `smoothing` (a Python float) picks the form."""
    if not smoothing > 0:  # static: the paper's squared hinge
        return jnp.maximum(depth, 0.0)
    delta = jnp.asarray(smoothing, depth.dtype)
    # Each branch sees a placeholder where another one is taken, so that every derivative stays finite.
    in_onset = (depth > 0) & (depth < delta)
    onset = jnp.where(in_onset, depth, 0.5 * delta) ** 1.5 / jnp.sqrt(3 * delta)
    deep = jnp.maximum(depth, delta)
    shifted = jnp.sqrt(deep * (deep - delta) + delta**2 / 3)  # >= delta / sqrt(3) > 0
    return jnp.where(in_onset, onset, jnp.where(depth > 0, shifted, 0.0))
