"""The peer pipeline a user would otherwise write with PyRoki: IK at the centre grasp, then trajectory optimization.

Built after PyRoki's own examples (basic IK, IK with collision, trajopt): jaxls least squares with
Levenberg-Marquardt, joint limits and collisions as augmented-Lagrangian constraints. The robot is the URDF
written by `ur5_peer_urdf.py` with jaxgrasp's collision spheres (`RobotCollision.from_sphere_decomposition`),
so both planners see the same geometry. Modelled, with jaxgrasp's 0.01 m margin:

- IK (pick and place, solved together): TCP pose, rest pose (home), joint limits, self-collision, and soft
  costs for the robot against the obstacle spheres and the table (the gripper may touch the table there).
- Trajectory (n + 1 configurations): PyRoki's velocity, five-point acceleration and rest costs; the
  endpoints equal to the IK solutions; joint limits; on the inner steps, the moving spheres against the
  obstacles and the table (the gripper excluded near pick and place, as in jaxgrasp), the carried block
  (jaxgrasp's block spheres, rigidly attached to the TCP at the centre grasp) against obstacles and table;
  self-collision with jaxgrasp's sphere pairs.

Not modelled: the arm against the carried block (the gripper holds it), joint velocity limits (jaxgrasp has
none either).
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import jax_dataclasses as jdc
import jaxlie
import jaxls
import numpy as np
import pyroki as pk
from loguru import logger
from pyroki.collision import HalfSpace, RobotCollision, Sphere, colldist_from_sdf
from ur5_peer_urdf import TCP_LINK, load_peer_robot

from jaxgrasp import PlanningProblem
from jaxgrasp.robots.kinematics import sphere_centers
from jaxgrasp.scene.grasp import block_in_tcp

logger.disable("jaxls")  # one INFO line per problem analysed
logger.disable("pyroki")

MARGIN = 0.01  # m, jaxgrasp's collision_margin
# Weights from PyRoki's examples (basic IK: pose 50 / 10; IK with collision: collision 10, self 5; trajopt:
# rest 0.01, velocity 1, acceleration 0.1).
IK_POSITION_WEIGHT, IK_ORIENTATION_WEIGHT = 50.0, 10.0
REST_WEIGHT, COLLISION_WEIGHT, SELF_COLLISION_WEIGHT = 0.01, 10.0, 5.0
VELOCITY_WEIGHT, ACCELERATION_WEIGHT = 1.0, 0.1


@jdc.pytree_dataclass
class PeerModel:
    """PyRoki robot and collision model plus the per-step masks of one task structure (spheres in PyRoki order)."""

    robot: pk.Robot
    coll: RobotCollision
    home: jax.Array  # (dof,)
    moving: jax.Array  # (S,) spheres that some joint moves (the base sphere does not)
    table_active: jax.Array  # (T, S) robot spheres checked against the table at each step
    block_active: jax.Array  # (T,) steps where the carried block is checked against obstacles and table
    block_local: jax.Array  # (K, 3) block sphere centres in the TCP frame at the centre grasp
    block_radius: jax.Array  # (K,)
    tcp: jdc.Static[int]


def peer_model(problem: PlanningProblem) -> PeerModel:
    """The PyRoki model for a one-block UR5 pick-and-place structure, checked against jaxgrasp's spheres."""
    robot, urdf = load_peer_robot()
    decomposition, order = {}, []
    ours = problem.robot
    for link in robot.links.names:  # PyRoki orders the spheres by link, then as listed
        spheres = [c for c in urdf.link_map[link].collisions if c.geometry.sphere is not None]
        decomposition[link] = dict(
            centers=[c.origin[:3, 3].tolist() for c in spheres], radii=[c.geometry.sphere.radius for c in spheres]
        )
        order += [s for s in range(ours.num_spheres) if ours.body_names[ours.sphere_body[s]] == link]
    coll = RobotCollision.from_sphere_decomposition(decomposition, urdf)
    order = np.array(order)
    rank = np.argsort(order)  # jaxgrasp sphere index -> PyRoki sphere index
    pairs = rank[ours.self_pair_index]
    coll = jdc.replace(coll, active_idx_i=tuple(pairs[:, 0].tolist()), active_idx_j=tuple(pairs[:, 1].tolist()))
    arrays = problem.arrays
    home = np.asarray(arrays.q_home)
    at_home = coll.at_config(robot, jnp.asarray(home))
    gap = max(
        np.abs(
            np.asarray(at_home.pose.translation()) - np.asarray(sphere_centers(ours, jnp.asarray(home)))[order]
        ).max(),
        np.abs(np.asarray(at_home.radius) - np.asarray(ours.sphere_radius)[order]).max(),
    )
    if gap > 1e-9:
        raise AssertionError(f"PyRoki's spheres differ from jaxgrasp's by {gap:.3g} m at home")
    if problem.layout.num_blocks != 1 or len(problem.layout.keyframes) != 2:
        raise ValueError("the PyRoki peer handles one block picked and placed once")
    r_tb, p_tb = (np.asarray(a) for a in block_in_tcp(jnp.zeros(3)))
    valid = np.asarray(arrays.block_sphere_valid[0])
    local = np.asarray(arrays.block_sphere_local[0])[valid]
    return PeerModel(
        robot=robot,
        coll=coll,
        home=jnp.asarray(home),
        moving=jnp.asarray(np.asarray(arrays.sphere_moves)[order], float),
        table_active=jnp.asarray(np.asarray(arrays.robot_table_active)[:, order] & bool(arrays.has_table), float),
        block_active=jnp.asarray(np.asarray(arrays.block_env_active)[:, 0], float),
        block_local=jnp.asarray(local @ r_tb.T + p_tb),
        block_radius=jnp.asarray(np.asarray(arrays.block_sphere_radius[0])[valid]),
        tcp=robot.links.names.index(TCP_LINK),
    )


def _world(obstacles: jax.Array, table_height: jax.Array) -> tuple[Sphere, HalfSpace]:
    table = HalfSpace.from_point_and_normal(jnp.array([0.0, 0.0, 1.0]) * table_height, jnp.array([0.0, 0.0, 1.0]))
    return Sphere.from_center_and_radius(obstacles[:, :3], obstacles[:, 3]), table


def _masked_world_residual(vals, robot, coll, var, world, mask, margin, weight=1.0):
    # PyRoki's world_collision_residual, restricted to the spheres in `mask` (S,).
    dist = coll.compute_world_collision_distance(robot, vals[var], world)
    return (-colldist_from_sdf(dist, margin) * mask[:, None] * weight).flatten()


masked_world_cost = jaxls.Cost.factory(_masked_world_residual)
masked_world_constraint = jaxls.Cost.factory(kind="constraint_leq_zero")(_masked_world_residual)


@jaxls.Cost.factory(kind="constraint_leq_zero")
def carried_block_constraint(vals, robot, var, tcp, local, radius, obstacles, table, active, margin):
    """The block's spheres, fixed in the TCP frame, against the obstacle spheres and the table (<= 0 when clear)."""
    T_world_tcp = jaxlie.SE3(robot.forward_kinematics(vals[var])[tcp])
    block = Sphere.from_center_and_radius(local, radius).transform(T_world_tcp)
    dist = jnp.concatenate(
        [
            pk.collision.collide(block.reshape((-1, 1)), obstacles.reshape((1, -1))).ravel(),
            pk.collision.collide(table, block),
        ]
    )
    return -colldist_from_sdf(dist, margin) * active


@jaxls.Cost.factory(kind="constraint_eq_zero")
def fixed_configuration(vals, var, q):
    return vals[var] - q


@jax.jit
def solve_ik(model: PeerModel, Ts_world_target: jax.Array, obstacles: jax.Array, table_height: jax.Array) -> jax.Array:
    """Pick and place configurations `(2, dof)` for TCP targets `(2, 7)` (wxyz_xyz), from home."""
    robot, coll = jax.tree.map(lambda x: x[None], model.robot), jax.tree.map(lambda x: x[None], model.coll)
    spheres, table = _world(obstacles, table_height)
    q = robot.joint_var_cls(jnp.arange(2))
    # At pick and place the gripper may touch the table (step 0 and step n of the table mask).
    table_mask = model.table_active[jnp.array([0, -1])]
    costs = [
        pk.costs.pose_cost(
            robot,
            q,
            jaxlie.SE3(Ts_world_target),
            jnp.array([model.tcp], jnp.int32),
            IK_POSITION_WEIGHT,
            IK_ORIENTATION_WEIGHT,
        ),
        pk.costs.rest_cost(q, model.home[None], REST_WEIGHT),
        pk.costs.limit_constraint(robot, q),
        pk.costs.self_collision_cost(robot, coll, q, MARGIN, SELF_COLLISION_WEIGHT),
        masked_world_cost(
            robot, coll, q, jax.tree.map(lambda x: x[None], spheres), model.moving[None], MARGIN, COLLISION_WEIGHT
        ),
        masked_world_cost(robot, coll, q, jax.tree.map(lambda x: x[None], table), table_mask, MARGIN, COLLISION_WEIGHT),
    ]
    sol = jaxls.LeastSquaresProblem(costs=costs, variables=[q]).analyze().solve(verbose=False)
    return sol[q]


@functools.partial(jax.jit, static_argnames="max_iterations")
def solve_trajopt(
    model: PeerModel, q_ends: jax.Array, obstacles: jax.Array, table_height: jax.Array, max_iterations: int = 100
) -> jax.Array:
    """Trajectory `(n + 1, dof)` from `q_ends[0]` to `q_ends[1]`, started on the straight line between them.

    `max_iterations`: Levenberg-Marquardt steps (jaxls' default 100; the solves checked all ran to the cap).
    """
    num = model.table_active.shape[0]
    dt = 1.0 / (num - 1)
    robot, coll = jax.tree.map(lambda x: x[None], model.robot), jax.tree.map(lambda x: x[None], model.coll)
    spheres, table = _world(obstacles, table_height)
    var = robot.joint_var_cls
    q, inner = var(jnp.arange(num)), var(jnp.arange(1, num - 1))
    steps = jnp.arange(2, num - 2)
    costs = [
        pk.costs.rest_cost(q, model.home[None], REST_WEIGHT),
        pk.costs.smoothness_cost(var(jnp.arange(1, num)), var(jnp.arange(num - 1)), VELOCITY_WEIGHT),
        pk.costs.five_point_acceleration_cost(
            var(steps), var(steps + 2), var(steps + 1), var(steps - 1), var(steps - 2), dt, ACCELERATION_WEIGHT
        ),
        pk.costs.self_collision_cost(robot, coll, q, MARGIN, SELF_COLLISION_WEIGHT),
        fixed_configuration(var(jnp.array([0, num - 1])), q_ends),
        pk.costs.limit_constraint(robot, q),
        masked_world_constraint(
            robot, coll, inner, jax.tree.map(lambda x: x[None], spheres), model.moving[None], MARGIN
        ),
        masked_world_constraint(
            robot, coll, inner, jax.tree.map(lambda x: x[None], table), model.table_active[1:-1], MARGIN
        ),
        carried_block_constraint(
            robot,
            inner,
            model.tcp,
            model.block_local[None],
            model.block_radius[None],
            jax.tree.map(lambda x: x[None], spheres),
            jax.tree.map(lambda x: x[None], table),
            model.block_active[1:-1],
            MARGIN,
        ),
    ]
    init = jnp.linspace(q_ends[0], q_ends[1], num)
    sol = (
        jaxls.LeastSquaresProblem(costs=costs, variables=[q])
        .analyze()
        .solve(
            initial_vals=jaxls.VarValues.make([q.with_value(init)]),
            termination=jaxls.TerminationConfig(max_iterations=max_iterations),
            verbose=False,
        )
    )
    return sol[q]


def plan(
    model: PeerModel, Ts_world_target: np.ndarray, obstacles: np.ndarray, table_height: float, max_iterations: int = 100
) -> np.ndarray:
    """IK at the two targets `(2, 7)` (wxyz_xyz), then the trajectory between them: `(n + 1, dof)`."""
    obstacles, table_height = jnp.asarray(obstacles), jnp.asarray(table_height)
    q_ends = solve_ik(model, jnp.asarray(Ts_world_target), obstacles, table_height)
    return np.asarray(solve_trajopt(model, q_ends, obstacles, table_height, max_iterations))
