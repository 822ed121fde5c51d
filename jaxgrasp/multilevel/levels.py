"""The generic N-level solver: each level minimises its objective with the levels below re-solved.

Levels are listed bottom first. Level k has variables x_k and objective O_k(x_k, lowers, uppers, params),
where `lowers = (x_0, ..., x_{k-1})` are the solutions of the levels below (re-solved for every x_k that
level k tries) and `uppers = (x_{k+1}, ..., x_{N-1})` are fixed by the levels above. `params` is any pytree
of problem arrays (weights, targets, obstacles); it is differentiable like the upper variables.

Every lower solution map x_k*(uppers, params) is a `jax.custom_jvp` whose tangent solves the implicit
function theorem's linear system on the level's stationarity condition G_k = dF_k/dx_k = 0 (eqs. 6 and 8 of
the paper, generalised): it is never differentiated through its iterations. Forward-mode derivatives of the
top objective are therefore exact, including every path (e.g. x_top -> x_bottom directly, which eq. 8 omits).
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.flatten_util import ravel_pytree

from .newton import History, LowerReport, NewtonOptions, NewtonStats, Status, newton_minimize
from .strategies import BandedHessian, BlockDiagonalHessian, DenseHessian, Objective


@dataclasses.dataclass(frozen=True)
class Level:
    """One level: its objective, how its Newton system is built, and its loop options.

    `uses_lower=False` declares that the objective does not read the lower solutions; the level is then
    solved without re-solving the levels below at every trial point (they are solved once at its optimum).
    """

    objective: Objective
    hessian: DenseHessian | BlockDiagonalHessian | BandedHessian = DenseHessian()
    options: NewtonOptions = NewtonOptions()
    uses_lower: bool = True
    name: str = ""


class Solution(NamedTuple):
    """Result of a multilevel solve: every level's variables (bottom first) and the top loop's statistics."""

    xs: tuple[Any, ...]
    stats: NewtonStats
    lower_ok: jax.Array  # bool: every lower level converged at the returned point


def _float0_like(tree):
    def zero(x):
        x = jnp.asarray(x)
        if jnp.issubdtype(x.dtype, jnp.inexact):
            return jnp.zeros_like(x)
        return np.zeros(x.shape, dtype=jax.dtypes.float0)

    return jax.tree.map(zero, tree)


@dataclasses.dataclass(frozen=True)
class MultilevelProblem:
    """A stack of levels, bottom first. Hashable: the structure is static, the values are arguments."""

    levels: tuple[Level, ...]

    @property
    def num_levels(self) -> int:
        return len(self.levels)

    # -- solution maps --------------------------------------------------------------------------------
    def solve_below(self, k: int, x_k, lowers_warm, uppers, params, tols):
        """Re-solve levels 0..k-1 for fixed x_k and uppers. Returns (lowers, report)."""
        if k == 0:
            return (), LowerReport(jnp.bool_(True), jnp.int32(0))
        x, lows, stats = self._level_map(k - 1)(lowers_warm[-1], lowers_warm[:-1], (x_k, *uppers), params, tols)
        ok = stats.status == Status.CONVERGED
        return (*lows, x), LowerReport(ok, stats.iterations + stats.lower_iterations)

    def newton_functions(self, k: int, x0, uppers, params, tols):
        """Level k's Newton loop pieces for fixed uppers: `value_fn(x, lowers_warm) -> (f, lowers, report)`,
        `system(x, lowers[, memory]) -> (g, d[, memory][, d_lowers])`, the initial memory (None without a secant)
        and whether `system` returns `d_lowers`: the lowers' first-order change along d, from which a level that
        re-solves the levels below at its trial points starts them (`newton_minimize`'s `predicts_aux`)."""
        level, hessian = self.levels[k], self.levels[k].hessian
        below = self._below_fn(k, tols) if (k > 0 and level.uses_lower) else None
        predicts = below is not None

        def value_fn(x, lowers):
            if below is None:
                return level.objective(x, lowers, uppers, params), lowers, LowerReport(jnp.bool_(True), jnp.int32(0))
            lows, report = self.solve_below(k, x, lowers, uppers, params, tols)
            return level.objective(x, lows, uppers, params), lows, report

        def linearised(x, lowers):  # dx -> d lowers along dx; the sensitivities d lowers / d x_k are computed once
            if below is None:
                return None
            _, unravel = ravel_pytree(lowers)
            column = lambda e: ravel_pytree(self.lowers_direction(k, x, lowers, uppers, params, tols, e))[0]  # noqa: E731
            jac = jax.vmap(column, out_axes=1)(jnp.eye(x.shape[0], dtype=x.dtype))
            return lambda dx: unravel(jac @ dx)

        if getattr(hessian, "tensor_levels", ()) and below is None:
            raise ValueError(f"tensor_levels of level {k}: the level does not re-solve any level below it")

        def curvature(x, lowers, lin):  # keyword arguments of the Newton system: only a DenseHessian takes them
            if not getattr(hessian, "tensor_levels", ()):
                return {}
            return {"curvature": self.map_curvature(k, x, lowers, uppers, params, lin)}

        if getattr(hessian, "exact", False):

            def system(x, lowers):
                g, d = hessian.exact_system(level.objective, below, x, lowers, uppers, params)
                return (g, d, self.lowers_direction(k, x, lowers, uppers, params, tols, d)) if predicts else (g, d)

            return value_fn, system, None, predicts
        if getattr(hessian, "secant", False):

            def system(x, lowers, memory):
                lin = linearised(x, lowers)
                g, d, memory = hessian.secant_system(
                    level.objective, lin, x, lowers, uppers, params, memory, **curvature(x, lowers, lin)
                )
                return (g, d, memory, lin(d)) if predicts else (g, d, memory)

            return value_fn, system, hessian.initial_memory(x0), predicts

        def system(x, lowers):
            # The scopes name the parts of the system in a profile (benchmarks/profile_starts.py).
            with jax.named_scope("level_sensitivities"):
                lin = linearised(x, lowers)
            with jax.named_scope("level_curvature"):
                extra = curvature(x, lowers, lin)
            with jax.named_scope("level_newton_system"):
                g, d = hessian.newton_system(level.objective, lin, x, lowers, uppers, params, **extra)
            return (g, d, lin(d)) if predicts else (g, d)

        return value_fn, system, None, predicts

    def solve_level(self, k: int, x0, lowers_warm, uppers, params, tols, step_limit=None):
        """Minimise level k from x0 (lower levels re-solved), at most `step_limit` iterations (traced; None: the
        level's `max_steps`). Returns (x_k, lowers, stats)."""
        level = self.levels[k]
        value_fn, system, memory0, predicts = self.newton_functions(k, x0, uppers, params, tols)
        with jax.named_scope(f"level_solve_{level.name or k}"):  # a profile attributes the kernels to it
            x, lowers, stats = newton_minimize(
                value_fn, system, x0, lowers_warm, tols[k], level.options, memory0, step_limit, predicts
            )
        if k > 0 and not level.uses_lower:
            lowers, report = self.solve_below(k, x, lowers, uppers, params, tols)
            status = jnp.where(
                (stats.status == Status.CONVERGED) & ~report.ok, Status.LOWER_NOT_CONVERGED, stats.status
            )
            stats = stats._replace(
                status=status.astype(jnp.int32),
                lower_ok=report.ok,
                lower_iterations=stats.lower_iterations + report.iterations,
            )
        return x, lowers, stats

    def _below_fn(self, k: int, tols):
        def below(x_k, lowers_warm, uppers, params):
            return self.solve_below(k, x_k, lowers_warm, uppers, params, tols)[0]

        return below

    @functools.cache  # noqa: B019 (the problem is a frozen, hashable structure)
    def _level_map(self, k: int):
        """x_k*(uppers, params) with lowers, as a custom_jvp (implicit differentiation)."""
        level = self.levels[k]

        @jax.custom_jvp
        def level_map(x0, lowers_warm, uppers, params, tols):
            return self.solve_level(k, x0, lowers_warm, uppers, params, tols)

        @level_map.defjvp
        def level_map_jvp(primals, tangents):
            x0, lowers_warm, uppers, params, tols = primals
            _, _, d_uppers, d_params, _ = tangents
            x, lowers, stats = level_map(x0, lowers_warm, uppers, params, tols)
            below = self._below_fn(k, tols) if (k > 0 and level.uses_lower) else None
            dx = level.hessian.implicit_tangent(level.objective, below, x, lowers, uppers, params, d_uppers, d_params)
            d_lowers = self.lowers_tangent(k, x, lowers, uppers, params, tols, dx, d_uppers, d_params)
            return (x, lowers, stats), (dx, d_lowers, _float0_like(stats))

        return level_map

    def lowers_tangent(self, k: int, x_k, lowers, uppers, params, tols, dx_k, d_uppers, d_params):
        """Tangent of the lower solutions (x_0..x_{k-1})*(x_k, uppers, params) at converged `lowers`.

        Applies each lower level's implicit-function rule in turn, top down, without re-solving anything.
        `d_params=None` holds the parameters fixed (cheaper than a zero tangent).
        """
        if k == 0:
            return ()
        j = k - 1
        level = self.levels[j]
        up_j, d_up_j = (x_k, *uppers), (dx_k, *d_uppers)
        x_j, lows_j = lowers[-1], lowers[:-1]
        below = self._below_fn(j, tols) if (j > 0 and level.uses_lower) else None
        dx_j = level.hessian.implicit_tangent(level.objective, below, x_j, lows_j, up_j, params, d_up_j, d_params)
        return (*self.lowers_tangent(j, x_j, lows_j, up_j, params, tols, dx_j, d_up_j, d_params), dx_j)

    def lowers_direction(self, k: int, x_k, lowers, uppers, params, tols, dx_k):
        """d(lowers)/d(x_k) along dx_k at converged `lowers`, with the uppers and params held fixed (no re-solve)."""
        zero_uppers = jax.tree.map(jnp.zeros_like, uppers)
        return self.lowers_tangent(k, x_k, lowers, uppers, params, tols, dx_k, zero_uppers, None)

    def map_curvature(self, k: int, x_k, lowers, uppers, params, lin):
        """The second-order terms of the lower solution maps that the paper's Hessian approximation leaves out, for
        the levels j in `levels[k].hessian.tensor_levels`: Z' (sum_j lambda_j' d^2 G_j) Z, by the adjoint method.

        G_j = dO_j/dx_j is level j's stationarity condition (zero at its minimum), Z = d(x_k, lowers)/dx_k (`lin`
        maps dx_k to the lowers' part), and lambda_j solves H_j' lambda_j = -(dO_k/dx_j + sum_{i<j} (dG_i/dx_j)'
        lambda_i), bottom up, with H_j = dG_j/dx_j: the multipliers of the conditions G_j = 0 on the minimiser of
        O_k. A level left out counts as lambda = 0. Nothing is re-solved; one linear solve per level.
        """
        chosen = sorted(self.levels[k].hessian.tensor_levels)
        for j in chosen:
            if not (0 <= j < k and (j == 0 or not self.levels[j].uses_lower)):
                raise ValueError(
                    f"tensor_levels of level {k}: level {j} must lie below it and not read the levels below itself"
                )

        def stationarity(j, x, lows, lam):  # lambda_j' G_j at (x_k, lowers) = x, lows
            up_j = (*lows[j + 1 :], x, *uppers)
            o_j = lambda z: self.levels[j].objective(z, lows[:j], up_j, params)  # noqa: E731
            g_j = jax.grad(o_j)(lows[j])
            return sum(jnp.vdot(a, b) for a, b in zip(jax.tree.leaves(g_j), jax.tree.leaves(lam), strict=True))

        lams = {}
        for j in chosen:

            def lagrangian(x_j, j=j):
                lows = (*lowers[:j], x_j, *lowers[j + 1 :])
                rest = sum(stationarity(i, x_k, lows, lam) for i, lam in lams.items())
                return self.levels[k].objective(x_k, lows, uppers, params) + rest

            level = self.levels[j]
            up_j = (*lowers[j + 1 :], x_k, *uppers)
            rhs = jax.grad(lagrangian)(lowers[j])
            lams[j] = -level.hessian.exact_solve(level.objective, lowers[j], lowers[:j], up_j, params, rhs)

        def constraints_along(v):
            lows = jax.tree.map(jnp.add, lowers, lin(v))
            return sum(stationarity(j, x_k + v, lows, lam) for j, lam in lams.items())

        return jax.hessian(constraints_along)(jnp.zeros_like(x_k))

    # -- top level ------------------------------------------------------------------------------------
    def solve(self, x_top0, lowers_warm, params, tols, top_steps=None) -> Solution:
        """Solve the whole stack from an initial top-level guess and warm starts for the levels below.

        `tols` holds one gradient-norm tolerance per level (bottom first); `top_steps` (traced; None: the top
        level's `max_steps`) caps the top level's iterations. Pure and jittable; `jax.vmap` over `x_top0` (and
        `lowers_warm`) gives a multi-start solve.
        """
        k = self.num_levels - 1
        x, lowers, stats = self.solve_level(k, x_top0, lowers_warm, (), params, tols, top_steps)
        return Solution((*lowers, x), stats, stats.lower_ok)

    def evaluate(self, x_top, lowers_warm, params, tols) -> Solution:
        """The stack at a top-level point: the levels below solved for it (from `lowers_warm`) and the top
        objective there, as `solve(..., top_steps=0)` returns them (for a top level with `max_steps` >= 1).

        The statistics are a capped solve's: no iteration and no Newton system, so the gradient is NaN and the
        status MAX_STEPS, or NONFINITE where the objective is not finite (then, as there, the lowers stay at
        their warm start unless the top level has `uses_lower=False`; only the lower iterations differ, which
        `solve` counts again at each of its line search's re-evaluations of the point). No top-level loop is
        traced: under `vmap` a batch of points runs the lower levels' loops alone, without the top level's
        per-iteration bookkeeping, and compiles without its Newton system (a screening round at the guesses).
        """
        k = self.num_levels - 1
        top = self.levels[k]
        lowers, report = self.solve_below(k, x_top, lowers_warm, (), params, tols)
        f = top.objective(x_top, lowers, (), params)
        finite = jnp.isfinite(f)
        if top.uses_lower:  # static: `solve`'s line search keeps its warm start where no trial is accepted
            lowers = jax.tree.map(lambda a, b: jnp.where(finite, a, b), lowers, lowers_warm)
            lower_ok = report.ok | ~finite
        else:
            lower_ok = report.ok
        dtype = f.dtype
        size = top.options.max_steps + 1
        nan = jnp.full((size,), jnp.nan, dtype)
        # Where the objective is not finite, `solve` records the initial +inf and the zero gradient it starts from.
        history = History(
            nan.at[0].set(jnp.where(finite, f, jnp.inf)),
            nan.at[0].set(jnp.where(finite, jnp.nan, 0.0)),
            nan.at[0].set(0.0),
            jnp.zeros(size, jnp.int32).at[0].set(report.iterations),
        )
        status = jnp.where(finite, Status.MAX_STEPS, Status.NONFINITE).astype(jnp.int32)
        grad_norm = jnp.where(finite, jnp.nan, 0.0).astype(dtype)
        objective = jnp.where(finite, f, jnp.inf)
        stats = NewtonStats(status, jnp.int32(0), grad_norm, objective, report.iterations, lower_ok, history)
        return Solution((*lowers, x_top), stats, lower_ok)

    def reduced_objective(self, k: int, x_k, lowers_warm, uppers, params, tols):
        """F_k(x_k) = O_k(x_k, lowers*(x_k), uppers, params): level k's objective with the levels below re-solved.

        Differentiable (forward or reverse mode) through the implicit solution maps of the lower levels.
        """
        lowers, _ = self.solve_below(k, x_k, lowers_warm, uppers, params, tols)
        return self.levels[k].objective(x_k, lowers, uppers, params)

    def lower_solution(self, k: int, x_k, lowers_warm, uppers, params, tols):
        """The lower levels' solutions for x_k (differentiable through the implicit maps)."""
        return self.solve_below(k, x_k, lowers_warm, uppers, params, tols)[0]
