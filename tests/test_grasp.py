"""The longitudinal grasp model (Fig. 3) and the in-block penalty O_grasp (sec. IV-C)."""

import jax
import jax.numpy as jnp
import numpy as np

from jaxgrasp import grasp_pose, in_block_penalty, tcp_in_block
from jaxgrasp.scene import matrix_from_quat, quat_from_rpy
from jaxgrasp.scene.grasp import block_in_tcp


def test_tcp_frame_closes_across_the_block_thickness_and_approaches_in_its_side_plane():
    for theta in (0.0, 0.7, -2.0):
        r, p = tcp_in_block(jnp.array([0.03, -0.004, theta]))
        r = np.asarray(r)
        np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-12)
        assert np.linalg.det(r) > 0
        np.testing.assert_allclose(r[:, 1], [0, 0, 1], atol=1e-12)  # fingers close along block z
        np.testing.assert_allclose(r[2, 2], 0, atol=1e-12)  # approach lies in the block's x-y plane
        np.testing.assert_allclose(r[:, 2], [np.sin(theta), -np.cos(theta), 0], atol=1e-12)
        np.testing.assert_allclose(p, [0.03, -0.004, 0], atol=1e-12)


def test_grasp_pose_composes_block_pose_and_inverse_round_trips():
    r_block = jnp.asarray(matrix_from_quat(quat_from_rpy(np.array([np.pi / 2, 0.1, -0.4]))))
    p_block = jnp.array([0.4, -0.2, 0.0115])
    g = jnp.array([-0.02, 0.005, 0.3])
    r, p = grasp_pose(r_block, p_block, g)
    r_tb, p_tb = block_in_tcp(g)
    # T_world_tcp T_tcp_block = T_world_block
    np.testing.assert_allclose(r @ r_tb, r_block, atol=1e-12)
    np.testing.assert_allclose(p + r @ p_tb, p_block, atol=1e-12)
    # A block lying with +y up is approached from above at theta = 0.
    r_up = jnp.asarray(matrix_from_quat(quat_from_rpy(np.array([np.pi / 2, 0, 0]))))
    r, _ = grasp_pose(r_up, p_block, jnp.zeros(3))
    np.testing.assert_allclose(r[:, 2], [0, 0, -1], atol=1e-12)


def test_in_block_penalty_is_zero_inside_and_quadratic_outside():
    half = jnp.array([0.059, 0.0115])
    assert float(in_block_penalty(jnp.array([0.05, -0.01, 3.0]), half)) == 0.0
    np.testing.assert_allclose(in_block_penalty(jnp.array([0.06, 0.0, 0.0]), half), 0.001**2)
    np.testing.assert_allclose(in_block_penalty(jnp.array([-0.07, 0.02, 0.0]), half), 0.011**2 + 0.0085**2)
    # The margin shrinks the admissible side.
    np.testing.assert_allclose(in_block_penalty(jnp.array([0.05, 0.0, 0.0]), half, jnp.array([0.012, 0.0])), 0.003**2)
    # C1: the gradient is continuous at the boundary (zero there).
    grad = jax.grad(in_block_penalty)(jnp.array([0.059, 0.0, 0.0]), half)
    np.testing.assert_allclose(grad, 0.0, atol=1e-12)
