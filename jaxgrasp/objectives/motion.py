"""Motion terms of sec. IV-C on a trajectory `q` of shape `(n + 1, dof)`, time-normalised.

With time step dt = 1/n, O_smooth = sum_i ||(q_{i-1} - 2 q_i + q_{i+1}) / dt^2||^2 dt approximates the
integral of squared joint acceleration over the motion, and the slow term ||(q_{i+1} - q_i) / dt||^2 dt the
squared joint velocity next to keyframes. This keeps weights meaningful when n changes; up to the constant
factors n^3 and n they are the paper's O_smooth and O_slow.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from .barrier import hinge_residual


def smoothness(q: jax.Array) -> jax.Array:
    """O_smooth = n^3 sum_i ||q_{i-1} - 2 q_i + q_{i+1}||^2 for q `(n + 1, dof)`."""
    n = q.shape[0] - 1
    acc = q[:-2] - 2 * q[1:-1] + q[2:]
    return n**3 * jnp.sum(acc**2)


def slowness(q: jax.Array, velocity_weights: jax.Array) -> jax.Array:
    """O_slow = n sum_i sum_j w_ij (q_{i+1,j} - q_{i,j})^2, `velocity_weights` `(n, dof)`.

    The weights are 1 on the steps next to each keyframe of the arm owning joint j and 0 elsewhere, which
    is the paper's ||q_1 - q_0||^2 + ||q_{n-1} - q_n||^2 for a single pick-and-place.
    """
    n = q.shape[0] - 1
    return n * jnp.sum(velocity_weights * jnp.square(q[1:] - q[:-1]))


def joint_limit_residuals(q: jax.Array, q_min: jax.Array, q_max: jax.Array, smoothing: float = 0.0) -> jax.Array:
    """r `(..., dof)` with r^2 = B+_{q_max}(q) + B-_{q_min}(q) per joint (`smoothing`: `barrier.hinge_residual`).

    A joint is past at most one of its limits (q_max - q_min > 2 delta), so the two hinges add without overlap.
    """
    return hinge_residual(q - q_max, smoothing) + hinge_residual(q_min - q, smoothing)


def joint_limits(q: jax.Array, q_min: jax.Array, q_max: jax.Array, smoothing: float = 0.0) -> jax.Array:
    """O_limits = sum_j B+_{q_max,j}(q_j) + B-_{q_min,j}(q_j) over all leading axes of q `(..., dof)`."""
    return jnp.sum(jnp.square(joint_limit_residuals(q, q_min, q_max, smoothing)))
