"""Sphere-proxy collision terms (the collision model of the paper's ref. [30]).

Each pair of spheres (or a sphere and the table plane) contributes B-_margin(d) = max(0, margin - d)^2 with
d the signed clearance between the surfaces: zero once the pair is at least `margin` apart. Its curvature jumps
from 0 to 2 where a pair enters the margin, so the lower levels' solutions are not differentiable where contacts
switch. `smoothing` delta > 0 makes the onset C2 (`barrier.hinge_residual` with h = margin - d).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from .barrier import hinge_residual


def _safe_norm(v: jax.Array) -> jax.Array:
    # The gradient of ||v|| at v = 0 is undefined; coincident centres are a deep collision anyway.
    sq = jnp.sum(v**2, axis=-1)
    return jnp.sqrt(jnp.where(sq > 1e-18, sq, 1e-18))


def sphere_clearance(c_a: jax.Array, r_a: jax.Array, c_b: jax.Array, r_b: jax.Array) -> jax.Array:
    """Signed surface distance ||c_a - c_b|| - r_a - r_b, broadcasting over leading axes (centres `(..., 3)`)."""
    return _safe_norm(c_a - c_b) - r_a - r_b


def plane_clearance(c: jax.Array, r: jax.Array, height: jax.Array) -> jax.Array:
    """Signed distance of spheres `(..., 3)` above the horizontal plane z = height."""
    return c[..., 2] - r - height


def penetration_residual(clearance: jax.Array, margin: jax.Array, smoothing: float = 0.0) -> jax.Array:
    """r with r^2 = B-_margin(d), elementwise; `smoothing` > 0 (a Python float) gives it the C2 onset above."""
    return hinge_residual(margin - clearance, smoothing)


def penetration_penalty(
    clearance: jax.Array, margin: jax.Array, active: jax.Array | None = None, smoothing: float = 0.0
) -> jax.Array:
    """sum B-_margin(d) over the (optionally masked) clearances (`smoothing`: see `penetration_residual`)."""
    pen = jnp.square(penetration_residual(clearance, margin, smoothing))
    if active is not None:
        pen = jnp.where(active, pen, 0.0)
    return jnp.sum(pen)
