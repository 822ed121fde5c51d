"""The IK term of sec. IV-C: ||K(q) - T(p)||^2 for poses, position and orientation together."""

from __future__ import annotations

import jax
import jax.numpy as jnp


def pose_error(
    r: jax.Array, p: jax.Array, r_target: jax.Array, p_target: jax.Array, rotation_scale: jax.Array | float
) -> jax.Array:
    """||p - p_t||^2 + s^2 ||R - R_t||_F^2 (`(..., 3, 3)`, `(..., 3)`), summed over leading axes.

    ||R - R_t||_F^2 = 4 (1 - cos angle) ~ 2 angle^2 for small angles; the length `rotation_scale` s (m)
    trades orientation against position error.
    """
    return jnp.sum(jnp.square(p - p_target)) + rotation_scale**2 * jnp.sum(jnp.square(r - r_target))


def rotation_angle(r: jax.Array, r_target: jax.Array) -> jax.Array:
    """Angle (rad) of R_t^T R, `(...)`."""
    cos = (jnp.trace(jnp.swapaxes(r_target, -1, -2) @ r, axis1=-2, axis2=-1) - 1) / 2
    return jnp.arccos(jnp.clip(cos, -1.0, 1.0))
