"""Dual-arm terms on the YuMi: carried blocks ride on the TCP, the collision groups hold the pairs that can count,
and the arm-arm and carried-block collision terms have the gradients finite differences give. These evaluate
single time steps (no solve), so they compile in seconds."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxgrasp import PlanningProblem
from jaxgrasp.objectives import joint_limits, penetration_penalty
from jaxgrasp.planner import terms
from jaxgrasp.planner.layout import CARRIED, HANDOVER
from jaxgrasp.planner.options import ANGLE_LENGTH
from jaxgrasp.planner.solve import home_pose
from jaxgrasp.robots.kinematics import tcp_and_spheres
from jaxgrasp.scene import scene_from_dict
from jaxgrasp.scene.grasp import grasp_pose

UP = [1.5707963268, 0.0, 0.0]
STEPS = 12


@pytest.fixture(scope="module")
def handover():
    """The right arm picks b1 at 0, hands it to the left arm at 6, which places it at 12; b2 stays put."""
    block = dict(size=[0.118, 0.023, 0.016], rpy=UP)
    scene = scene_from_dict(
        dict(
            name="handover",
            robot="yumi",
            steps=STEPS,
            table=dict(height=0.0),
            blocks=[
                dict(name="b1", position=[0.4, -0.3, 0.0115], **block),
                dict(name="b2", position=[0.45, 0.0, 0.0115], **block),
            ],
            obstacles=[dict(type="sphere", center=[0.35, 0.25, 0.2], radius=0.05)],
            tasks=[
                dict(
                    arm="right",
                    block="b1",
                    pick_step=0,
                    handovers=[dict(step=6, arm="left")],
                    place_step=STEPS,
                    place_position=[0.4, 0.3, 0.0115],
                    place_rpy=UP,
                )
            ],
        )
    )
    return PlanningProblem(scene)


def random_q(problem, rng, spread=0.6):
    return problem.arrays.q_home + jnp.asarray(rng.uniform(-spread, spread, problem.layout.dof))


def test_carried_block_follows_the_tcp_exactly(handover):
    problem = handover
    arrays, layout, robot = problem.arrays, problem.layout, problem.robot
    x_top = problem.x_top_init + jnp.asarray(np.random.default_rng(0).uniform(-0.02, 0.02, layout.num_top))
    grasps, h_rot, h_pos = terms.split_top(layout, arrays, x_top)
    mode = np.asarray(arrays.block_mode)
    assert mode[3, 0] == CARRIED and mode[9, 0] == CARRIED and mode[6, 0] == HANDOVER
    assert (mode[:, 1] == 0).all()  # b2 is never moved
    rng = np.random.default_rng(1)

    @jax.jit
    def poses(q, step):
        r_tcp, p_tcp, _ = tcp_and_spheres(robot, q)
        return r_tcp, p_tcp, *terms.block_poses(arrays, step, grasps, h_rot, h_pos, r_tcp, p_tcp)

    for step, arm, g in ((3, 0, 0), (9, 1, 1)):  # right arm carries with grasp 0, left arm with grasp 1
        for _ in range(3):
            r_tcp, p_tcp, r_b, p_b = poses(random_q(problem, rng), step)
            # The TCP is where the grasp puts it on the block, whatever the configuration.
            r_expect, p_expect = grasp_pose(r_b[0], p_b[0], grasps[g])
            np.testing.assert_allclose(r_tcp[arm], r_expect, atol=1e-12)
            np.testing.assert_allclose(p_tcp[arm], p_expect, atol=1e-12)
            np.testing.assert_allclose(p_b[1], arrays.block_pos[step, 1], atol=0)
    # At the handover step the block is at the handover pose variable, not on either TCP.
    _, _, r_b, p_b = poses(random_q(problem, rng), 6)
    np.testing.assert_allclose(r_b[0], h_rot[0], atol=1e-12)
    np.testing.assert_allclose(p_b[0], h_pos[0], atol=1e-12)


def _clearance_group(problem, group, q, step, x_top):
    grasps, h_rot, h_pos = terms.split_top(problem.layout, problem.arrays, x_top)
    return terms.step_clearances(problem.robot, problem.layout, problem.arrays, q, step, grasps, h_rot, h_pos)[group]


def _penalty(problem, group, margin, smoothing):
    def f(q, x_top, step):
        clearance, active = _clearance_group(problem, group, q, step, x_top)
        return penetration_penalty(clearance, margin, active, smoothing)

    return jax.jit(f, static_argnums=2)


def test_block_pairs_are_each_pair_once_and_count_as_all_pairs_did(handover):
    """The block-block group holds each pair b < b' once: the layout's mask is strictly upper triangular (so the
    other half could never count), and at a wide margin its penalty is that of every (b, b') entry under the mask."""
    problem = handover
    arrays, layout, robot = problem.arrays, problem.layout, problem.robot
    mask = np.asarray(arrays.block_block_active)
    assert mask.any() and not np.tril(mask).any()
    assert layout.block_pairs == tuple(map(tuple, np.argwhere(mask.any(axis=0)).tolist()))
    grasps, h_rot, h_pos = terms.split_top(layout, arrays, problem.x_top_init)
    valid, radii = arrays.block_sphere_valid, arrays.block_sphere_radius
    margin = 0.5  # every sphere pair of the two blocks inside it
    rng = np.random.default_rng(3)
    for step in np.flatnonzero(mask.any(axis=(1, 2))):
        q = random_q(problem, rng)
        clearance, active = _clearance_group(problem, 5, q, int(step), problem.x_top_init)
        r_tcp, p_tcp, _ = tcp_and_spheres(robot, q)
        r_b, p_b = terms.block_poses(arrays, int(step), grasps, h_rot, h_pos, r_tcp, p_tcp)
        centres = p_b[:, None, :] + jnp.einsum("bij,bkj->bki", r_b, arrays.block_sphere_local)
        every = jnp.linalg.norm(centres[:, :, None, None] - centres[None, None], axis=-1)
        every = every - radii[:, :, None, None] - radii[None, None]
        every_active = mask[step][:, None, :, None] & valid[:, :, None, None] & valid[None, None]
        assert int(active.sum()) == int(every_active.sum()) > 0
        np.testing.assert_allclose(
            penetration_penalty(clearance, margin, active), penetration_penalty(every, margin, every_active), rtol=1e-12
        )


@pytest.fixture(scope="module")
def held_throughout(handover):
    """The right arm holds b1 from the first step to the last: its gripper never counts against b1."""
    scene = handover.scene
    (task,) = scene.tasks
    return PlanningProblem(dataclasses.replace(scene, tasks=(dataclasses.replace(task, handovers=()),)))


def test_robot_groups_hold_only_pairs_some_step_lets_count_and_count_as_all_pairs_did(held_throughout):
    """The robot-obstacle, robot-table and robot-block groups leave out the spheres and pairs that no step's mask
    lets count (fixed spheres, the gripper against the block it holds throughout), and at a wide margin each
    group's penalty is that of every sphere under the full masks."""
    problem = held_throughout
    arrays, layout, robot = problem.arrays, problem.layout, problem.robot
    block_mask, table_mask = np.asarray(arrays.robot_block_active), np.asarray(arrays.robot_table_active)
    moves = np.asarray(arrays.sphere_moves)
    assert layout.robot_block_pairs == tuple(map(tuple, np.argwhere(block_mask.any(axis=0)).tolist()))
    assert layout.table_spheres == tuple(np.flatnonzero(table_mask.any(axis=0)).tolist())
    assert layout.obstacle_spheres == tuple(np.flatnonzero(moves).tolist())
    right_gripper = robot.spheres_of_bodies(robot.arms[0].gripper_bodies)
    assert not block_mask[:, right_gripper, 0].any() and len(layout.robot_block_pairs) < block_mask[0].size
    grasps, h_rot, h_pos = terms.split_top(layout, arrays, problem.x_top_init)
    valid, block_radii = arrays.block_sphere_valid, arrays.block_sphere_radius
    obstacles, radii = arrays.obstacles, robot.sphere_radius
    margin = 2.0  # every pair inside it
    rng = np.random.default_rng(4)
    for step in (0, STEPS // 2, STEPS):
        q = random_q(problem, rng)
        r_tcp, p_tcp, centres = tcp_and_spheres(robot, q)
        r_b, p_b = terms.block_poses(arrays, step, grasps, h_rot, h_pos, r_tcp, p_tcp)
        block_centres = p_b[:, None, :] + jnp.einsum("bij,bkj->bki", r_b, arrays.block_sphere_local)
        to_obstacles = jnp.linalg.norm(centres[:, None] - obstacles[None, :, :3], axis=-1)
        to_blocks = jnp.linalg.norm(centres[:, None, None] - block_centres[None], axis=-1)
        every = {
            0: (to_obstacles - radii[:, None] - obstacles[None, :, 3], moves[:, None] & np.ones(len(obstacles), bool)),
            1: (centres[:, 2] - radii - arrays.table_height, table_mask[step]),
            2: (to_blocks - radii[:, None, None] - block_radii[None], block_mask[step][:, :, None] & valid[None]),
        }
        for group, (every_clearance, every_active) in every.items():
            clearance, active = _clearance_group(problem, group, q, step, problem.x_top_init)
            assert int(active.sum()) == int(every_active.sum()) > 0
            np.testing.assert_allclose(
                penetration_penalty(clearance, margin, active),
                penetration_penalty(every_clearance, margin, every_active),
                rtol=1e-12,
            )


def _find_active(problem, group, step, margin, rng, tries=400, arm_arm=False):
    """A configuration where some pairs of the group lie inside the margin, but none right at a kink."""
    robot = problem.robot
    arm_of = problem.robot.sphere_arm
    pairs = robot.self_pair_index
    cross = arm_of[pairs[:, 0]] != arm_of[pairs[:, 1]]
    clear = jax.jit(lambda q: _clearance_group(problem, group, q, step, problem.x_top_init), static_argnums=())
    for _ in range(tries):
        q = random_q(problem, rng, spread=1.2)
        c, a = (np.asarray(v) for v in clear(q))
        if arm_arm:
            c, a = c[cross], a[cross]
        inside = a & (c < margin - 1e-4)
        if inside.any() and not (a & (np.abs(c - margin) < 1e-4)).any():
            return q
    raise AssertionError("no configuration with active pairs found")


def test_a_keyframe_counts_its_arms_pairs_alone_as_the_masked_scene_did(handover):
    """The keyframes' IK level computes only its arm's pairs (`clearances_at(arm=...)`): at a wide margin each
    keyframe's term is that of every pair of the step with the arm's spheres in it (both, for self pairs) and no
    carried-block pair, and `keyframe_collisions` gives each keyframe's in the layout's order."""
    problem = handover
    arrays, layout, robot = problem.arrays, problem.layout, problem.robot
    wide = dataclasses.replace(problem.weights, collision_margin=jnp.asarray(0.08))
    arm_of = robot.sphere_arm
    s_obs, s_tab, s_rb, *_ = terms._group_index(layout)
    pairs = robot.self_pair_index
    rng = np.random.default_rng(7)
    x_pose = home_pose(layout, arrays) + jnp.asarray(rng.uniform(-0.5, 0.5, layout.pose_size))
    q_kf = terms.keyframe_configurations(layout, arrays, x_pose)
    grasps, h_rot, h_pos = terms.split_top(layout, arrays, problem.x_top_init)
    assert {k.arm for k in layout.keyframes} == {0, 1}
    expected = []
    for q, k in zip(q_kf, layout.keyframes, strict=True):
        mine = arm_of == k.arm
        both = mine[pairs[:, 0]] & mine[pairs[:, 1]]
        masks = {0: mine[s_obs][:, None], 1: mine[s_tab], 2: mine[s_rb][:, None], 6: both}
        every = terms.step_clearances(robot, layout, arrays, q, k.step, grasps, h_rot, h_pos)
        masked = sum(
            penetration_penalty(every[g][0], wide.collision_margin, every[g][1] & mask) for g, mask in masks.items()
        )
        centres, block_centres = terms.step_points(robot, arrays, q, k.step, grasps, h_rot, h_pos)
        own = terms.clearances_at(robot, layout, arrays, centres, block_centres, k.step, arm=k.arm)
        assert sum(int(np.size(c)) for c, _ in own) < sum(int(np.size(c)) for c, _ in every)
        alone = sum(penetration_penalty(c, wide.collision_margin, a) for c, a in own)
        assert float(masked) > 0
        np.testing.assert_allclose(alone, masked, rtol=1e-12)
        expected.append(wide.collision * masked)
    per_keyframe = problem.levels.keyframe_collisions(x_pose, problem.x_top_init, (arrays, wide))
    np.testing.assert_allclose(per_keyframe, np.array(expected), rtol=1e-12)


@pytest.mark.parametrize("smoothing", [0.0, 0.02])
@pytest.mark.parametrize(
    ("group", "step", "arm_arm"),
    [
        (6, 3, True),  # self: pairs of one sphere on each arm (arm-arm)
        (2, 9, False),  # robot - blocks (b2 resting, seen by both arms)
        (3, 3, False),  # carried block - obstacles
        (4, 3, False),  # carried block - table
    ],
)
def test_collision_gradients_match_finite_differences(handover, group, step, arm_arm, smoothing):
    problem = handover
    margin = 0.05  # a wide margin makes active pairs easy to find; the term's form is the same
    rng = np.random.default_rng(group)
    q = _find_active(problem, group, step, margin, rng, arm_arm=arm_arm)
    f = _penalty(problem, group, margin, smoothing)
    x_top = problem.x_top_init
    assert float(f(q, x_top, step)) > 0
    grad_q, grad_top = jax.grad(f, argnums=(0, 1))(q, x_top, step)
    h = 1e-6
    fd_q = np.array([(f(q + h * e, x_top, step) - f(q - h * e, x_top, step)) / (2 * h) for e in np.eye(q.size)])
    np.testing.assert_allclose(grad_q, fd_q, rtol=1e-5, atol=1e-9 * np.abs(fd_q).max())
    # The carried block's spheres also move with its grasp parameters.
    fd_top = np.array([(f(q, x_top + h * e, step) - f(q, x_top - h * e, step)) / (2 * h) for e in np.eye(x_top.size)])
    np.testing.assert_allclose(grad_top, fd_top, rtol=1e-5, atol=1e-9 * max(np.abs(fd_top).max(), 1.0))
    if group in (3, 4):
        assert np.abs(grad_top[:3]).max() > 0  # grasp 0 (right arm's) moves the carried block


def test_smoothed_penalty_has_a_c2_onset_and_the_quadratic_beyond_it():
    margin, delta = 0.01, 0.004

    def penalty(smoothing):
        return jax.jit(lambda c: penetration_penalty(c, margin, smoothing=smoothing))

    d = np.linspace(-0.02, 0.03, 101)
    h = np.maximum(margin - d, 0.0)
    np.testing.assert_allclose(jax.vmap(penalty(0.0))(d), h**2, rtol=1e-12, atol=0)
    expect = np.where(h < delta, h**3 / (3 * delta), h**2 - delta * h + delta**2 / 3)
    np.testing.assert_allclose(jax.vmap(penalty(delta))(d), expect, rtol=1e-12, atol=1e-18)
    # Curvature in the clearance: the unsmoothed one jumps from 0 to 2 where a pair enters the margin; the
    # smoothed one rises continuously from 0 and is 2 from delta into the margin on.
    plain, smooth = (jax.jit(jax.grad(jax.grad(penalty(s)))) for s in (0.0, delta))
    eps = 1e-7
    np.testing.assert_allclose([plain(margin - eps), plain(margin + eps)], [2.0, 0.0], atol=1e-9)
    np.testing.assert_allclose([smooth(margin - eps), smooth(margin + eps)], [0.0, 0.0], atol=1e-4)
    edge = margin - delta
    np.testing.assert_allclose([smooth(edge + eps), smooth(edge - eps)], [2.0, 2.0], atol=1e-4)
    for c in (margin, margin - delta, 0.5, -0.5):  # the branch points and both far ends stay finite
        assert np.isfinite(float(plain(c))) and np.isfinite(float(smooth(c)))


def test_smoothed_joint_limits_have_a_c2_onset_on_both_sides():
    q_min, q_max, delta = np.array([-1.0]), np.array([2.0]), 0.01

    def limits(smoothing):
        return jax.jit(lambda q: joint_limits(q[None], q_min, q_max, smoothing))

    q = np.linspace(-1.05, 2.05, 311)
    h = np.maximum(q - q_max, 0.0) + np.maximum(q_min - q, 0.0)  # how far past a limit
    np.testing.assert_allclose(jax.vmap(limits(0.0))(q), h**2, rtol=1e-12, atol=0)
    expect = np.where(h < delta, h**3 / (3 * delta), h**2 - delta * h + delta**2 / 3)
    np.testing.assert_allclose(jax.vmap(limits(delta))(q), expect, rtol=1e-12, atol=1e-18)
    plain, smooth = (jax.jit(jax.grad(jax.grad(limits(s)))) for s in (0.0, delta))
    eps = 1e-7
    for limit, inward in ((q_max[0], -1.0), (q_min[0], 1.0)):
        np.testing.assert_allclose([plain(limit - inward * eps), plain(limit + inward * eps)], [2.0, 0.0], atol=1e-9)
        np.testing.assert_allclose([smooth(limit - inward * eps), smooth(limit + inward * eps)], [0.0, 0.0], atol=1e-4)


@pytest.mark.parametrize("smoothing", [0.0, 0.02])
def test_motion_residuals_square_to_the_motion_objective_past_the_limits(handover, smoothing):
    """The motion level's Gauss-Newton residuals and its objective describe the same limit barrier."""
    problem = handover
    w = dataclasses.replace(problem.weights, limits_smoothing=smoothing, collision=jnp.asarray(0.0))
    q = problem.arrays.q_max + jnp.linspace(-0.05, 0.05, problem.layout.dof)  # some joints past their limits
    x_top = problem.x_top_init
    residuals = problem.levels.motion_step_residuals(q, 3, x_top, (problem.arrays, w))
    barrier = w.limits * joint_limits(q, problem.arrays.q_min, problem.arrays.q_max, smoothing)
    assert float(barrier) > 0
    np.testing.assert_allclose(float(jnp.sum(residuals**2)), float(barrier), rtol=1e-12)


@pytest.mark.parametrize("name", ["collision_smoothing", "limits_smoothing"])
def test_smoothing_is_static_and_read_from_the_solver_table(name):
    from jaxgrasp.planner.options import PlanOptions, Weights

    options = PlanOptions.from_dict({name: 0.005})
    assert getattr(options.weights, name) == 0.005
    # Part of the tree structure (a recompile), not a leaf: the barrier's form is chosen while tracing.
    assert len(jax.tree.leaves(options.weights)) == len(jax.tree.leaves(Weights()))
    assert jax.tree.structure(options.weights) != jax.tree.structure(Weights())


def test_the_top_step_bound_counts_angles_at_their_lever_arm(handover):
    problem = handover
    top = problem.levels.problem(problem.options).levels[-1].hessian
    assert top.max_step == problem.options.max_grasp_step == 0.05
    assert top.negative_stretch == problem.options.negative_curvature_stretch == 1.0  # off unless a scene sets it
    stretched = problem.options.replace(negative_curvature_stretch=4.0)
    assert problem.levels.problem(stretched).levels[-1].hessian.negative_stretch == 4.0
    # One grasp per holding arm (x, y, theta), then the handover pose (position, rotation vector).
    grasps = [1.0, 1.0, ANGLE_LENGTH] * problem.layout.num_grasps
    assert list(top.step_scale) == grasps + [1.0, 1.0, 1.0] + [ANGLE_LENGTH] * 3
    assert len(top.step_scale) == np.asarray(problem.x_top_init).shape[0]
    # A step turning the handover pose by 1 rad and moving nothing else is cut to 0.5 rad.
    d = np.zeros(len(top.step_scale))
    d[-1] = 1.0
    np.testing.assert_allclose(top.direction(np.eye(d.size), -d), 0.5 * d, rtol=1e-12)


def test_the_rows_gathered_from_the_pairs_in_contact_give_every_rows_newton_terms(handover):
    """`contact_rows` > 0: the Gauss-Newton blocks and gradient from the rows in contact only (the chain rule
    through the pairs' two centres, `planner.contacts`) equal those of jacfwd through every row, and the exact
    blocks those of forward over reverse through every pair, on trajectories whose contacts reach every pair group,
    with one chunk of 64 rows and with more (a step with over 64 contacts). The gradient from the contacts has the
    forward derivative in the uppers (the sensitivities' right-hand sides) of jax.grad through every pair, and the
    top level's Newton matrix from the contacts (along random lower sensitivities) is jax.hessian's through them."""
    problem = handover
    robot, layout, weights = problem.robot, problem.layout, problem.weights
    x_top = problem.x_top_init
    uppers = (home_pose(layout, problem.arrays), x_top)
    newton_terms = jax.jit(problem.levels.motion_newton_terms, static_argnums=(3, 4))
    grasps, h_rot, h_pos = terms.split_top(layout, problem.arrays, x_top)
    rng = np.random.default_rng(3)
    cases = [
        (problem.arrays, jnp.asarray(rng.uniform(-s, s, problem.arrays.pinned.shape)) + problem.arrays.q_home)
        for s in (0.1, 0.3, 0.6, 1.2)
    ]
    # The carried block b1 crowded at a step: an obstacle at one of its spheres, b2 on top of it, the table at its
    # height, so that the carried-block groups have contacts too.
    arrays, x_motion = cases[1]
    t = int(np.flatnonzero(np.asarray(arrays.block_env_active[:, 0]))[0])
    q_t = terms.trajectory(arrays, x_motion, uppers[0])[t]
    r_b, p_b = terms.block_poses(arrays, t, grasps, h_rot, h_pos, *tcp_and_spheres(robot, q_t)[:2])
    sphere = terms.step_points(robot, arrays, q_t, t, grasps, h_rot, h_pos)[1][0, 0]
    # Through numpy: arrays that computations return are committed to a device, and jit compiles anew for them.
    uncommitted = lambda a: jnp.asarray(np.asarray(a))  # noqa: E731
    crowded = dataclasses.replace(
        arrays,
        obstacles=uncommitted(arrays.obstacles.at[0, :3].set(sphere)),
        block_pos=uncommitted(arrays.block_pos.at[:, 1].set(p_b[0])),
        block_rot=uncommitted(arrays.block_rot.at[:, 1].set(r_b[0])),
        table_height=uncommitted(sphere[2]),
    )
    cases.append((crowded, x_motion))
    margin = weights.collision_margin
    d_uppers = tuple(jnp.asarray(rng.normal(size=u.shape)) for u in uppers)
    k = x_top.shape[0]
    lower_jacobian = (
        jnp.asarray(rng.normal(size=(k, *x_motion.shape))),
        jnp.asarray(rng.normal(size=(k, uppers[0].size))),
    )

    @jax.jit
    def top_terms(arrays, x_motion):
        """The top objective's gradient and Hessian along `lower_jacobian`: from the contacts, and by jax.hessian."""
        params, lowers = (arrays, weights), (x_motion, uppers[0])
        d_motion, d_pose = lower_jacobian
        phi = lambda v: problem.levels.grasp_objective(  # noqa: E731
            x_top + v, (x_motion + jnp.tensordot(v, d_motion, 1), uppers[0] + v @ d_pose), (), params
        )
        zero = jnp.zeros_like(x_top)
        contact = problem.levels.grasp_newton_terms(x_top, lowers, lower_jacobian, (), params, 64)
        return contact, (jax.grad(phi)(zero), jax.hessian(phi)(zero))

    @jax.jit
    def gradient_tangents(arrays, x_motion):
        """The motion gradient's derivative along `d_uppers`: from the contacts, and by jax.grad through every pair."""
        params = (arrays, weights)
        contact = lambda up: problem.levels.motion_gradient(x_motion, up, params, 64)  # noqa: E731
        every = lambda up: jax.grad(problem.levels.motion_objective)(x_motion, (), up, params)  # noqa: E731
        return jax.jvp(contact, (uppers,), (d_uppers,))[1], jax.jvp(every, (uppers,), (d_uppers,))[1]

    @jax.jit  # op by op, the per-step pair groups took most of this test's time
    def contacts(arrays, x_motion):
        """Whether each pair group has a contact at some step, and the most residuals above zero at a step."""
        q = terms.trajectory(arrays, x_motion, uppers[0])

        def step(q_i, t):
            clearances = terms.step_clearances(robot, layout, arrays, q_i, t, grasps, h_rot, h_pos)
            residuals = terms.step_residuals(robot, layout, arrays, q_i, t, grasps, h_rot, h_pos, weights)
            return jnp.stack([jnp.any(a & (c < margin)) for c, a in clearances]), jnp.sum(residuals > 0)

        groups, counts = jax.vmap(step)(q, jnp.arange(q.shape[0]))
        return jnp.any(groups, axis=0), jnp.max(counts)

    groups_in_contact, most_contacts = set(), []
    for arrays, x_motion in cases:
        params = (arrays, weights)
        groups, most = contacts(arrays, x_motion)
        groups_in_contact |= set(np.flatnonzero(np.asarray(groups)).tolist())
        most_contacts.append(int(most))
        tangent, tangent_all = gradient_tangents(arrays, x_motion)
        for ours, every in zip(*top_terms(arrays, x_motion), strict=True):
            np.testing.assert_allclose(ours, every, rtol=1e-10, atol=1e-10 * np.max(np.abs(every)))
        np.testing.assert_allclose(tangent, tangent_all, rtol=1e-10, atol=1e-10 * np.max(np.abs(tangent_all)))
        for exact in (False, True):
            g_all, blocks_all = newton_terms(x_motion, uppers, params, exact, 0)
            g, blocks = newton_terms(x_motion, uppers, params, exact, 64)
            np.testing.assert_allclose(g, g_all, rtol=1e-10, atol=1e-10 * np.max(np.abs(g_all)))
            for band, band_all in zip(blocks, blocks_all, strict=True):
                np.testing.assert_allclose(band, band_all, rtol=1e-10, atol=1e-10 * np.max(np.abs(band_all)))
    assert groups_in_contact == set(range(len(terms.PAIR_GROUPS))), groups_in_contact
    assert min(most_contacts) > 0 and sorted(most_contacts)[1] <= 64 < max(most_contacts), most_contacts
