"""Multilevel solver: banded algebra, a closed-form bilevel, implicit gradients against finite
differences, dense and banded levels agreeing, the positive-definite Newton system, vmap and
recompiles, and statuses when a level does not converge.

All problems are tiny and float64 (tests/conftest.py). Compiling the nested trilevel functions
dominates the run time, so the jitted ones that several tests share are built once per session.
"""

import functools
import subprocess
import sys
import textwrap

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxgrasp.multilevel import (
    BandedBlocks,
    BandedHessian,
    BlockDiagonalHessian,
    DenseHessian,
    Level,
    MultilevelProblem,
    NewtonOptions,
    Status,
    banded_cholesky,
    banded_matvec,
    banded_solve,
    banded_to_dense,
    linalg,
    solve_flat,
)
from jaxgrasp.multilevel.newton import LowerReport, newton_minimize


def rel_err(a, b) -> float:
    a, b = np.asarray(a), np.asarray(b)
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def central_differences(f, x: np.ndarray, h: float) -> np.ndarray:
    """df/dx by central differences; f maps (d,) to any shape; returns (*f(x).shape, d)."""
    cols = [(np.asarray(f(x + h * e)) - np.asarray(f(x - h * e))) / (2 * h) for e in np.eye(x.size)]
    return np.stack(cols, axis=-1)


def all_finite(tree) -> bool:
    return all(bool(np.all(np.isfinite(leaf))) for leaf in jax.tree.leaves(tree))


# -- 1. banded linear algebra ------------------------------------------------------------------


def random_banded_spd(rng, n: int, d: int) -> tuple[BandedBlocks, np.ndarray]:
    """A random SPD block-pentadiagonal matrix as blocks, and as a dense matrix assembled entry by
    entry from the documented layout (sub1[i] = A[i, i-1], sub2[i] = A[i, i-2]). The leading
    blocks that the layout ignores hold garbage."""
    sub1 = rng.normal(size=(n, d, d))
    sub2 = rng.normal(size=(n, d, d))
    sym = rng.normal(size=(n, d, d))
    # Diagonally dominant: a row meets at most 4 off-diagonal blocks of d entries ~ N(0, 1).
    diag = sym + np.swapaxes(sym, -1, -2) + 6.0 * d * np.eye(d)
    dense = np.zeros((n * d, n * d))

    def blk(i, j):
        return slice(i * d, (i + 1) * d), slice(j * d, (j + 1) * d)

    for i in range(n):
        dense[blk(i, i)] = diag[i]
        if i >= 1:
            dense[blk(i, i - 1)] = sub1[i]
            dense[blk(i - 1, i)] = sub1[i].T
        if i >= 2:
            dense[blk(i, i - 2)] = sub2[i]
            dense[blk(i - 2, i)] = sub2[i].T
    sub1[0] = 1e3
    sub2[:2] = -1e3
    return BandedBlocks(jnp.asarray(diag), jnp.asarray(sub1), jnp.asarray(sub2)), dense


def test_banded_linear_algebra_matches_dense():
    rng = np.random.default_rng(0)
    n, d, k = 9, 3, 4
    to_dense, matvec = jax.jit(banded_to_dense), jax.jit(banded_matvec)
    chol_solve = jax.jit(lambda blocks, b: banded_solve(banded_cholesky(blocks), b))
    for _ in range(3):
        blocks, dense = random_banded_spd(rng, n, d)
        assert np.linalg.eigvalsh(dense).min() > 0  # the Cholesky test's precondition
        np.testing.assert_allclose(to_dense(blocks), dense, rtol=0, atol=1e-12)

        x, xs = rng.normal(size=(n, d)), rng.normal(size=(n, d, k))
        want_x = (dense @ x.reshape(-1)).reshape(n, d)
        want_xs = (dense @ xs.reshape(n * d, k)).reshape(n, d, k)
        np.testing.assert_allclose(matvec(blocks, jnp.asarray(x)), want_x, rtol=0, atol=1e-10)
        np.testing.assert_allclose(matvec(blocks, jnp.asarray(xs)), want_xs, rtol=0, atol=1e-10)

        b, bs = rng.normal(size=(n, d)), rng.normal(size=(n, d, k))
        want_b = np.linalg.solve(dense, b.reshape(-1)).reshape(n, d)
        want_bs = np.linalg.solve(dense, bs.reshape(n * d, k)).reshape(n, d, k)
        np.testing.assert_allclose(chol_solve(blocks, jnp.asarray(b)), want_b, rtol=0, atol=1e-10)
        np.testing.assert_allclose(chol_solve(blocks, jnp.asarray(bs)), want_bs, rtol=0, atol=1e-10)


# -- 2. bilevel quadratic with a closed form ---------------------------------------------------

QRNG = np.random.default_rng(1)
Q_N0, Q_N1 = 4, 3
Q_A = QRNG.normal(size=(Q_N0, Q_N0))
Q_A = Q_A @ Q_A.T + Q_N0 * np.eye(Q_N0)
Q_B = QRNG.normal(size=(Q_N0, Q_N1))
Q_C = QRNG.normal(size=Q_N0)
Q_LAM = 0.3
Q_M = np.linalg.solve(Q_A, Q_B)  # x0*(x1) = M x1


def test_batch_safe_linear_algebra_matches_jax_and_splits_big_cpu_batches():
    # A vmapped batch over LAPACK's parallel threshold runs in pieces (a loop in the program), one under it as one
    # call; either way the results are jax's own, nested vmaps and the gradient of `solve` included.
    rng = np.random.default_rng(1)
    for n, batch, split in ((6, 8, False), (40, 64, True)):
        x = jnp.asarray(rng.normal(size=(batch, n, n)))
        b = jnp.asarray(rng.normal(size=(batch, n, 2)))
        a = x @ jnp.swapaxes(x, 1, 2) + n * jnp.eye(n)
        chol = jax.jit(jax.vmap(linalg.cholesky))
        factor = chol(a)
        np.testing.assert_allclose(factor, jnp.linalg.cholesky(a), rtol=0, atol=1e-12)
        assert ("while" in chol.lower(a).as_text()) == split
        nested = jax.jit(jax.vmap(jax.vmap(linalg.cholesky)))(a.reshape(2, batch // 2, n, n))
        np.testing.assert_allclose(nested.reshape(batch, n, n), factor, rtol=0, atol=1e-12)

        def cho_solve(f, r):
            y = linalg.solve_triangular(f, r, lower=True)
            return linalg.solve_triangular(f, y, lower=True, transpose=True)

        np.testing.assert_allclose(jax.vmap(cho_solve)(factor, b), jnp.linalg.solve(a, b), rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(jax.vmap(linalg.solve)(x, b), jnp.linalg.solve(x, b), rtol=1e-10, atol=1e-12)
        grads = [
            jax.vmap(jax.grad(lambda m, r, f=f: f(m, r).sum(), argnums=(0, 1)))
            for f in (linalg.solve, jnp.linalg.solve)
        ]
        for ours, jax_own in zip(grads[0](x, b), grads[1](x, b), strict=True):
            np.testing.assert_allclose(ours, jax_own, rtol=1e-10, atol=1e-10)


def test_concurrent_vmapped_factorisations_finish_on_a_cpu():
    # jaxlib 0.10.2 deadlocked on this (three independent batched Cholesky factorisations over LAPACK's parallel
    # threshold, which XLA ran at once on its intra-op pool): hung in 3 runs of 3 with jnp.linalg.cholesky. Ten
    # rounds, not thirty: the check took 69 s of the suite's time on the 2-core machine.
    script = textwrap.dedent(
        """
        import jax, jax.numpy as jnp
        from jaxgrasp.multilevel import linalg
        jax.config.update("jax_platforms", "cpu")
        jax.config.update("jax_enable_x64", True)
        spd = lambda x: x @ jnp.swapaxes(x, -1, -2) + 200 * jnp.eye(200)
        chol = jax.vmap(linalg.cholesky)
        f = jax.jit(lambda x, y: chol(spd(x)).sum() + chol(spd(y)).sum() + chol(spd(2 * x)).sum())
        x = jax.random.normal(jax.random.key(0), (16, 200, 200))
        for i in range(10):
            f(x, x + i).block_until_ready()
        """
    )
    subprocess.run([sys.executable, "-c", script], check=True, timeout=300)


def quadratic_x1_star(c: np.ndarray) -> np.ndarray:
    """argmin_x1 0.5 ||M x1 - c||^2 + 0.5 lam ||x1||^2 = (M'M + lam I)^-1 M'c."""
    return np.linalg.solve(Q_M.T @ Q_M + Q_LAM * np.eye(Q_N1), Q_M.T @ c)


def quadratic_problem(counter: list | None = None, bottom_options: NewtonOptions | None = None):
    """O_0 = 0.5 x0'A x0 - x0'B x1 and O_1 = 0.5 ||x0 - c||^2 + 0.5 lam ||x1||^2, with c = params.

    `counter` gets an entry each time the bottom objective is traced (never per call)."""

    def bottom(x0, lowers, uppers, params):
        if counter is not None:
            counter.append(1)
        (x1,) = uppers
        return 0.5 * x0 @ (Q_A @ x0) - x0 @ (Q_B @ x1)

    def top(x1, lowers, uppers, c):
        (x0,) = lowers
        return 0.5 * jnp.sum((x0 - c) ** 2) + 0.5 * Q_LAM * jnp.sum(x1**2)

    bottom_level = Level(bottom, options=bottom_options or NewtonOptions())
    return MultilevelProblem((bottom_level, Level(top)))


Q_WARM = (jnp.zeros(Q_N0),)
Q_TOLS = (1e-12, 1e-10)
Q_TRACES: list = []  # bottom-objective traces of Q_PROBLEM
Q_PROBLEM = quadratic_problem(counter=Q_TRACES)
Q_SOLVE = jax.jit(Q_PROBLEM.solve)  # shared by two tests: compiled once


def test_bilevel_quadratic_closed_form():
    problem = Q_PROBLEM
    sol = Q_SOLVE(jnp.ones(Q_N1), Q_WARM, jnp.asarray(Q_C), Q_TOLS)
    x1_star = quadratic_x1_star(Q_C)
    assert sol.stats.status == Status.CONVERGED
    assert bool(sol.lower_ok)
    np.testing.assert_allclose(sol.xs[1], x1_star, rtol=0, atol=1e-8)
    np.testing.assert_allclose(sol.xs[0], Q_M @ x1_star, rtol=0, atol=1e-8)

    # The hypergradient in closed form: dF/dx1 = M'(M x1 - c) + lam x1.
    grad = jax.jit(jax.grad(lambda v: problem.reduced_objective(1, v, Q_WARM, (), Q_C, Q_TOLS)))
    x1 = QRNG.normal(size=Q_N1)
    want = Q_M.T @ (Q_M @ x1 - Q_C) + Q_LAM * x1
    np.testing.assert_allclose(grad(jnp.asarray(x1)), want, rtol=0, atol=1e-10)


# -- 3./4. a nonlinear trilevel problem, with a dense and with a banded bottom -----------------

N_STEPS, DIM = 6, 2
N_BOT, N_MID, N_TOP = N_STEPS * DIM, 3, 2
TRNG = np.random.default_rng(2)
T_P = 0.5 * TRNG.normal(size=(N_BOT, N_MID))  # bottom target from the middle
T_Q = 0.5 * TRNG.normal(size=(N_BOT, N_TOP))  # bottom target from the top: a direct path
T_S = 0.3 * TRNG.normal(size=(N_MID, N_BOT))  # the middle reads the bottom
T_C = TRNG.normal(size=N_MID)
T_R = TRNG.normal(size=(N_MID, N_TOP))
T_PARAMS = jnp.asarray(0.5 * TRNG.normal(size=N_BOT))  # the top's target for the bottom
W_SMOOTH, C4 = 2.0, 0.3
TRI_TOLS = (1e-12, 1e-11, 1e-8)
_D2 = np.zeros((N_STEPS - 2, N_STEPS))  # second differences of a trajectory
for _r in range(N_STEPS - 2):
    _D2[_r, _r : _r + 3] = (1.0, -2.0, 1.0)
T_K = _D2.T @ _D2  # the smoothness Hessian of one coordinate: pentadiagonal


def bottom_trajectory_objective(X, y, z):
    """0.5 w ||D2 X||^2 + 0.5 ||X - (P y + Q z)||^2 + 0.25 c4 sum_i ||X_i||^4, X of shape (n, D)."""
    acc = X[2:] - 2.0 * X[1:-1] + X[:-2]
    target = (T_P @ y + T_Q @ z).reshape(N_STEPS, DIM)
    s = jnp.sum(X**2, axis=-1)
    smooth = 0.5 * W_SMOOTH * jnp.sum(acc**2)
    return smooth + 0.5 * jnp.sum((X - target) ** 2) + 0.25 * C4 * jnp.sum(s**2)


def bottom_blocks(X, uppers, params, exact: bool) -> BandedBlocks:
    """The exact block Hessian of the bottom objective; it is PD, so Newton uses it too.

    d^2/dX_i^2 of 0.25 c4 ||X_i||^4 is c4 (||X_i||^2 I + 2 X_i X_i'); the rest is constant."""
    del uppers, params, exact
    eye = jnp.eye(DIM)
    s = jnp.sum(X**2, axis=-1)
    quartic = C4 * (s[:, None, None] * eye + 2.0 * X[:, :, None] * X[:, None, :])
    i = np.arange(N_STEPS)
    diag = W_SMOOTH * T_K[i, i][:, None, None] * eye + eye + quartic
    sub1 = W_SMOOTH * T_K[i, np.maximum(i - 1, 0)][:, None, None] * eye
    sub2 = W_SMOOTH * T_K[i, np.maximum(i - 2, 0)][:, None, None] * eye
    return BandedBlocks(diag, sub1, sub2)


def bottom_dense(x0, lowers, uppers, params):
    y, z = uppers
    return bottom_trajectory_objective(x0.reshape(N_STEPS, DIM), y, z)


def bottom_banded(X, lowers, uppers, params):
    y, z = uppers
    return bottom_trajectory_objective(X, y, z)


def middle(y, lowers, uppers, params):
    (x0,) = lowers
    (z,) = uppers
    tracking = 0.5 * jnp.sum((T_S @ x0.reshape(-1) - T_C) ** 2)
    return tracking + 0.5 * jnp.sum((y - T_R @ z) ** 2) + 0.05 * jnp.sum(y**4)


def top(z, lowers, uppers, params):
    x0, y = lowers  # the top reads the bottom directly, not only through the middle
    tracking = 0.5 * jnp.sum((x0.reshape(-1) - params) ** 2)
    return tracking + 0.5 * jnp.sum(y**2) + 0.1 * jnp.sum(z**4) + 0.05 * jnp.sum(z**2)


DENSE_TRI = MultilevelProblem((Level(bottom_dense), Level(middle), Level(top)))
BANDED_BOTTOM = Level(bottom_banded, hessian=BandedHessian(bottom_blocks))
TRILEVELS = {
    "dense": DENSE_TRI,
    "banded": MultilevelProblem((BANDED_BOTTOM, Level(middle), Level(top))),
    # The same blocks, solved by one dense Cholesky of the assembled matrix (the accelerator default).
    "banded-dense": MultilevelProblem(
        (Level(bottom_banded, hessian=BandedHessian(bottom_blocks, dense=True)), Level(middle), Level(top))
    ),
}
WARM = {
    "dense": (jnp.zeros(N_BOT), jnp.zeros(N_MID)),
    "banded": (jnp.zeros((N_STEPS, DIM)), jnp.zeros(N_MID)),
    "banded-dense": (jnp.zeros((N_STEPS, DIM)), jnp.zeros(N_MID)),
}
TOP_POINTS = list(0.8 * np.random.default_rng(3).normal(size=(3, N_TOP)))


@functools.cache
def trilevel_fns(kind: str):
    """Jitted functions of the dense or banded trilevel problem, compiled once per session.

    - "jac": z -> ((dF/dz, (dx0/dz, dy/dz)), (F, (x0, y))): jax.jacfwd, with the values as aux,
      of F the top's reduced objective and of (x0, y) the lower solutions.
    - "grad": jax.grad of F.
    - "solve": the whole stack.
    """
    problem = TRILEVELS[kind]
    warm = WARM[kind]

    def reduced(z):
        return problem.reduced_objective(2, z, warm, (), T_PARAMS, TRI_TOLS)

    def values(z):
        out = (reduced(z), problem.lower_solution(2, z, warm, (), T_PARAMS, TRI_TOLS))
        return out, out

    return {
        "jac": jax.jit(jax.jacfwd(values, has_aux=True)),
        "grad": jax.jit(jax.grad(reduced)),
        "solve": jax.jit(problem.solve),
    }


def test_trilevel_total_gradient_and_sensitivities_match_finite_differences():
    jac, grad = trilevel_fns("dense")["jac"], trilevel_fns("dense")["grad"]
    # h = 1e-6: the truncation error h^2 |F'''| / 6 is ~1e-13. F and the lower solutions come from
    # Newton solves whose last, quadratically convergent step leaves errors near float64 rounding
    # (~1e-15, far below the stopping tolerances), and both sides of a difference take the same
    # iteration path, so what is left is smooth in z: the difference noise is ~1e-15 / h ~ 1e-9.
    # A relative tolerance of 1e-6 leaves a wide margin (measured errors are ~2e-10).
    h = 1e-6

    def value(i):
        return lambda v: jax.tree.leaves(jac(jnp.asarray(v))[1])[i]

    for z in TOP_POINTS:
        f_fd, x0_fd, y_fd = (central_differences(value(i), z, h) for i in range(3))
        (df, (dx0, dy)), _ = jac(jnp.asarray(z))
        assert df.shape == (N_TOP,) and dx0.shape == (N_BOT, N_TOP) and dy.shape == (N_MID, N_TOP)
        assert rel_err(df, f_fd) < 1e-6
        assert rel_err(grad(jnp.asarray(z)), f_fd) < 1e-6
        assert rel_err(dx0, x0_fd) < 1e-6
        assert rel_err(dy, y_fd) < 1e-6


@pytest.mark.parametrize("kind", ["banded", "banded-dense"])
def test_banded_bottom_level_matches_dense(kind):
    X = jnp.asarray(np.random.default_rng(4).normal(size=(N_STEPS, DIM)))
    y, z = jnp.ones(N_MID), jnp.asarray(TOP_POINTS[0])
    # The hand-written blocks are the exact Hessian (autodiff on the flattened variable).
    hess = jax.jit(jax.hessian(lambda v: bottom_dense(v, (), (y, z), None)))(X.reshape(-1))
    blocks = jax.jit(bottom_blocks, static_argnums=3)(X, (y, z), None, True)
    np.testing.assert_allclose(jax.jit(banded_to_dense)(blocks), hess, rtol=0, atol=1e-12)

    # The banded stack's solution is the dense stack's: at its top variables the dense lower
    # solutions equal its lower variables and the dense total gradient vanishes to the top
    # tolerance, so the dense solution is one Newton step of size ~|dF/dz| / lambda_min ~ 1e-8
    # away. (A dense solve for the same check would cost ~12 s more of compilation.)
    dense, banded = trilevel_fns("dense"), trilevel_fns(kind)
    sol = banded["solve"](jnp.full(N_TOP, 0.5), WARM[kind], T_PARAMS, TRI_TOLS)
    assert sol.stats.status == Status.CONVERGED and bool(sol.lower_ok)
    assert sol.stats.grad_norm <= TRI_TOLS[2]
    assert sol.xs[0].shape == (N_STEPS, DIM)
    (df_d, _), (_, (x0_d, y_d)) = dense["jac"](sol.xs[2])
    np.testing.assert_allclose(sol.xs[0].reshape(-1), x0_d, rtol=0, atol=1e-8)
    np.testing.assert_allclose(sol.xs[1], y_d, rtol=0, atol=1e-8)
    assert np.linalg.norm(df_d) <= 2 * TRI_TOLS[2]

    # Total gradients at the test points: banded in reverse mode (the one path the solve above
    # does not exercise: transposing the banded implicit solve) against dense forward mode.
    for z in TOP_POINTS:
        (df_d, _), _ = dense["jac"](jnp.asarray(z))
        assert rel_err(banded["grad"](jnp.asarray(z)), df_d) < 1e-8


def ring_objective(X, lowers, uppers, params):
    """0.5 w ||D2 X||^2 + sum_i (||X_i||^2 - 1)^2 + 0.5 ||X - target||^2: a least-squares penalty whose residuals
    stay large at the minimum (the target lies far outside the unit circles) and whose Hessian is indefinite
    inside them."""
    acc = X[2:] - 2.0 * X[1:-1] + X[:-2]
    s = jnp.sum(X**2, axis=-1)
    return 0.5 * W_SMOOTH * jnp.sum(acc**2) + jnp.sum((s - 1.0) ** 2) + 0.5 * jnp.sum((X - params) ** 2)


def ring_blocks(X, uppers, params, exact: bool) -> BandedBlocks:
    """Exact blocks: 4 (s - 1) I + 8 X X' per step; positive semi-definite (exact=False): Gauss-Newton's 8 X X'."""
    del uppers, params
    eye = jnp.eye(DIM)
    s = jnp.sum(X**2, axis=-1)
    per_step = 8.0 * X[:, :, None] * X[:, None, :] + (4.0 * (s - 1.0))[:, None, None] * eye * exact
    i = np.arange(N_STEPS)
    diag = W_SMOOTH * T_K[i, i][:, None, None] * eye + eye + per_step
    sub1 = W_SMOOTH * T_K[i, np.maximum(i - 1, 0)][:, None, None] * eye
    sub2 = W_SMOOTH * T_K[i, np.maximum(i - 2, 0)][:, None, None] * eye
    return BandedBlocks(diag, sub1, sub2)


def test_exact_banded_newton_steps_where_positive_definite_and_gauss_newton_ones_elsewhere():
    target = jnp.asarray(np.random.default_rng(5).normal(size=(N_STEPS, DIM)) * 3.0)
    exact_newton = BandedHessian(ring_blocks, exact_newton=True)
    dense_hessian = jax.hessian(lambda v: ring_objective(v.reshape(N_STEPS, DIM), (), (), target))
    system = jax.jit(lambda h, X: h.newton_system(ring_objective, None, X, (), (), target), static_argnums=0)
    rng = np.random.default_rng(6)
    outside, inside = 2.0 + rng.normal(size=(N_STEPS, DIM)), 0.1 * rng.normal(size=(N_STEPS, DIM))
    for X, exact in ((outside, True), (inside, False)):
        X = jnp.asarray(X)
        hess = dense_hessian(X.reshape(-1))
        assert bool(np.all(np.linalg.eigvalsh(hess) > 0)) == exact  # exact blocks usable only outside
        model = hess if exact else banded_to_dense(exact_newton._damped(ring_blocks(X, (), target, False)))
        g, d = system(exact_newton, X)
        np.testing.assert_allclose(g, jax.grad(ring_objective)(X, (), (), target), rtol=1e-12)
        np.testing.assert_allclose(d.reshape(-1), -np.linalg.solve(model, g.reshape(-1)), rtol=1e-8, atol=1e-12)

    # Large residuals at the minimum: Gauss-Newton converges linearly, the exact blocks quadratically.
    stats = {}
    for name, hessian in (("exact", exact_newton), ("gauss_newton", BandedHessian(ring_blocks))):
        level = Level(ring_objective, hessian, NewtonOptions(max_steps=60))
        stats[name] = jax.jit(MultilevelProblem((level,)).solve)(jnp.asarray(outside), (), target, (1e-10,)).stats
    assert stats["exact"].status == Status.CONVERGED and stats["exact"].iterations <= 15
    assert stats["gauss_newton"].status == Status.MAX_STEPS  # linear convergence: short of the tolerance after 60


def separable_objective(x, lowers, uppers, params):
    """Three independent 2-vectors, each coupled only to the upper variable u: nonconvex, block diagonal."""
    (u,) = uppers
    blocks = x.reshape(3, 2)
    shift = jnp.stack([u, 2 * u, -u])
    return jnp.sum((blocks - shift) ** 4 + jnp.sin(blocks) * shift + 0.5 * blocks**2) + 0.3 * jnp.sum(
        blocks[:, 0] * blocks[:, 1] ** 3
    )


def test_block_diagonal_hessian_matches_dense():
    x = jnp.asarray(np.random.default_rng(7).normal(size=6))
    uppers, du = (jnp.asarray([0.3, -0.2]),), (jnp.asarray([1.0, 0.5]),)
    dense, block = DenseHessian(), BlockDiagonalHessian(2)
    g_d, dir_d = jax.jit(lambda x: dense.newton_system(separable_objective, None, x, (), uppers, None))(x)
    g_b, dir_b = jax.jit(lambda x: block.newton_system(separable_objective, None, x, (), uppers, None))(x)
    np.testing.assert_allclose(g_b, g_d, rtol=1e-12)
    # The eigenvalue floor is relative to the largest eigenvalue in both; with this Hessian it is not active.
    np.testing.assert_allclose(dir_b, dir_d, rtol=1e-10)
    t_d = dense.implicit_tangent(separable_objective, None, x, (), uppers, None, du, None)
    t_b = block.implicit_tangent(separable_objective, None, x, (), uppers, None, du, None)
    np.testing.assert_allclose(t_b, t_d, rtol=1e-10)


def test_bounded_steps_shrink_only_long_blocks_and_leave_sensitivities_alone():
    x = jnp.asarray(np.random.default_rng(7).normal(size=6))
    uppers, du = (jnp.asarray([0.3, -0.2]),), (jnp.asarray([1.0, 0.5]),)
    free = BlockDiagonalHessian(2).newton_system(separable_objective, None, x, (), uppers, None)[1].reshape(3, 2)
    bound = 0.5 * float(np.median(np.max(np.abs(free), axis=1)))
    g, d = BlockDiagonalHessian(2, max_step=bound).newton_system(separable_objective, None, x, (), uppers, None)
    d = np.asarray(d).reshape(3, 2)
    for free_k, d_k in zip(np.asarray(free), d, strict=True):
        scale = min(1.0, bound / np.max(np.abs(free_k)))  # each block on its own, its direction kept
        np.testing.assert_allclose(d_k, scale * free_k, rtol=1e-12)
    assert np.max(np.abs(d)) <= bound * (1 + 1e-12) and float(np.asarray(g) @ d.ravel()) < 0
    dense = DenseHessian(max_step=bound).newton_system(separable_objective, None, x, (), uppers, None)[1]
    dense_free = DenseHessian().newton_system(separable_objective, None, x, (), uppers, None)[1]
    np.testing.assert_allclose(dense, dense_free * bound / np.max(np.abs(dense_free)), rtol=1e-12)
    # With a scale per entry (mixed units), the entry of largest |d_i| * scale_i sets the shrink.
    scale = (1.0, 1.0, 0.1, 1.0, 1.0, 0.1)
    scaled = DenseHessian(max_step=bound, step_scale=scale)
    d_scaled = scaled.newton_system(separable_objective, None, x, (), uppers, None)[1]
    measured = np.max(np.abs(dense_free) * np.asarray(scale))
    np.testing.assert_allclose(d_scaled, dense_free * min(1.0, bound / measured), rtol=1e-12)
    # The implicit tangent is the optimum's, whatever the steps that reached it.
    tangents = [
        h.implicit_tangent(separable_objective, None, x, (), uppers, None, du, None)
        for h in (BlockDiagonalHessian(2, max_step=bound), BlockDiagonalHessian(2))
    ]
    np.testing.assert_allclose(*tangents, rtol=1e-12)


@pytest.mark.parametrize("hessian", [DenseHessian(secant=True), DenseHessian(exact=True)], ids=["secant", "exact"])
def test_better_top_hessians_reach_the_same_solution_in_fewer_iterations(hessian):
    # The paper's approximation leaves out the lower maps' curvature, so its top level converges linearly; the
    # structured secant correction, or the exact total Hessian, restores fast convergence to the same solution.
    better = MultilevelProblem((BANDED_BOTTOM, Level(middle), Level(top, hessian=hessian)))
    z0 = jnp.full(N_TOP, 0.5)
    plain = trilevel_fns("banded")["solve"](z0, WARM["banded"], T_PARAMS, TRI_TOLS)
    fast = jax.jit(better.solve)(z0, WARM["banded"], T_PARAMS, TRI_TOLS)
    assert fast.stats.status == Status.CONVERGED and bool(fast.lower_ok)
    np.testing.assert_allclose(fast.xs[2], plain.xs[2], rtol=0, atol=1e-7)
    assert int(fast.stats.iterations) < int(plain.stats.iterations), (fast.stats.iterations, plain.stats.iterations)


def middle_of_the_top_only(y, lowers, uppers, params):
    """A middle level that reads only the top (uses_lower=False): y*(z) is nonlinear, so its curvature counts."""
    (z,) = uppers
    return 0.5 * jnp.sum((y - T_R @ jnp.tanh(z)) ** 2) + 0.05 * jnp.sum(y**4)


def top_holding_the_bottom(z, lowers, uppers, params):
    """The bottom's objective whole, plus terms of the middle and the top: the bottom's adjoint is zero."""
    x0, y = lowers
    return bottom_banded(x0, (), (y, z), params) + 0.5 * jnp.sum((y - 1.0) ** 2) + 0.1 * jnp.sum(z**4)


@pytest.mark.parametrize(
    "top_objective, tensor_levels",
    [(top, (0, 1)), (top_holding_the_bottom, (1,))],
    ids=["both-levels", "middle-only-bottom-held-whole"],
)
def test_the_maps_tensor_terms_make_the_approximation_exact(top_objective, tensor_levels):
    # The adjoint method adds the lower maps' second-order terms to the paper's approximation. With every level
    # whose adjoint is not zero among `tensor_levels`, the sum is the exact Hessian of the reduced objective.
    def stack(hessian):
        middle_level = Level(middle_of_the_top_only, uses_lower=False)
        return MultilevelProblem((BANDED_BOTTOM, middle_level, Level(top_objective, hessian=hessian)))

    plain, full = stack(DenseHessian()), stack(DenseHessian(tensor_levels=tensor_levels))
    warm, tols = WARM["banded"], TRI_TOLS

    @jax.jit
    def matrices(z):
        lowers = plain.lower_solution(2, z, warm, (), T_PARAMS, TRI_TOLS)
        lin = lambda v: plain.lowers_direction(2, z, lowers, (), T_PARAMS, tols, v)  # noqa: E731
        _, paper = DenseHessian().newton_matrix(top_objective, lin, z, lowers, (), T_PARAMS)
        exact = jax.hessian(lambda v: plain.reduced_objective(2, v, lowers, (), T_PARAMS, tols))(z)
        return paper, paper + full.map_curvature(2, z, lowers, (), T_PARAMS, lin), exact

    for z in TOP_POINTS:
        paper, corrected, exact = matrices(jnp.asarray(z))
        assert rel_err(paper, exact) > 1e-2  # the tensor terms matter here
        assert rel_err(corrected, exact) < 1e-8

    z0 = jnp.full(N_TOP, 0.5)
    slow = jax.jit(plain.solve)(z0, warm, T_PARAMS, tols)
    fast = jax.jit(full.solve)(z0, warm, T_PARAMS, tols)
    assert fast.stats.status == Status.CONVERGED and bool(fast.lower_ok)
    np.testing.assert_allclose(fast.xs[2], slow.xs[2], rtol=0, atol=1e-7)
    assert int(fast.stats.iterations) < int(slow.stats.iterations), (fast.stats.iterations, slow.stats.iterations)


def test_tensor_terms_refuse_a_level_that_reads_the_levels_below():
    problem = MultilevelProblem((BANDED_BOTTOM, Level(middle), Level(top, hessian=DenseHessian(tensor_levels=(1,)))))
    with pytest.raises(ValueError, match="level 1 must lie below it and not read the levels below itself"):
        jax.jit(problem.solve)(jnp.zeros(N_TOP), WARM["banded"], T_PARAMS, TRI_TOLS)


# -- 5./6. a nonconvex bilevel problem: the PD Newton system, vmap, recompiles -----------------


def nonconvex_bottom(x0, lowers, uppers, params):
    (x1,) = uppers
    return 0.5 * x0 @ (Q_A @ x0) - x0 @ (Q_B @ x1) + 0.1 * jnp.sum(x0**4)


def nonconvex_top(x1, lowers, uppers, a):
    """0.5 ||x0 - c||^2 + 0.5 sum cos(2 x1) + 0.01 ||x1||^2 + a'x1: concave near x1 = 0."""
    (x0,) = lowers
    wave = 0.5 * jnp.sum(jnp.cos(2.0 * x1)) + 0.01 * jnp.sum(x1**2)
    return 0.5 * jnp.sum((x0 - Q_C) ** 2) + wave + a @ x1


NONCONVEX = MultilevelProblem((Level(nonconvex_bottom), Level(nonconvex_top)))


def test_dense_newton_system_is_positive_definite_where_hessian_is_not():
    tols, a0 = Q_TOLS, jnp.zeros(Q_N1)
    x1 = jnp.array([0.1, -0.2, 0.05])

    def solve_below(x, lowers_warm, params):
        return NONCONVEX.lower_solution(1, x, lowers_warm, (), params, tols)

    def reduced(v):
        return NONCONVEX.reduced_objective(1, v, Q_WARM, (), a0, tols)

    @jax.jit
    def pieces(x1):
        """The lower solutions, d x0*/d x1, and the reduced objective's gradient and Hessian."""
        lowers = solve_below(x1, Q_WARM, a0)
        jac = jax.jacfwd(lambda v: solve_below(v, lowers, a0)[0])(x1)
        return lowers, jac, jax.grad(reduced)(x1), jax.hessian(reduced)(x1)

    lowers, jac, grad, true_hessian = pieces(x1)
    assert np.linalg.eigvalsh(true_hessian).min() < -0.5  # clearly indefinite here

    # The direction is d(a) = -H^-1 (g + a), with H independent of the linear term a'x1 (the lower
    # solutions ignore it), so probing a = 0, e_1, ..., e_n recovers the H the strategy builds.
    def lower_tangent(dx):  # d(lower solutions) along dx, through the public implicit maps
        return jax.jvp(lambda v: solve_below(v, lowers, a0), (x1,), (dx,))[1]

    @jax.jit
    @jax.vmap
    def system(a):
        return DenseHessian().newton_system(nonconvex_top, lower_tangent, x1, lowers, (), a)

    gs, ds = system(jnp.concatenate([a0[None], jnp.eye(Q_N1)]))
    g, d = gs[0], ds[0]
    np.testing.assert_allclose(g, grad, rtol=1e-10)
    h_inv = -(ds[1:] - d).T  # column i: -(d(e_i) - d(0)) = H^-1 e_i
    h_built = np.linalg.inv(h_inv)
    assert rel_err(h_built, h_built.T) < 1e-6
    assert np.linalg.eigvalsh(0.5 * (h_built + h_built.T)).min() > 0
    assert float(g @ d) < 0  # a descent direction

    # It is the paper's approximation J'(d^2 O / dz^2)J (z = (x0, x1), J = dz/dx1, no tensor
    # terms) with its eigenvalues replaced by their magnitudes, floored at DenseHessian's floor: here the
    # approximation is itself indefinite, so this regularisation is what makes it positive definite.
    jz = np.vstack([jac, np.eye(Q_N1)])
    z = jnp.concatenate([lowers[0], x1])
    o_zz = jax.jit(jax.hessian(lambda z: nonconvex_top(z[Q_N0:], (z[:Q_N0],), (), a0)))(z)
    lam, vec = np.linalg.eigh(jz.T @ o_zz @ jz)
    assert lam.min() < 0
    floor = DenseHessian().eig_rel * np.abs(lam).max() + DenseHessian().eig_abs
    h_want = vec @ np.diag(np.maximum(np.abs(lam), floor)) @ vec.T
    assert rel_err(h_built, h_want) < 1e-6


def test_vmap_over_initial_guesses_equals_separate_solves():
    x1s = jnp.asarray(np.random.default_rng(5).normal(size=(4, Q_N1)))
    a = jnp.zeros(Q_N1)
    batched = jax.jit(jax.vmap(NONCONVEX.solve, in_axes=(0, None, None, None)))(x1s, Q_WARM, a, Q_TOLS)
    single = jax.jit(NONCONVEX.solve)
    for i in range(4):
        sol = single(x1s[i], Q_WARM, a, Q_TOLS)
        assert sol.stats.status == Status.CONVERGED
        assert int(batched.stats.status[i]) == int(sol.stats.status)
        assert bool(batched.lower_ok[i]) and bool(sol.lower_ok)
        for xb, xs in zip(batched.xs, sol.xs, strict=True):
            np.testing.assert_allclose(xb[i], xs, rtol=0, atol=1e-10)


def test_new_values_do_not_recompile():
    traces, solve = Q_TRACES, Q_SOLVE
    sol = solve(jnp.ones(Q_N1), Q_WARM, jnp.asarray(Q_C), Q_TOLS)
    np.testing.assert_allclose(sol.xs[1], quadratic_x1_star(Q_C), atol=1e-8)
    compiled_traces = len(traces)
    assert compiled_traces > 0

    # New params, tolerances and initial guesses are traced values: same compiled function.
    c2 = np.random.default_rng(6).normal(size=Q_N0)
    sol = solve(jnp.zeros(Q_N1), (jnp.ones(Q_N0),), jnp.asarray(c2), (1e-13, 1e-11))
    assert len(traces) == compiled_traces
    np.testing.assert_allclose(sol.xs[1], quadratic_x1_star(c2), atol=1e-8)


# -- 7./8. levels that do not converge ---------------------------------------------------------


def rosenbrock(v):
    return (1.0 - v[0]) ** 2 + 100.0 * (v[1] - v[0] ** 2) ** 2


def test_max_steps_is_reported_without_nan():
    def bottom(x0, lowers, uppers, params):  # x0*(x1) = x1
        (x1,) = uppers
        return 0.5 * jnp.sum((x0 - x1) ** 2)

    def top(x1, lowers, uppers, params):
        (x0,) = lowers
        return rosenbrock(x1) + 0.1 * jnp.sum(x0**2)

    def hard_bottom(x0, lowers, uppers, params):
        (x1,) = uppers
        return rosenbrock(x0) + 0.5 * jnp.sum((x0 - x1) ** 2)

    start, tols = jnp.array([-1.2, 1.0]), (1e-12, 1e-10)
    two_steps = NewtonOptions(max_steps=2)  # Newton needs ~20 steps on Rosenbrock from here
    problem = MultilevelProblem((Level(bottom), Level(top, options=two_steps)))
    sol = jax.jit(problem.solve)(start, (jnp.zeros(2),), None, tols)
    assert sol.stats.status == Status.MAX_STEPS
    assert int(sol.stats.iterations) == 2
    assert bool(sol.lower_ok)  # the bottom itself is easy
    assert all_finite(sol.xs) and all_finite((sol.stats.grad_norm, sol.stats.objective))
    assert all_finite(sol.stats.history.objective[:3])

    problem = MultilevelProblem((Level(hard_bottom, options=two_steps), Level(top)))
    solve_bottom = jax.jit(problem.solve_level, static_argnums=0)
    x0, lowers, stats = solve_bottom(0, start, (), (jnp.zeros(2),), None, tols)
    assert stats.status == Status.MAX_STEPS and lowers == ()
    assert all_finite((x0, stats.grad_norm, stats.objective))


def test_lower_not_converged_is_reported():
    # (a) An unattainable bottom tolerance: the bottom always stops at MAX_STEPS, though it is
    # exactly solved (a quadratic), so the top converges and must say that its lower did not.
    problem = quadratic_problem(bottom_options=NewtonOptions(max_steps=3))
    sol = jax.jit(problem.solve)(jnp.ones(Q_N1), Q_WARM, jnp.asarray(Q_C), (-1.0, 1e-10))
    assert sol.stats.status == Status.LOWER_NOT_CONVERGED
    assert not bool(sol.lower_ok)
    np.testing.assert_allclose(sol.xs[1], quadratic_x1_star(Q_C), atol=1e-8)
    assert all_finite(sol.xs)

    # (b) A bottom that really cannot converge in one Newton step per evaluation: a flat quartic
    # well (Newton shrinks the error only by a factor 2/3 per step). The top cannot converge on
    # the inexact lower solutions; it never reports CONVERGED and its lower_ok is False (its
    # status is LINE_SEARCH_FAILED: LOWER_NOT_CONVERGED only replaces CONVERGED).
    def quartic_bottom(x0, lowers, uppers, params):
        (x1,) = uppers
        return jnp.sum((x0 - x1) ** 4) + 1e-3 * jnp.sum((x0 - x1) ** 2) + 0.01 * jnp.sum(x0**2)

    def top(x1, lowers, uppers, p):
        (x0,) = lowers
        return 0.5 * jnp.sum((x0 - p) ** 2) + 0.1 * jnp.sum(x1**2)

    one_step = NewtonOptions(max_steps=1)
    problem = MultilevelProblem((Level(quartic_bottom, options=one_step), Level(top)))
    sol = jax.jit(problem.solve)(jnp.array([3.0, -2.0]), (jnp.zeros(2),), jnp.array([1.0, 0.5]), (1e-12, 1e-9))
    assert not bool(sol.lower_ok)
    assert sol.stats.status != Status.CONVERGED
    assert sol.stats.status in (Status.LOWER_NOT_CONVERGED, Status.LINE_SEARCH_FAILED)
    assert all_finite(sol.xs)


def test_line_search_trials_at_once_take_the_same_steps_as_backtracking_in_turn():
    # Evaluating m halvings per round (vmapped) must pick the step that backtracking one trial at a time
    # picks: every trial starts from the same warm start of the level below.
    def bottom(x0, lowers, uppers, params):  # x0*(x1) = x1, through a Newton solve
        (x1,) = uppers
        return 0.5 * jnp.sum((x0 - x1) ** 2) + 0.05 * jnp.sum(x0**4)

    def top(x1, lowers, uppers, params):
        (x0,) = lowers
        return rosenbrock(x0) + 0.01 * jnp.sum(x1**2)

    start, tols = jnp.array([-1.2, 1.0]), (1e-12, 1e-8)

    def solve(trials):
        options = NewtonOptions(max_steps=60, line_search_trials=trials)
        problem = MultilevelProblem((Level(bottom), Level(top, options=options)))
        return jax.jit(problem.solve)(start, (jnp.zeros(2),), None, tols)

    in_turn, at_once = solve(1), solve(3)
    steps = np.asarray(in_turn.stats.history.step_size)
    assert in_turn.stats.status == Status.CONVERGED
    assert np.nanmin(steps[1 : int(in_turn.stats.iterations) + 1]) <= 0.125  # it did backtrack, over rounds of 3
    assert int(at_once.stats.iterations) == int(in_turn.stats.iterations)
    np.testing.assert_allclose(at_once.stats.history.step_size, steps, rtol=0, atol=0)
    np.testing.assert_allclose(at_once.stats.history.objective, in_turn.stats.history.objective, rtol=1e-13)
    np.testing.assert_allclose(at_once.xs[1], in_turn.xs[1], rtol=0, atol=1e-12)
    # Every evaluated trial's lower-level work is counted, so the parallel rounds report more of it.
    assert int(at_once.stats.lower_iterations) > int(in_turn.stats.lower_iterations)


def test_hinge_steps_land_on_a_bound_the_newton_model_does_not_see():
    # f pulls x toward large values against a stiff squared hinge at x = 1 that the Newton model at x < 1 does
    # not see: its steps overshoot, backtracking lands short of the bound, and plain Newton creeps up to it. One
    # more trial at the fitted hinge's minimiser lands past the bound, where the model sees it.
    def f(x):
        return 0.5e-3 * jnp.sum(x**2) - jnp.sum(x) + 1e4 * jnp.sum(jnp.maximum(x - 1.0, 0.0) ** 2)

    def value_fn(x, aux):
        return f(x), aux, LowerReport(jnp.bool_(True), jnp.int32(0))

    def system(x, aux):
        return jax.grad(f)(x), -jnp.linalg.solve(jax.hessian(f)(x), jax.grad(f)(x))

    @functools.partial(jax.jit, static_argnums=(0, 1))
    def solve(hinge: bool, trials: int):
        options = NewtonOptions(max_steps=60, max_backtracks=40, hinge_step=hinge, line_search_trials=trials)
        return newton_minimize(value_fn, system, jnp.array([0.0, 0.5]), (), 1e-9, options)[0::2]

    (x_plain, plain), (x_hinge, hinge) = solve(False, 1), solve(True, 1)
    assert plain.status == hinge.status == Status.CONVERGED
    np.testing.assert_allclose(x_hinge, x_plain, rtol=0, atol=1e-9)
    assert 2 * int(hinge.iterations) <= int(plain.iterations), (hinge.iterations, plain.iterations)  # 4 and 8
    # Rounds of trials at once take the same steps (every lane evaluates the hinge step).
    x_rounds, rounds = solve(True, 3)
    np.testing.assert_allclose(rounds.history.step_size, hinge.history.step_size, rtol=0, atol=0)
    np.testing.assert_allclose(x_rounds, x_hinge, rtol=0, atol=1e-12)


def test_a_newton_loop_stops_at_the_first_iterate_whose_models_full_step_gains_too_little():
    # Half Newton steps on a quartic bowl converge linearly; with tol = 0 only objective_rtol stops the loop: at the
    # first iterate where -g.d (what the model's full step gains at most) is within rtol (1 + |f|), one iterate
    # before the realised gain of a step would be.
    rtol = 1e-6

    def f(x):
        return jnp.sum(0.25 * x**4 + 0.5 * x**2) + 1.0

    def value_fn(x, aux):
        return f(x), aux, LowerReport(jnp.bool_(True), jnp.int32(0))

    def system(x, aux):
        g = jax.grad(f)(x)
        return g, -0.5 * jnp.linalg.solve(jax.hessian(f)(x), g)

    options = NewtonOptions(max_steps=40, objective_rtol=rtol)
    x, _, stats = jax.jit(lambda x0: newton_minimize(value_fn, system, x0, (), 0.0, options))(jnp.array([2.0, -1.0]))
    assert stats.status == Status.CONVERGED
    n = int(stats.iterations)
    objectives = np.asarray(stats.history.objective[: n + 1])
    xs = [np.array([2.0, -1.0])]  # the iterates, replayed: the half steps are all accepted
    for _ in range(n):
        g, d = system(jnp.asarray(xs[-1]), ())
        xs.append(xs[-1] + np.asarray(d))
    np.testing.assert_allclose(f(jnp.asarray(xs[-1])), objectives[-1], rtol=1e-12)
    model_gain = [float(-jnp.vdot(*system(jnp.asarray(x_i), ()))) for x_i in xs]
    small = rtol * (1 + np.abs(objectives))
    assert model_gain[n] <= small[n] and all(model_gain[i] > small[i] for i in range(n)), (model_gain, small)
    assert objectives[n - 1] - objectives[n] > small[n]  # the realised gain alone would have taken another step


def test_trials_start_the_lower_levels_at_their_first_order_prediction():
    # The top level's trials warm-start the level below at x0 + t dx0/dx1 d (its sensitivity along the step):
    # the same iterates as starting it at the last solution, in fewer lower Newton steps; and where the lower
    # solution map is linear (the quadratic bilevel) the prediction is exact, so no trial needs a lower step.
    def bottom(x0, lowers, uppers, params):  # x0*(x1), nonlinear in x1
        (x1,) = uppers
        return 0.5 * jnp.sum((x0 - x1) ** 2) + 0.05 * jnp.sum(x0**4)

    def top(x1, lowers, uppers, params):
        (x0,) = lowers
        return rosenbrock(x0) + 0.01 * jnp.sum(x1**2)

    problem = MultilevelProblem((Level(bottom), Level(top, options=NewtonOptions(max_steps=60))))
    start, tols = jnp.array([-1.2, 1.0]), (1e-12, 1e-8)

    @functools.partial(jax.jit, static_argnums=0)
    def solve(predict: bool):
        value_fn, system, _, predicts = problem.newton_functions(1, start, (), None, tols)
        assert predicts

        def without_prediction(x, lowers):
            return system(x, lowers)[:2]

        return newton_minimize(
            value_fn,
            system if predict else without_prediction,
            start,
            (jnp.zeros(2),),
            tols[1],
            problem.levels[1].options,
            predicts_aux=predict,
        )

    (x_p, _, predicted), (x_l, _, last) = solve(True), solve(False)
    assert predicted.status == last.status == Status.CONVERGED
    assert int(predicted.iterations) == int(last.iterations) > 5
    np.testing.assert_allclose(predicted.history.step_size, last.history.step_size, rtol=0, atol=0)
    np.testing.assert_allclose(x_p, x_l, rtol=0, atol=1e-9)
    assert int(predicted.lower_iterations) < 0.8 * int(last.lower_iterations)
    # The solver's own top level predicts too: it takes the predicted run's steps.
    sol = jax.jit(problem.solve)(start, (jnp.zeros(2),), None, tols)
    assert int(sol.stats.lower_iterations) == int(predicted.lower_iterations)

    linear = Q_SOLVE(jnp.ones(Q_N1), Q_WARM, jnp.asarray(Q_C), Q_TOLS)
    n = int(linear.stats.iterations)
    assert n >= 1 and int(linear.stats.history.lower_iterations[0]) > 0
    np.testing.assert_array_equal(linear.stats.history.lower_iterations[1 : n + 1], 0)


# -- 10. the flat loop over a batch of starts ----------------------------------------------------


def independent_middle(y, lowers, uppers, params):
    """A middle level that does not read the bottom (uses_lower=False), with several local minima."""
    (z,) = uppers
    return 0.5 * jnp.sum((y - T_R @ z) ** 2) + 0.05 * jnp.sum(y**4) + 0.3 * jnp.sum(jnp.cos(3.0 * y))


def flat_stack(top_options: NewtonOptions, top_hessian: DenseHessian) -> MultilevelProblem:
    return MultilevelProblem(
        (
            BANDED_BOTTOM,
            Level(independent_middle, uses_lower=False, options=NewtonOptions(max_steps=30)),
            Level(top, hessian=top_hessian, options=top_options),
        )
    )


@pytest.mark.parametrize(
    "top_options, top_hessian, quorum, shares",
    [
        (NewtonOptions(max_steps=40), DenseHessian(), 0.0, (1.0, 1.0, 1)),
        (NewtonOptions(max_steps=40, line_search_trials=3, objective_rtol=1e-9), DenseHessian(), 0.0, (1.0, 1.0, 1)),
        # systems wait for every unfinished start; every piece at two widths, all five rows or one
        (NewtonOptions(max_steps=40), DenseHessian(), 1.0, (1.0, 1.0, 3)),
        # a cap that stops some starts early; two of the five starts' systems a round (the secant's memory gathered),
        # and each lower level's rounds for two of the five lanes, at widths two and one
        (NewtonOptions(max_steps=6), DenseHessian(secant=True), 0.5, (0.4, 0.4, 2)),
        (NewtonOptions(max_steps=40, hinge_step=True), DenseHessian(tensor_levels=(0, 1)), 0.0, (1.0, 1.0, 1)),
        # one start's system a round and three of the fifteen lanes' rounds: the others wait, longest-waiting first
        (NewtonOptions(max_steps=40, line_search_trials=3, hinge_step=True), DenseHessian(), 0.0, (0.2, 0.2, 2)),
    ],
    ids=["backtracking", "trials-rtol", "full-quorum", "secant-capped-shared", "hinge-tensor", "trials-hinge-one"],
)
def test_flat_loop_takes_each_start_through_the_nested_solves_iterates(top_options, top_hessian, quorum, shares):
    # Starts that converge, fail their line search or hit the cap at different iterations: each start in the
    # flat loop must take the iterates, statuses and lower-level work of its own nested solve, whatever the share
    # of starts whose top-level systems, and of lanes whose lower-level rounds, a loop iteration computes, and at
    # whatever batch width.
    problem = flat_stack(top_options, top_hessian)
    tols = (1e-12, 1e-11, 1e-8)
    starts = jnp.asarray(1.5 * np.random.default_rng(0).normal(size=(5, N_TOP)))
    warm = (jnp.zeros((5, N_STEPS, DIM)), jnp.zeros((5, N_MID)))
    nested = jax.jit(jax.vmap(problem.solve, in_axes=(0, 0, None, None)))(starts, warm, T_PARAMS, tols)
    flat = jax.jit(solve_flat, static_argnums=(0, 5, 7, 8, 9))(
        problem, starts, warm, T_PARAMS, tols, quorum, None, *shares
    )
    for name in ("status", "iterations", "lower_iterations"):
        np.testing.assert_array_equal(getattr(flat.stats, name), getattr(nested.stats, name), err_msg=name)
    np.testing.assert_array_equal(flat.lower_ok, nested.lower_ok)
    # The two loops are different programs, whose rounding may differ (gathered systems are computed in batches of
    # another width; the tests' XLA flags pick other CPU kernels). A start that does not converge sits where that
    # grows: one whose line search fails, solved alone, differs from the batch of five by 3e-6.
    rounding = np.where(np.asarray(nested.stats.status) == Status.CONVERGED, 1e-12, 1e-5)
    for xf, xn in zip(flat.xs, nested.xs, strict=True):
        assert np.all(np.abs(xf - xn).reshape(5, -1) <= rounding[:, None])
    for i, tol in enumerate(rounding):
        np.testing.assert_allclose(flat.stats.history.objective[i], nested.stats.history.objective[i], rtol=tol)
        exact = 0 if tol == 1e-12 else tol  # the same step sizes, bit for bit, where rounding cannot grow
        np.testing.assert_allclose(flat.stats.history.step_size[i], nested.stats.history.step_size[i], rtol=exact)
    if top_options.max_steps > 6:
        assert len(set(np.asarray(nested.stats.iterations).tolist())) > 1  # the starts stop at different iterations


@pytest.mark.parametrize("hessian", [DenseHessian(), DenseHessian(secant=True)], ids=["dense", "secant"])
def test_a_traced_top_level_cap_stops_both_loops_where_the_static_cap_does(hessian):
    # One program for every cap (screening's first round): the traced `top_steps` must give the iterates of a
    # stack whose top level has that many `max_steps`, in the nested and the flat loop. A start stopped by that
    # cap ends without the Newton system at its last iterate (its continuation computes it): gradient NaN, the
    # secant's memory carried through the skipped system unchanged.
    tols = (1e-12, 1e-11, 1e-8)
    starts = jnp.asarray(1.5 * np.random.default_rng(0).normal(size=(5, N_TOP)))
    warm = (jnp.zeros((5, N_STEPS, DIM)), jnp.zeros((5, N_MID)))
    static = flat_stack(NewtonOptions(max_steps=3), hessian)
    traced = flat_stack(NewtonOptions(max_steps=40), hessian)
    expected = jax.jit(jax.vmap(static.solve, in_axes=(0, 0, None, None)))(starts, warm, T_PARAMS, tols)
    cap = jnp.int32(3)
    nested = jax.jit(jax.vmap(traced.solve, in_axes=(0, 0, None, None, None)))(starts, warm, T_PARAMS, tols, cap)
    flat = jax.jit(solve_flat, static_argnums=(0, 5))(traced, starts, warm, T_PARAMS, tols, 0.0, cap)
    # One start unbatched (a CPU's path): there the skipped system is a real branch, not a select.
    first = jax.tree.map(lambda a: a[0], (starts, warm))
    alone = jax.tree.map(lambda a: a[None], jax.jit(traced.solve)(*first, T_PARAMS, tols, cap))
    assert np.any(np.asarray(expected.stats.status) == Status.MAX_STEPS)  # the cap stops some starts
    for solution in (nested, flat, alone):
        expected_k = jax.tree.map(lambda a, k=solution.stats.status.shape[0]: a[:k], expected)
        for name in ("status", "iterations", "lower_iterations"):
            np.testing.assert_array_equal(getattr(solution.stats, name), getattr(expected_k.stats, name), err_msg=name)
        for x, x_expected in zip(solution.xs, expected_k.xs, strict=True):
            np.testing.assert_allclose(x, x_expected, rtol=0, atol=1e-12)
        np.testing.assert_allclose(solution.stats.history.objective[:, :4], expected_k.stats.history.objective)
        assert np.all(np.isnan(solution.stats.history.objective[:, 4:]))  # the buffer is sized by max_steps
        assert np.all(np.asarray(expected.stats.iterations) == 3)  # every start reaches the cap
        assert np.all(np.isnan(solution.stats.grad_norm)) and np.all(np.isnan(solution.stats.history.grad_norm[:, 3]))
        np.testing.assert_allclose(solution.stats.history.grad_norm[:, :3], expected_k.stats.history.grad_norm[:, :3])


def test_an_evaluation_at_the_guesses_is_a_solve_capped_at_zero_iterations():
    # A screening round at the guesses runs `evaluate`, a program without the top-level loop: each start must get
    # what the capped solve gives it, in the nested loop, the flat one and unbatched, statistics and history too.
    tols = (1e-12, 1e-11, 1e-8)
    starts = jnp.asarray(1.5 * np.random.default_rng(0).normal(size=(5, N_TOP)))
    warm = (jnp.zeros((5, N_STEPS, DIM)), jnp.zeros((5, N_MID)))
    problem = flat_stack(NewtonOptions(max_steps=6), DenseHessian())
    cap = jnp.int32(0)
    evaluated = jax.jit(jax.vmap(problem.evaluate, in_axes=(0, 0, None, None)))(starts, warm, T_PARAMS, tols)
    nested = jax.jit(jax.vmap(problem.solve, in_axes=(0, 0, None, None, None)))(starts, warm, T_PARAMS, tols, cap)
    flat = jax.jit(solve_flat, static_argnums=(0, 5))(problem, starts, warm, T_PARAMS, tols, 0.0, cap)
    first = jax.tree.map(lambda a: a[0], (starts, warm))
    alone = jax.tree.map(lambda a: a[None], jax.jit(problem.evaluate)(*first, T_PARAMS, tols))
    assert np.all(np.isfinite(evaluated.stats.objective)) and np.all(np.asarray(evaluated.lower_ok))
    for solution in (nested, flat):
        for name in ("status", "iterations", "lower_iterations", "lower_ok"):
            np.testing.assert_array_equal(getattr(evaluated.stats, name), getattr(solution.stats, name), err_msg=name)
        for x, x_solved in zip(evaluated.xs, solution.xs, strict=True):
            np.testing.assert_allclose(x, x_solved, rtol=0, atol=1e-12)
        for got, want in zip(evaluated.stats.history, solution.stats.history, strict=True):
            np.testing.assert_allclose(got, want, rtol=1e-12)  # entry 0 written, the rest NaN (or 0) alike
        np.testing.assert_allclose(evaluated.stats.objective, solution.stats.objective, rtol=1e-12)
        assert np.all(np.isnan(solution.stats.grad_norm)) and np.all(np.isnan(evaluated.stats.grad_norm))
    for got, want in zip(jax.tree.leaves(alone), jax.tree.leaves(evaluated), strict=True):
        np.testing.assert_allclose(got[:1], want[:1], rtol=1e-12)


def test_flat_loop_refuses_a_middle_level_that_reads_the_levels_below():
    with pytest.raises(ValueError, match=r"level 1 .*uses_lower=True"):
        solve_flat(DENSE_TRI, jnp.zeros((2, N_TOP)), (jnp.zeros((2, N_BOT)), jnp.zeros((2, N_MID))), T_PARAMS, TRI_TOLS)


def test_flat_loop_refuses_a_share_outside_zero_to_one_and_no_width():
    stack = flat_stack(NewtonOptions(), DenseHessian())
    warm = (jnp.zeros((2, N_STEPS, DIM)), jnp.zeros((2, N_MID)))
    for name, share in (("system_share", 0.0), ("lower_share", 1.5)):
        with pytest.raises(ValueError, match=rf"{name} = {share}: expected a number in \(0, 1\]"):
            solve_flat(stack, jnp.zeros((2, N_TOP)), warm, T_PARAMS, TRI_TOLS, **{name: share})
    with pytest.raises(ValueError, match=r"widths = 0: expected a whole number of at least 1"):
        solve_flat(stack, jnp.zeros((2, N_TOP)), warm, T_PARAMS, TRI_TOLS, widths=0)


def test_stretched_negative_curvature_steps_walk_a_concave_stretch_in_fewer_iterations():
    # A double well started on its hump: f'' < 0 for |x1| < 1/sqrt(3), where saddle-free Newton's step -g / |f''|
    # about doubles x1 per iteration. Stretched 4 times along the negative-curvature eigenvector, the steps leave
    # the hump sooner and reach the same minimum; a positive-definite matrix's direction is left as it was.
    def f(x):
        return 0.25 * x[0] ** 4 - 0.5 * x[0] ** 2 + x[1] ** 2 + 0.1 * x[0] * x[1]

    h = jax.hessian(f)(jnp.array([0.01, 0.0]))
    lam, vec = np.linalg.eigh(np.asarray(h))
    assert lam[0] < 0 < lam[1]
    g = jnp.array([0.3, -0.2])
    stretched = np.asarray(DenseHessian(negative_stretch=4.0).direction(h, g))
    expected = -vec @ (np.array([4.0, 1.0]) * (vec.T @ np.asarray(g)) / np.abs(lam))
    np.testing.assert_allclose(stretched, expected, rtol=1e-12)
    spd = jnp.array([[2.0, 0.3], [0.3, 1.0]])
    np.testing.assert_allclose(DenseHessian(negative_stretch=4.0).direction(spd, g), DenseHessian().direction(spd, g))

    def value_fn(x, aux):
        return f(x), aux, LowerReport(jnp.bool_(True), jnp.int32(0))

    @functools.partial(jax.jit, static_argnums=0)
    def solve(stretch: float):
        hessian = DenseHessian(negative_stretch=stretch)

        def system(x, aux):
            return jax.grad(f)(x), hessian.direction(jax.hessian(f)(x), jax.grad(f)(x))

        return newton_minimize(value_fn, system, jnp.array([0.01, 0.0]), (), 1e-10, NewtonOptions(max_steps=60))[0::2]

    (x_plain, plain), (x_stretched, stretched) = solve(1.0), solve(4.0)
    assert plain.status == stretched.status == Status.CONVERGED
    np.testing.assert_allclose(x_stretched, x_plain, atol=1e-8)
    assert abs(float(x_plain[0])) > 0.9  # one of the wells, not the hump
    assert int(stretched.iterations) + 2 <= int(plain.iterations), (stretched.iterations, plain.iterations)  # 8 and 11
