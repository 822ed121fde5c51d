"""How a level builds its Newton system and its implicit (sensitivity) linear solve.

`DenseHessian` suits small levels (grasp parameters): it uses the paper's
positive-definite approximation of the total Hessian, H ~ J^T (d^2 O / dz^2) J with z = (lower solutions,
own variables) and J = dz/dx their exact sensitivities (no tensor terms), with eigenvalues clipped to stay
positive definite. `BlockDiagonalHessian` suits a level whose objective separates into independent blocks
(keyframe configurations given the grasps): its Hessian is recovered from `block_size` Hessian-vector products,
whatever the number of blocks. `BandedHessian` suits a trajectory level without levels below it: the caller supplies
its Hessian as time-step blocks (exact ones for sensitivities, positive semi-definite ones for Newton).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
from jax.flatten_util import ravel_pytree

from . import linalg
from .banded import BandedBlocks, banded_cholesky, banded_matvec, banded_solve, banded_to_dense

Objective = Callable[..., jax.Array]  # objective(x, lowers, uppers, params) -> scalar
LowerTangent = Callable[[Any], Any]  # dx -> tangent of the lower solutions


def _directional(fn, uppers, params, d_uppers, d_params):
    """Directional derivative of fn(uppers, params); `d_params=None` means params are held fixed."""
    if d_params is None:
        return jax.jvp(lambda up: fn(up, params), (uppers,), (d_uppers,))[1]
    return jax.jvp(fn, (uppers, params), (d_uppers, d_params))[1]


def _total_gradient(objective, solve_below, lowers):
    """G(x, uppers, params) = d/dx O(x, lowers*(x, uppers, params), uppers, params), lowers re-solved from `lowers`."""

    def total_gradient(xk, up, pa):
        def reduced(xk_):
            low = lowers if solve_below is None else solve_below(xk_, lowers, up, pa)
            return objective(xk_, low, up, pa)

        return jax.grad(reduced)(xk)

    return total_gradient


def clip_eigenvalues(
    h: jax.Array, rel: float, abs_: float, negative_stretch: float = 1.0
) -> tuple[jax.Array, jax.Array]:
    """Symmetric eigen-decomposition with |lambda| floored at rel*max|lambda| + abs_, and the magnitudes of
    negative eigenvalues divided by `negative_stretch`.

    Taking |lambda| where the approximation has negative curvature keeps the step length set by the
    curvature's size (as in saddle-free Newton) instead of by the floor. Along such an eigenvector the objective
    falls faster than that convex model says, so its full steps are accepted but short, and Newton walks down a
    concave stretch one short step per iteration; `negative_stretch` > 1 makes those steps longer.
    """
    h = 0.5 * (h + h.T)
    lam, vec = jnp.linalg.eigh(h)
    floor = rel * jnp.max(jnp.abs(lam)) + abs_
    magnitude = jnp.maximum(jnp.abs(lam), floor)
    if negative_stretch == 1.0:  # static: the plain saddle-free step traces no extra work
        return magnitude, vec
    return jnp.where(lam < 0, magnitude / negative_stretch, magnitude), vec


def bounded_step(d: jax.Array, max_step: float, scale: tuple[float, ...] | None = None) -> jax.Array:
    """d scaled down (never up) so that its largest entry is at most `max_step` in magnitude (entry i measured
    as |d_i| * scale[i] when `scale` is given: variables of mixed units).

    A positive scaling of a descent direction is still one, and near a minimum, where Newton steps are
    short, it changes nothing. Far from one it keeps a step inside the region where the local model holds:
    with eigenvalue magnitudes taken on negative curvature, a small |lambda| makes a long step that can jump
    to another basin (in inverse kinematics, a joint driven into its limit).
    """
    if max_step == float("inf"):  # static: unbounded levels trace no extra work
        return d
    size = jnp.abs(d) if scale is None else jnp.abs(d) * jnp.asarray(scale, d.dtype)
    largest = jnp.max(size, axis=-1, keepdims=True)
    return d * jnp.minimum(1.0, max_step / jnp.maximum(largest, jnp.finfo(d.dtype).tiny))


def _finite(tree) -> jax.Array:
    """Whether every entry of a pytree is finite (a Cholesky factor is NaN where its matrix is not positive
    definite)."""
    return jnp.all(jnp.stack([jnp.all(jnp.isfinite(a)) for a in jax.tree.leaves(tree)]))


@dataclasses.dataclass(frozen=True)
class DenseHessian:
    """Dense Newton system for a flat variable vector `(d,)`.

    - `eig_rel`, `eig_abs`: eigenvalue floor of the approximate Hessian (regularisation where it is not
      positive definite).
    - `max_step`: the largest entry a step may have (`bounded_step`; inf: Newton's own step), entry i measured
      as |d_i| * `step_scale`[i] when `step_scale` is given.
    - `negative_stretch`: factor on the step along eigenvectors of negative curvature (`clip_eigenvalues`; 1:
      saddle-free Newton's |lambda|). The line search still checks the longer step, and `max_step` bounds it.
    - `exact`: use the exact total Hessian instead (second derivatives through the re-solved lower levels,
      tensor terms included; `exact_system`), floored the same way: quadratic convergence near a minimum, at
      the price of second-order sensitivities of the levels below.
    - `secant`: add a structured secant correction A for the tensor terms the approximation leaves out:
      after each accepted step s with gradient change y, A is updated (Powell's symmetric Broyden update) so
      that (J^T (d^2 O / dz^2) J + A) s = y, and Newton uses the floored magnitudes of the sum. Without it the
      approximation converges linearly near the optimum; with it, superlinearly (Dennis, Gay and Welsch's
      structured quasi-Newton idea).
    - `tensor_levels`: indices (bottom first) of levels below whose solution maps' second-order (tensor) terms the
      approximation adds back, by the adjoint method (`MultilevelProblem.map_curvature`). Each must be the bottom
      level or one that does not read the levels below it. The sum is the exact total Hessian when every other
      level below has a zero adjoint: when this level's objective holds that level's objective whole and reads
      its variables nowhere else, so that its gradient there vanishes at the level's minimum (envelope theorem).
    - `newton_terms(x, lowers, lower_jacobian, uppers, params) -> (gradient, hessian)`, if given, returns the
      gradient and Hessian in v at 0 of phi(v) = objective(x + v, lowers + lower_jacobian v, uppers, params), with
      `lower_jacobian` the lowers' pytree with a leading axis per own variable (their exact sensitivities), in a
      form cheaper than `jax.hessian` through phi: the approximate Hessian J^T (d^2 O / dz^2) J and its gradient.
    """

    eig_rel: float = 1e-8
    eig_abs: float = 1e-9
    max_step: float = float("inf")
    step_scale: tuple[float, ...] | None = None
    negative_stretch: float = 1.0
    secant: bool = False
    exact: bool = False
    tensor_levels: tuple[int, ...] = ()
    newton_terms: Callable[..., tuple[jax.Array, jax.Array]] | None = None

    def initial_memory(self, x: jax.Array):
        """Secant state: previous iterate, its gradient, the correction A, and whether they are set."""
        return x, jnp.zeros_like(x), jnp.zeros((x.shape[0], x.shape[0]), x.dtype), jnp.bool_(False)

    def secant_system(self, objective, lower_tangent, x, lowers, uppers, params, memory, curvature=None):
        """Gradient, direction and updated memory with the structured secant correction (`curvature` as in
        `newton_system`)."""
        g, h = self.newton_matrix(objective, lower_tangent, x, lowers, uppers, params)
        h = h if curvature is None else h + curvature
        x_prev, g_prev, a, valid = memory
        s, y = x - x_prev, g - g_prev
        ss = s @ s
        update = valid & (ss > (jnp.finfo(x.dtype).eps * (1 + x @ x)) ** 2)
        ss = jnp.where(update, ss, 1.0)
        r = y - (h + a) @ s
        psb = (jnp.outer(r, s) + jnp.outer(s, r)) / ss - (r @ s) * jnp.outer(s, s) / ss**2
        a = a + jnp.where(update, psb, 0.0)
        return g, self.direction(h + a, g), (x, g, a, jnp.bool_(True))

    def exact_system(self, objective: Objective, solve_below, x, lowers, uppers, params):
        """Gradient and direction from the exact total Hessian; `solve_below(x, warm, uppers, params)` re-solves
        the levels below (warm-started from the converged `lowers`, so it returns them at once)."""
        total_gradient = _total_gradient(objective, solve_below, lowers)
        g = total_gradient(x, uppers, params)
        h = jax.jacfwd(total_gradient)(x, uppers, params)
        return g, self.direction(h, g)

    def newton_system(
        self, objective: Objective, lower_tangent: LowerTangent | None, x, lowers, uppers, params, curvature=None
    ):
        """Gradient and direction; `lower_tangent(dx)` gives d(lower solutions) along dx (None: no lowers), and
        `curvature` (None: nothing) is added to the approximate Hessian (the lower maps' tensor terms)."""
        with jax.named_scope("level_newton_matrix"):  # the scopes name the parts in a profile
            g, h = self.newton_matrix(objective, lower_tangent, x, lowers, uppers, params)
        with jax.named_scope("level_direction"):
            return g, self.direction(h if curvature is None else h + curvature, g)

    def newton_matrix(self, objective: Objective, lower_tangent: LowerTangent | None, x, lowers, uppers, params):
        """Gradient and the approximate Hessian J^T (d^2 O / dz^2) J itself (not yet made positive definite)."""
        if lower_tangent is None:
            phi = lambda v: objective(x + v, lowers, uppers, params)  # noqa: E731
        else:
            # Exact sensitivities of the lower solutions, one forward tangent per own variable.
            tangents = jax.vmap(lower_tangent)(jnp.eye(x.shape[0], dtype=x.dtype))
            if self.newton_terms is not None:
                return self.newton_terms(x, lowers, tangents, uppers, params)
            lower_flat, unravel = ravel_pytree(lowers)
            jac = jax.vmap(lambda t: ravel_pytree(t)[0], out_axes=1)(tangents)

            def phi(v):  # objective along the linearised lower solution map: no tensor terms
                return objective(x + v, unravel(lower_flat + jac @ v), uppers, params)

        zero = jnp.zeros_like(x)
        return jax.grad(phi)(zero), jax.hessian(phi)(zero)

    def direction(self, hessian: jax.Array, g: jax.Array) -> jax.Array:
        """-H^-1 g with H's eigenvalues replaced by their floored magnitudes, negative ones divided by
        `negative_stretch` (a descent direction)."""
        lam, vec = clip_eigenvalues(hessian, self.eig_rel, self.eig_abs, self.negative_stretch)
        return bounded_step(-(vec @ ((vec.T @ g) / lam)), self.max_step, self.step_scale)

    def exact_solve(self, objective, x, lowers, uppers, params, rhs):
        """H^-1 rhs with H the exact Hessian of the objective in x, the lowers held fixed."""
        return linalg.solve(jax.hessian(objective)(x, lowers, uppers, params), rhs[:, None])[:, 0]

    def implicit_tangent(self, objective, solve_below, x, lowers, uppers, params, d_uppers, d_params):
        """dx = -(dG/dx)^-1 (dG/d(uppers, params)) . (d_uppers, d_params) with G the exact total gradient."""
        total_gradient = _total_gradient(objective, solve_below, lowers)
        hess = jax.jacfwd(total_gradient)(x, uppers, params)
        rhs = _directional(lambda up, pa: total_gradient(x, up, pa), uppers, params, d_uppers, d_params)
        return -linalg.solve(hess, rhs[:, None])[:, 0]


@dataclasses.dataclass(frozen=True)
class BlockDiagonalHessian:
    """Newton system for x `(K * d,)` whose objective's Hessian is block diagonal with K blocks of size d.

    Probing with the d vectors that hold a unit entry at position j of every block gives all K blocks at once
    (the blocks do not interact), so a Newton system costs d Hessian-vector products instead of K * d. The
    objective must really separate (no term coupling two blocks); the eigenvalue floor is as in DenseHessian,
    relative to the largest eigenvalue over all blocks. `max_step` bounds each block's step on its own
    (`bounded_step`), so a block far from its minimum does not slow the others. For levels with no levels below
    them.
    """

    block_size: int
    eig_rel: float = 1e-8
    eig_abs: float = 1e-9
    max_step: float = float("inf")

    def _blocks(self, gradient, x) -> jax.Array:
        d = self.block_size
        k = x.shape[0] // d
        probes = jnp.tile(jnp.eye(d, dtype=x.dtype), (1, k))  # (d, K d): row j probes entry j of every block
        columns = jax.vmap(lambda v: jax.jvp(gradient, (x,), (v,))[1])(probes)  # (d, K d)
        return jnp.transpose(columns.reshape(d, k, d), (1, 2, 0))  # (K, d, d): [k, i, j] = H[k d + i, k d + j]

    def newton_system(self, objective, lower_tangent, x, lowers, uppers, params):
        assert lower_tangent is None, "BlockDiagonalHessian is for a level with no levels below it"
        gradient = lambda v: jax.grad(objective)(v, lowers, uppers, params)  # noqa: E731
        g = gradient(x)
        h = self._blocks(gradient, x)
        h = 0.5 * (h + jnp.swapaxes(h, 1, 2))
        lam, vec = jnp.linalg.eigh(h)
        lam = jnp.maximum(jnp.abs(lam), self.eig_rel * jnp.max(jnp.abs(lam)) + self.eig_abs)
        gb = g.reshape(h.shape[0], self.block_size)
        direction = -jnp.einsum("kij,kj->ki", vec, jnp.einsum("kji,kj->ki", vec, gb) / lam)
        return g, bounded_step(direction, self.max_step).reshape(-1)

    def exact_solve(self, objective, x, lowers, uppers, params, rhs):
        """H^-1 rhs with H the objective's (block-diagonal) Hessian in x."""
        gradient = lambda v: jax.grad(objective)(v, lowers, uppers, params)  # noqa: E731
        h = self._blocks(gradient, x)
        solve_block = jax.vmap(linalg.solve)
        return solve_block(h, rhs.reshape(h.shape[0], self.block_size, 1))[..., 0].reshape(-1)

    def implicit_tangent(self, objective, solve_below, x, lowers, uppers, params, d_uppers, d_params):
        assert solve_below is None, "BlockDiagonalHessian is for a level with no levels below it"
        grad_up = lambda up, pa: jax.grad(objective)(x, lowers, up, pa)  # noqa: E731
        return -self.exact_solve(
            objective, x, lowers, uppers, params, _directional(grad_up, uppers, params, d_uppers, d_params)
        )


@dataclasses.dataclass(frozen=True)
class BandedHessian:
    """Newton system for a trajectory variable `(n, D)` from time-step Hessian blocks.

    `blocks(x, uppers, params, exact) -> BandedBlocks`: the exact Hessian of the objective w.r.t. x when
    `exact` is True (sensitivities; Newton with `exact_newton`), a positive semi-definite one when False (Newton);
    `damping` is added to the diagonal of the blocks Newton factors. `newton_terms(x, uppers, params, exact) ->
    (gradient, blocks)`, if given, returns the objective's gradient with the same blocks from one pass (for a
    least-squares objective the Jacobian J that Gauss-Newton's 2 J^T J needs also gives the gradient 2 J^T r;
    a forward-over-reverse Hessian carries the gradient too), which saves the separate `jax.grad`.
    `gradient(x, uppers, params)`, if given, is the objective's gradient in x in a form whose forward derivative in
    the uppers and params is cheaper than that of `jax.grad`: the sensitivities' right-hand sides are that
    derivative.

    `exact_newton`: Newton steps from the exact blocks where their matrix is positive definite (its Cholesky
    factor is finite), from the positive semi-definite ones elsewhere. Where penalty residuals stay large at
    the minimum (a trajectory pressed against an obstacle by its smoothness), Gauss-Newton's blocks leave out
    their curvature and Newton converges only linearly; the exact blocks converge quadratically near the minimum.

    `dense=False` factors the blocks by a scan over the n block rows: O(n D^3) work, but n steps one after
    another. `dense=True` assembles the `(n D, n D)` matrix and factors it with one Cholesky: O(n^3 D^3) work in
    a few large kernels, which is faster where kernel launches, not arithmetic, bound the time (a GPU).
    """

    blocks: Callable[[jax.Array, Any, Any, bool], BandedBlocks]
    damping: float = 1e-9
    dense: bool = False
    newton_terms: Callable[[jax.Array, Any, Any, bool], tuple[jax.Array, BandedBlocks]] | None = None
    exact_newton: bool = False
    gradient: Callable[[jax.Array, Any, Any], jax.Array] | None = None

    def _factor(self, b: BandedBlocks):
        """A factor of the blocks' matrix (NaN where it is not positive definite), for `_solve`; not
        differentiable (`linalg`), so a factor that derivatives reach is taken of `lax.stop_gradient(b)`."""
        return linalg.cholesky(banded_to_dense(b)) if self.dense else banded_cholesky(b)

    def _solve(self, factor, r: jax.Array) -> jax.Array:
        if not self.dense:
            return banded_solve(factor, r)
        flat = r.reshape(factor.shape[0], -1)
        y = linalg.solve_triangular(factor, flat, lower=True)
        return linalg.solve_triangular(factor, y, lower=True, transpose=True).reshape(r.shape)

    def _damped(self, b: BandedBlocks) -> BandedBlocks:
        return b._replace(diag=b.diag + self.damping * jnp.eye(b.diag.shape[-1], dtype=b.diag.dtype))

    def newton_system(self, objective, lower_tangent, x, lowers, uppers, params):
        assert lower_tangent is None, "BandedHessian is for a level with no levels below it"
        exact = self.exact_newton
        with jax.named_scope("level_blocks"):  # the scopes name the parts in a profile (benchmarks/profile_starts.py)
            if self.newton_terms is None:
                g, b = jax.grad(objective)(x, lowers, uppers, params), self.blocks(x, uppers, params, exact)
            else:
                g, b = self.newton_terms(x, uppers, params, exact)
        with jax.named_scope("level_factor"):
            factor = self._factor(self._damped(b))
            if exact:  # static
                factor = jax.lax.cond(
                    _finite(factor),
                    lambda: factor,
                    lambda: self._factor(self._damped(self.blocks(x, uppers, params, False))),
                )
        with jax.named_scope("level_solve"):
            return g, -self._solve(factor, g)

    def implicit_tangent(self, objective, solve_below, x, lowers, uppers, params, d_uppers, d_params):
        if self.gradient is None:
            grad_x = lambda up, pa: jax.grad(objective)(x, lowers, up, pa)  # noqa: E731
        else:
            grad_x = lambda up, pa: self.gradient(x, up, pa)  # noqa: E731
        return -self.exact_solve(
            objective, x, lowers, uppers, params, _directional(grad_x, uppers, params, d_uppers, d_params)
        )

    def exact_solve(self, objective, x, lowers, uppers, params, rhs):
        """H^-1 rhs with H the exact Hessian from the blocks (their positive semi-definite version where it is not
        positive definite)."""
        # The factors only serve the solves inside `custom_linear_solve`, whose derivatives come from the matvec.
        with jax.named_scope("level_exact_blocks"):  # the scopes name the parts in a profile
            exact = self.blocks(x, uppers, params, True)
        with jax.named_scope("level_exact_factor"):
            exact_factor = self._factor(jax.lax.stop_gradient(exact))

        def positive_semidefinite():
            with jax.named_scope("level_fallback_factor"):
                b = self._damped(self.blocks(x, uppers, params, False))
                return b, self._factor(jax.lax.stop_gradient(b))

        # At a minimum the exact Hessian is positive definite; where the level stopped short of one (an iteration
        # cap, a saddle) its Cholesky factor is NaN, and the sensitivities fall back to the Newton blocks.
        b, factor = jax.lax.cond(_finite(exact_factor), lambda: (exact, exact_factor), positive_semidefinite)
        with jax.named_scope("level_exact_solve"):
            return jax.lax.custom_linear_solve(
                lambda v: banded_matvec(b, v), rhs, solve=lambda _, r: self._solve(factor, r), symmetric=True
            )
