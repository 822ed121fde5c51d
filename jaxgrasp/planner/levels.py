"""The three levels of the paper (eq. 4) as `multilevel.Level`s for one scene layout.

- motion (bottom): x_motion `(n + 1, dof)`; O_motion = smooth + slow + limits + collision at every step.
- pose (mid): x_pose, the keyframe configurations; O_pose = IK + limits + rest + keyframe collision.
- grasp (top): x_top, grasps and handover poses; O_grasp = in-block penalty + the lower levels'
  collision, smoothness, slowness, limits and IK terms on the re-solved trajectory (sec. IV-C).
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np

from ..multilevel import (
    BandedBlocks,
    BandedHessian,
    BlockDiagonalHessian,
    DenseHessian,
    Level,
    MultilevelProblem,
    NewtonOptions,
)
from ..objectives import slowness, smoothness
from ..robots import Robot
from ..scene.grasp import in_block_penalty
from . import terms
from .contacts import contact_gradient, contact_newton_terms, contact_top_terms
from .layout import Layout
from .options import ANGLE_LENGTH, PlanOptions, Weights


@dataclasses.dataclass(frozen=True, eq=False)  # hashed by identity: it holds arrays
class PlannerLevels:
    """Objectives of one layout; `params = (ProblemArrays, Weights)` is the traced argument."""

    robot: Robot
    layout: Layout

    # ---- bottom: motion -------------------------------------------------------------------------------
    def motion_step_residuals(self, q_i, step, x_top, params):
        """Residuals r of one step's limit and collision terms (their sum of squares)."""
        arrays, w = params
        grasps, h_rot, h_pos = terms.split_top(self.layout, arrays, x_top)
        limit = terms.weighted_limit_residuals(arrays, q_i, w)
        collision = terms.step_residuals(self.robot, self.layout, arrays, q_i, step, grasps, h_rot, h_pos, w)
        return jnp.concatenate([limit, collision])

    def motion_step_terms(self, q_i, step, x_top, params):
        return jnp.sum(jnp.square(self.motion_step_residuals(q_i, step, x_top, params)))

    def motion_terms(self, q, x_top, params, with_collision: bool = True) -> dict[str, jax.Array]:
        """The motion level's terms at the trajectory q; `with_collision=False` (static) leaves out the pairs'."""
        arrays, w = params
        out = dict(
            smooth=w.smooth * smoothness(q),
            slow=w.slow * slowness(q, arrays.velocity_weights.astype(q.dtype)),
            limits=w.limits * terms.limits(arrays, q, w),
        )
        if not with_collision:
            return out
        grasps, h_rot, h_pos = terms.split_top(self.layout, arrays, x_top)
        collision = jax.vmap(
            lambda qi, s: terms.step_collision(self.robot, self.layout, arrays, qi, s, grasps, h_rot, h_pos, w)
        )(q, jnp.arange(q.shape[0]))
        return {**out, "collision": jnp.sum(collision)}

    def motion_objective(self, x_motion, lowers, uppers, params):
        x_pose, x_top = uppers
        arrays, _ = params
        q = terms.trajectory(arrays, x_motion, x_pose)
        placeholder = 0.5 * jnp.sum(jnp.where(arrays.pinned, x_motion, 0.0) ** 2)
        return sum(self.motion_terms(q, x_top, params).values()) + placeholder

    def motion_blocks(self, x_motion, uppers, params, exact: bool, contact_rows: int = 0) -> BandedBlocks:
        """Time-step blocks of the motion Hessian: constant quadratic bands plus per-step collision/limits."""
        return self.motion_newton_terms(x_motion, uppers, params, exact, contact_rows)[1]

    def motion_newton_terms(
        self, x_motion, uppers, params, exact: bool, contact_rows: int = 0
    ) -> tuple[jax.Array, BandedBlocks]:
        """The motion objective's gradient and Hessian blocks, the per-step terms' part of both from one pass.

        `exact`: the true Hessian of each step's terms, with their gradient, from one forward-over-reverse pass.
        Otherwise Gauss-Newton's 2 J^T J of the step residuals (positive semi-definite), and since the step
        terms are sums of squares, their gradient 2 J^T r from the same Jacobian. `contact_rows` > 0: either one
        from each step's collision residuals above zero only (`planner.contacts`, the same result). Only the
        quadratic smoothness and slowness terms are differentiated on their own (cheap: no kinematics).
        """
        x_pose, x_top = uppers
        q = terms.trajectory(params[0], x_motion, x_pose)
        if contact_rows > 0:
            per_step, g_steps = contact_newton_terms(self.robot, self.layout, q, x_top, params, contact_rows, exact)
        elif exact:
            per_step, g_steps = self._motion_step_hessians(q, x_top, params)
        else:
            per_step, g_steps = self._motion_gauss_newton(q, x_top, params)
        return self._motion_gradient(x_motion, q, g_steps, params), self._motion_bands(per_step, params)

    def motion_gradient(self, x_motion, uppers, params, contact_rows: int):
        """The motion objective's gradient, the per-step terms' part from each step's residuals above zero only
        (`planner.contacts.contact_gradient`; `contact_rows` > 0): the sensitivities' right-hand sides are its
        forward derivative in the uppers, which then runs through the contacts instead of every pair."""
        x_pose, x_top = uppers
        q = terms.trajectory(params[0], x_motion, x_pose)
        g_steps = contact_gradient(self.robot, self.layout, q, x_top, params, contact_rows)
        return self._motion_gradient(x_motion, q, g_steps, params)

    def _motion_gradient(self, x_motion, q, g_steps, params):
        """The motion objective's gradient from its per-step terms' part `(T, dof)`."""
        arrays, w = params
        velocity_weights = arrays.velocity_weights.astype(q.dtype)
        quadratic = jax.grad(lambda q_: w.smooth * smoothness(q_) + w.slow * slowness(q_, velocity_weights))(q)
        # Pinned entries hold keyframe values in q; their x_motion entries only see the placeholder term.
        return jnp.where(arrays.pinned, x_motion, quadratic + g_steps)

    def _motion_gauss_newton(self, q, x_top, params):
        """Every step's Gauss-Newton block `2 J^T J` `(T, dof, dof)` and gradient `2 J^T r` `(T, dof)`."""
        jac, residuals = self._motion_step_jacobians(q, x_top, params)
        return 2 * jnp.einsum("tri,trj->tij", jac, jac), 2 * jnp.einsum("tri,tr->ti", jac, residuals)

    def _motion_step_jacobians(self, q, x_top, params):
        """Every step's residual Jacobian `(T, R, dof)` and residuals `(T, R)` (the primal of the same pass)."""

        def with_value(q_i, step):
            r = self.motion_step_residuals(q_i, step, x_top, params)
            return r, r

        return jax.vmap(jax.jacfwd(with_value, has_aux=True))(q, jnp.arange(q.shape[0]))

    def _motion_step_hessians(self, q, x_top, params):
        """Every step's terms' Hessian `(T, dof, dof)` and gradient `(T, dof)` (the primal of the same pass)."""

        def with_value(q_i, step):
            g = jax.grad(self.motion_step_terms)(q_i, step, x_top, params)
            return g, g

        return jax.vmap(jax.jacfwd(with_value, has_aux=True))(q, jnp.arange(q.shape[0]))

    def _motion_bands(self, per_step, params) -> BandedBlocks:
        """The banded motion Hessian from the per-step blocks `(T, dof, dof)` of the limit and collision terms."""
        arrays, w = params
        T, dof = per_step.shape[:2]
        n = T - 1
        dtype = per_step.dtype
        # Smoothness 2 n^3 L^T L (L: second differences) as three scalar bands.
        band = _second_difference_bands(T).astype(dtype)
        eye = jnp.eye(dof, dtype=dtype)
        diag = w.smooth * 2 * n**3 * band[0][:, None, None] * eye + per_step
        sub1 = w.smooth * 2 * n**3 * band[1][:, None, None] * eye
        sub2 = w.smooth * 2 * n**3 * band[2][:, None, None] * eye
        # Slowness n sum_i w_i (q_{i+1} - q_i)^2.
        vw = 2 * n * w.slow * arrays.velocity_weights.astype(dtype)
        diag = diag + jax.vmap(jnp.diag)(
            jnp.concatenate([vw, jnp.zeros((1, dof), dtype)]) + jnp.concatenate([jnp.zeros((1, dof), dtype), vw])
        )
        sub1 = sub1 - jax.vmap(jnp.diag)(jnp.concatenate([jnp.zeros((1, dof), dtype), vw]))
        # Pinned entries are placeholders: their rows decouple with unit curvature.
        free = (~arrays.pinned).astype(dtype)
        free_prev1 = jnp.concatenate([jnp.zeros((1, dof), dtype), free[:-1]])
        free_prev2 = jnp.concatenate([jnp.zeros((2, dof), dtype), free[:-2]])
        diag = free[:, :, None] * diag * free[:, None, :] + jax.vmap(jnp.diag)(1 - free)
        sub1 = free[:, :, None] * sub1 * free_prev1[:, None, :]
        sub2 = free[:, :, None] * sub2 * free_prev2[:, None, :]
        return BandedBlocks(diag, sub1, sub2)

    # ---- mid: poses ------------------------------------------------------------------------------------
    def keyframe_collisions(self, x_pose, x_top, params) -> jax.Array:
        """Collision term of each keyframe: its arm's spheres against the scene, shape (keyframes,)."""
        arrays, w = params
        robot, layout = self.robot, self.layout
        q_kf = terms.keyframe_configurations(layout, arrays, x_pose)
        grasps, h_rot, h_pos = terms.split_top(layout, arrays, x_top)
        arms = jnp.asarray([k.arm for k in layout.keyframes])
        steps = jnp.asarray([k.step for k in layout.keyframes])
        # Each keyframe through its arm's pairs alone (`terms.clearances_at`); one batch, so one copy in the program.
        return jax.vmap(
            lambda q, s, a: terms.step_collision(robot, layout, arrays, q, s, grasps, h_rot, h_pos, w, arm=a)
        )(q_kf, steps, arms)

    def pose_objective(self, x_pose, lowers, uppers, params):
        (x_top,) = uppers
        arrays, w = params
        q_kf = terms.keyframe_configurations(self.layout, arrays, x_pose)
        rest = w.rest * jnp.sum((q_kf - arrays.q_home.astype(q_kf.dtype)) ** 2)
        return (
            w.ik * terms.keyframe_ik(self.robot, self.layout, arrays, x_pose, x_top, w)
            + w.limits * terms.limits(arrays, q_kf, w)
            + w.keyframe_collision * jnp.sum(self.keyframe_collisions(x_pose, x_top, params))
            + rest
        )

    def pose_hessian(self, max_step: float) -> BlockDiagonalHessian | DenseHessian:
        # Keyframes are independent given the grasps: one block per keyframe when the arms are alike.
        sizes = {len(self.layout.arm_joints[k.arm]) for k in self.layout.keyframes}
        if len(sizes) == 1:
            return BlockDiagonalHessian(sizes.pop(), max_step=max_step)
        return DenseHessian(max_step=max_step)

    # ---- top: grasps -----------------------------------------------------------------------------------
    def grasp_terms(self, x_top, x_motion, x_pose, params, with_collision: bool = True) -> dict[str, jax.Array]:
        arrays, w = params
        grasps, _, _ = terms.split_top(self.layout, arrays, x_top)
        q = terms.trajectory(arrays, x_motion, x_pose)
        out = self.motion_terms(q, x_top, params, with_collision)
        out["ik"] = w.ik * terms.keyframe_ik(self.robot, self.layout, arrays, x_pose, x_top, w)
        out["grasp"] = w.grasp * jnp.sum(
            jax.vmap(in_block_penalty, in_axes=(0, 0, None))(
                grasps, arrays.block_half.astype(x_top.dtype), jnp.stack([w.grasp_margin, w.grasp_margin_y])
            )
        )
        handover = x_top[3 * self.layout.num_grasps :]
        out["handover"] = w.handover_regularization * jnp.sum(handover**2)
        return out

    def grasp_objective(self, x_top, lowers, uppers, params):
        x_motion, x_pose = lowers
        return sum(self.grasp_terms(x_top, x_motion, x_pose, params).values())

    def grasp_newton_terms(self, x_top, lowers, tangents, uppers, params, contact_rows: int):
        """The top objective's gradient and Hessian in v at 0 along the lower solutions' linearised map
        (`DenseHessian.newton_terms`; `tangents` their sensitivities, a leading axis per top variable): the collision
        part from each step's residuals above zero only (`planner.contacts.contact_top_terms`), the rest by autodiff
        (no pairs: cheap)."""
        x_motion, x_pose = lowers
        d_motion, d_pose = tangents
        arrays, _ = params

        def rest(v):
            moved = (x_motion + jnp.tensordot(v, d_motion, 1), x_pose + v @ d_pose)
            return sum(self.grasp_terms(x_top + v, *moved, params, with_collision=False).values())

        # The terms without pairs' gradient as the primal of its own Jacobian: one pass for both.
        rest_gradient = lambda v: (jax.grad(rest)(v),) * 2  # noqa: E731
        rest_hessian, rest_grad = jax.jacfwd(rest_gradient, has_aux=True)(jnp.zeros_like(x_top))
        q = terms.trajectory(arrays, x_motion, x_pose)
        # The trajectory is linear in (x_motion, x_pose): its sensitivities are the map of theirs.
        dq = jax.vmap(lambda dm, dp: terms.trajectory(arrays, dm, dp), out_axes=-1)(d_motion, d_pose)
        g, h = contact_top_terms(self.robot, self.layout, q, dq, x_top, params, contact_rows)
        return rest_grad + g, rest_hessian + h

    def top_step_scale(self) -> tuple[float, ...]:
        """Metres per unit of each top-level variable: 1 for positions, `ANGLE_LENGTH` for angles."""
        grasp = (1.0, 1.0, ANGLE_LENGTH) * self.layout.num_grasps
        return grasp + (1.0, 1.0, 1.0, ANGLE_LENGTH, ANGLE_LENGTH, ANGLE_LENGTH) * self.layout.num_handovers

    def problem(self, options: PlanOptions) -> MultilevelProblem:
        return MultilevelProblem(
            (
                Level(
                    self.motion_objective,
                    BandedHessian(
                        functools.partial(self.motion_blocks, contact_rows=options.contact_rows),
                        dense=options.motion_solver == "dense",
                        newton_terms=functools.partial(self.motion_newton_terms, contact_rows=options.contact_rows),
                        exact_newton=options.motion_hessian == "exact",
                        gradient=(
                            functools.partial(self.motion_gradient, contact_rows=options.contact_rows)
                            if options.contact_rows > 0
                            else None
                        ),
                    ),
                    NewtonOptions(max_steps=options.max_motion_iterations),
                    name="motion",
                ),
                Level(
                    self.pose_objective,
                    self.pose_hessian(options.max_pose_step),
                    NewtonOptions(max_steps=options.max_pose_iterations),
                    uses_lower=False,
                    name="pose",
                ),
                Level(
                    self.grasp_objective,
                    DenseHessian(
                        max_step=options.max_grasp_step,
                        step_scale=self.top_step_scale(),
                        negative_stretch=options.negative_curvature_stretch,
                        secant=options.secant,
                        exact=options.exact_hessian,
                        tensor_levels=(1,) if options.keyframe_curvature else (),
                        newton_terms=(
                            functools.partial(self.grasp_newton_terms, contact_rows=options.contact_rows)
                            if options.contact_rows > 0
                            else None
                        ),
                    ),
                    NewtonOptions(
                        max_steps=options.max_iterations,
                        objective_rtol=options.objective_rtol,
                        line_search_trials=options.line_search_trials,
                        hinge_step=options.hinge_step,
                    ),
                    name="grasp",
                ),
            )
        )


def tolerances(w: Weights):
    return (w.tol_motion, w.tol_pose, w.tol_grasp)


def _second_difference_bands(T: int) -> jnp.ndarray:
    """Bands (diag, sub1, sub2) of L^T L for the (T-2, T) second-difference matrix L."""
    L = np.zeros((T - 2, T))
    for i in range(T - 2):
        L[i, i : i + 3] = (1.0, -2.0, 1.0)
    M = L.T @ L
    diag = np.diag(M)
    sub1 = np.concatenate([[0.0], np.diag(M, -1)])
    sub2 = np.concatenate([[0.0, 0.0], np.diag(M, -2)])
    return jnp.asarray(np.stack([diag, sub1, sub2]))
