"""The longitudinal parallel-gripper grasp of the paper (Fig. 3) and its in-block penalty (sec. IV-C).

Grasp parameters p = (x, y, theta) live on the block's x-y side: the TCP sits at (x, y, 0) in the block
frame, the fingers close along the block's z axis (its thin dimension), and the approach direction (TCP z)
lies in the block's x-y plane, `theta` = 0 approaching along -y_block (from the +y side):

    z_tcp = (sin theta, -cos theta, 0),  y_tcp = (0, 0, 1),  x_tcp = y_tcp x z_tcp = (cos theta, sin theta, 0).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def tcp_in_block(p: jax.Array) -> tuple[jax.Array, jax.Array]:
    """T_block_tcp(p): rotation `(3, 3)` and position `(3,)` of the TCP in the block frame for p `(3,)`."""
    x, y, theta = p[0], p[1], p[2]
    c, s = jnp.cos(theta), jnp.sin(theta)
    zero, one = jnp.zeros_like(c), jnp.ones_like(c)
    r_block_tcp = jnp.stack([jnp.stack([c, zero, s]), jnp.stack([s, zero, -c]), jnp.stack([zero, one, zero])])
    return r_block_tcp, jnp.stack([x, y, zero])


def grasp_pose(r_world_block: jax.Array, p_world_block: jax.Array, p: jax.Array) -> tuple[jax.Array, jax.Array]:
    """T_world_tcp = T_world_block T_block_tcp(p): the TCP target for a block pose and grasp p."""
    r_block_tcp, p_block_tcp = tcp_in_block(p)
    return r_world_block @ r_block_tcp, p_world_block + r_world_block @ p_block_tcp


def block_in_tcp(p: jax.Array) -> tuple[jax.Array, jax.Array]:
    """T_tcp_block = T_block_tcp(p)^-1: where a held block sits relative to the TCP."""
    r_block_tcp, p_block_tcp = tcp_in_block(p)
    return r_block_tcp.T, -r_block_tcp.T @ p_block_tcp


def unilateral_above(t: jax.Array, c: jax.Array) -> jax.Array:
    """B+_c(t) = (t - c)^2 for t > c, else 0."""
    return jnp.square(jnp.maximum(t - c, 0.0))


def unilateral_below(t: jax.Array, c: jax.Array) -> jax.Array:
    """B-_c(t) = (t - c)^2 for t < c, else 0."""
    return jnp.square(jnp.minimum(t - c, 0.0))


def in_block_penalty(p: jax.Array, half_size_xy: jax.Array, margin: jax.Array | float = 0.0) -> jax.Array:
    """O_grasp(p) = B+_bx(x) + B-_-bx(x) + B+_by(y) + B-_-by(y), with the side shrunk by `margin`.

    `half_size_xy` = (b_x, b_y): the grasped side is [-b_x, b_x] x [-b_y, b_y]; `margin` keeps the finger
    pads inside the block.
    """
    bound = half_size_xy - margin
    xy = p[..., :2]
    return jnp.sum(unilateral_above(xy, bound) + unilateral_below(xy, -bound), axis=-1)
