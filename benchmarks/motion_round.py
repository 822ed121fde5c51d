"""What one motion-level Newton round costs, piece by piece, for L lanes (trajectories) at once.

The flat batch loop spends most of its iterations in motion rounds: for every lane that needs one, the gradient and
Gauss-Newton blocks (jacfwd through each step's limit and collision residuals), the dense matrix, its Cholesky
factor, two triangular solves and the line search's objectives. Each piece is jitted on its own, vmapped over L
random trajectories of the scene (joint values uniform in [-2, 2] rad: many pairs inside the margin), and timed
`--repeats` times (the median is reported). For scale: the step residuals alone (one pass through the pairs) and the
Jacobians of the moving points (sphere centres, TCPs) that any Jacobian of the pairs starts from; `contact_terms`:
the Gauss-Newton blocks and gradient from the rows of the pairs in contact only, gathered `--contact-rows` at a time
(`planner.contacts`; the random trajectories have many contacts, so this is its cost at its worst);
`exact_blocks` and `contact_exact_blocks`: the exact blocks that the sensitivities use, through every pair and from
the pairs in contact; and, as a
candidate for the two triangular solves, `band_scan_solves`: the factor's band blocks with their diagonal blocks
inverted, then two unrolled scans of matrix-vector products (not in the library; on the H100 it took 0.5 to 0.6 ms
against 0.9 ms at 64 to 512 lanes, benchmarks/RESULTS.md, session 33).

    python3 benchmarks/motion_round.py --platform gpu --dtype float32 --lanes 64 512 1024
    .venv/bin/python benchmarks/motion_round.py --platform cpu --dtype float64 --lanes 1 8
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default="ur5_pick_place", help="bundled scene name or .toml path")
    parser.add_argument("--lanes", type=int, nargs="+", default=[1, 8])
    parser.add_argument("--dtype", choices=("float32", "float64"), default="float32")
    parser.add_argument("--platform", choices=("cpu", "gpu"), default=None)
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--contact-rows", type=int, default=64, help="slots of the contact_terms piece")
    parser.add_argument("--out", default=None, help="write the rows as JSON here")
    args = parser.parse_args()
    import jax

    if args.platform:
        jax.config.update("jax_platforms", {"cpu": "cpu", "gpu": "cuda"}[args.platform])
    jax.config.update("jax_enable_x64", args.dtype == "float64")
    import jax.numpy as jnp
    import numpy as np

    from jaxgrasp import PlanningProblem
    from jaxgrasp.bench import load_suite
    from jaxgrasp.multilevel import linalg
    from jaxgrasp.multilevel.banded import banded_to_dense
    from jaxgrasp.planner import terms
    from jaxgrasp.planner.solve import home_pose
    from jaxgrasp.robots.kinematics import tcp_and_spheres

    (scene,) = load_suite([args.scene], seed=args.seed, steps=None)
    problem = PlanningProblem(scene)
    levels, arrays, weights = problem.levels, problem.arrays, problem.weights
    params = (arrays, weights)
    x_pose = home_pose(problem.layout, arrays)
    uppers = (x_pose, problem.x_top_init)
    grasps, h_rot, h_pos = terms.split_top(problem.layout, arrays, problem.x_top_init)
    n_steps, dof = arrays.pinned.shape
    steps = jnp.arange(n_steps)

    def residuals(x):
        q = terms.trajectory(arrays, x, x_pose)
        return jax.vmap(lambda q_i, s: levels.motion_step_residuals(q_i, s, uppers[1], params))(q, steps)

    def points_jacobian(x):
        q = terms.trajectory(arrays, x, x_pose)
        return jax.vmap(jax.jacfwd(lambda q_i: tcp_and_spheres(problem.robot, q_i)))(q)

    def band_scan_solves(factor):
        blocks = factor.reshape(n_steps, dof, n_steps, dof)
        band = [jnp.moveaxis(jnp.diagonal(blocks, -k, 0, 2), -1, 0) for k in range(3)]  # L[i + k, i]
        eye = jnp.broadcast_to(jnp.eye(dof, dtype=factor.dtype), band[0].shape)
        inverse = jax.lax.linalg.triangular_solve(band[0], eye, left_side=True, lower=True)
        zero = jnp.zeros((dof,), factor.dtype)
        below1 = jnp.concatenate([jnp.zeros((1, dof, dof), factor.dtype), band[1]])  # L[i, i - 1]
        below2 = jnp.concatenate([jnp.zeros((2, dof, dof), factor.dtype), band[2]])  # L[i, i - 2]

        def forward(carry, row):
            y1, y2 = carry
            inv, l1, l2, b = row
            y = inv @ (b - l1 @ y1 - l2 @ y2)
            return (y, y1), y

        rhs = jnp.ones((n_steps, dof), factor.dtype)
        _, y = jax.lax.scan(forward, (zero, zero), (inverse, below1, below2, rhs), unroll=True)
        above1 = jnp.concatenate([band[1], jnp.zeros((1, dof, dof), factor.dtype)])  # L[i + 1, i]
        above2 = jnp.concatenate([band[2], jnp.zeros((2, dof, dof), factor.dtype)])  # L[i + 2, i]

        def backward(carry, row):
            x1, x2 = carry
            inv, l1, l2, y_i = row
            x = inv.T @ (y_i - l1.T @ x1 - l2.T @ x2)
            return (x, x1), x

        return jax.lax.scan(backward, (zero, zero), (inverse, above1, above2, y), reverse=True, unroll=True)[1]

    pieces = {
        "newton_terms": lambda x: levels.motion_newton_terms(x, uppers, params, False),
        "contact_terms": lambda x: levels.motion_newton_terms(x, uppers, params, False, args.contact_rows),
        "exact_blocks": lambda x: levels.motion_newton_terms(x, uppers, params, True),
        "contact_exact_blocks": lambda x: levels.motion_newton_terms(x, uppers, params, True, args.contact_rows),
        "objective": lambda x: levels.motion_objective(x, (), uppers, params),
        "residuals": residuals,
        "points_jacobian": points_jacobian,
    }
    matrix_pieces = {  # on the dense matrix of the Gauss-Newton blocks, computed beforehand
        "dense_assembly": banded_to_dense,
        "cholesky": linalg.cholesky,
        "triangular_solves": lambda f: linalg.solve_triangular(
            f, linalg.solve_triangular(f, jnp.ones((f.shape[0], 1), f.dtype), lower=True), lower=True, transpose=True
        ),
        "band_scan_solves": band_scan_solves,
    }
    timed = {name: jax.jit(jax.vmap(piece)) for name, piece in (pieces | matrix_pieces).items()}
    device = jax.devices()[0]
    rows = []
    rng = np.random.default_rng(args.seed)
    for lanes in args.lanes:
        x = jnp.asarray(rng.uniform(-2.0, 2.0, (lanes, *arrays.pinned.shape)), arrays.q_home.dtype)
        blocks = timed["newton_terms"](x)[1]
        matrix = timed["dense_assembly"](blocks)
        # Damped far more than the motion level's Newton (1e-9), so that every random trajectory's factor is finite.
        matrix = matrix + jnp.eye(matrix.shape[-1], dtype=matrix.dtype) * 1e-3 * jnp.max(jnp.abs(matrix))
        factor = timed["cholesky"](matrix)
        inputs = dict.fromkeys(pieces, x) | {"dense_assembly": blocks, "cholesky": matrix}
        inputs |= {"triangular_solves": factor, "band_scan_solves": factor}
        for name, fn in timed.items():
            jax.block_until_ready(fn(inputs[name]))  # compiles, where the inputs above did not already
            times = []
            for _ in range(args.repeats):
                start = time.perf_counter()
                jax.block_until_ready(fn(inputs[name]))
                times.append(time.perf_counter() - start)
            ms = 1e3 * statistics.median(times)
            row = dict(piece=name, lanes=lanes, ms=ms, us_per_lane=1e3 * ms / lanes)
            rows.append(row)
            print(f"L={lanes:5d} {name:18s} {ms:9.3f} ms  {row['us_per_lane']:9.1f} us/lane", flush=True)
        by_band = timed["band_scan_solves"](factor).reshape(lanes, -1)
        by_triangles = timed["triangular_solves"](factor).reshape(lanes, -1)
        mismatch = float(jnp.max(jnp.abs(by_band - by_triangles)) / jnp.max(jnp.abs(by_triangles)))
        print(f"L={lanes:5d} band_scan_solves against triangular_solves: relative difference {mismatch:.1e}")
    header = dict(
        scene=args.scene,
        steps=n_steps - 1,
        dtype=args.dtype,
        device=device.device_kind,
        platform=device.platform,
        jax=jax.__version__,
        residuals_per_step=int(jax.eval_shape(residuals, x[0]).shape[1]),
        repeats=args.repeats,
        contact_rows=args.contact_rows,
    )
    print(json.dumps(header))
    if args.out:
        Path(args.out).write_text(json.dumps(dict(header, rows=rows), indent=1) + "\n")


if __name__ == "__main__":
    main()
