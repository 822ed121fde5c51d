"""What one motion-level Newton round costs, piece by piece, for L lanes (trajectories) at once.

The flat batch loop spends most of its iterations in motion rounds: for every lane that needs one, the gradient and
Gauss-Newton blocks (jacfwd through each step's limit and collision residuals), the dense matrix, its Cholesky
factor, two triangular solves and the line search's objectives. Each piece is jitted on its own, vmapped over L
random trajectories of the scene (joint values uniform in [-2, 2] rad: many pairs inside the margin), and timed
`--repeats` times (the median is reported). For scale: the step residuals alone (one pass through the pairs) and the
Jacobians of the moving points (sphere centres, TCPs) that any Jacobian of the pairs starts from.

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
    steps = jnp.arange(arrays.pinned.shape[0])
    size = arrays.pinned.size

    def residuals(x):
        q = terms.trajectory(arrays, x, x_pose)
        return jax.vmap(lambda q_i, s: levels.motion_step_residuals(q_i, s, uppers[1], params))(q, steps)

    def points_jacobian(x):
        q = terms.trajectory(arrays, x, x_pose)
        return jax.vmap(jax.jacfwd(lambda q_i: tcp_and_spheres(problem.robot, q_i)))(q)

    def dense(x):
        return banded_to_dense(levels.motion_newton_terms(x, uppers, params, False)[1])

    pieces = {
        "newton_terms": lambda x: levels.motion_newton_terms(x, uppers, params, False),
        "exact_blocks": lambda x: levels.motion_newton_terms(x, uppers, params, True),
        "objective": lambda x: levels.motion_objective(x, (), uppers, params),
        "residuals": residuals,
        "points_jacobian": points_jacobian,
    }
    matrix_pieces = {  # on the dense matrix of the Gauss-Newton blocks, computed beforehand
        "dense_assembly": lambda b: banded_to_dense(b),
        "cholesky": lambda m: linalg.cholesky(m),
        "triangular_solves": lambda f: linalg.solve_triangular(
            f, linalg.solve_triangular(f, jnp.ones((size, 1), f.dtype), lower=True), lower=True, transpose=True
        ),
    }
    device = jax.devices()[0]
    rows = []
    rng = np.random.default_rng(args.seed)
    for lanes in args.lanes:
        x = jnp.asarray(rng.uniform(-2.0, 2.0, (lanes, *arrays.pinned.shape)), arrays.q_home.dtype)
        blocks = jax.jit(jax.vmap(lambda v: levels.motion_newton_terms(v, uppers, params, False)[1]))(x)
        matrix = jax.jit(jax.vmap(dense))(x)
        # Damped as the motion level's Newton does, so that every factor is finite.
        matrix = matrix + jnp.eye(size, dtype=matrix.dtype) * 1e-3 * jnp.max(jnp.abs(matrix))
        factor = jax.jit(jax.vmap(linalg.cholesky))(matrix)
        inputs = dict.fromkeys(pieces, x) | {"dense_assembly": blocks, "cholesky": matrix, "triangular_solves": factor}
        for name, piece in (pieces | matrix_pieces).items():
            fn = jax.jit(jax.vmap(piece))
            start = time.perf_counter()
            jax.block_until_ready(fn(inputs[name]))
            compile_s = time.perf_counter() - start
            times = []
            for _ in range(args.repeats):
                start = time.perf_counter()
                jax.block_until_ready(fn(inputs[name]))
                times.append(time.perf_counter() - start)
            ms = 1e3 * statistics.median(times)
            row = dict(piece=name, lanes=lanes, ms=ms, us_per_lane=1e3 * ms / lanes, compile_s=compile_s)
            rows.append(row)
            print(f"L={lanes:5d} {name:18s} {ms:9.3f} ms  {row['us_per_lane']:9.1f} us/lane", flush=True)
    header = dict(
        scene=args.scene,
        steps=int(arrays.pinned.shape[0] - 1),
        dtype=args.dtype,
        device=device.device_kind,
        platform=device.platform,
        jax=jax.__version__,
        residuals_per_step=int(jax.eval_shape(residuals, x[0]).shape[1]),
        repeats=args.repeats,
    )
    print(json.dumps(header))
    if args.out:
        Path(args.out).write_text(json.dumps(dict(header, rows=rows), indent=1) + "\n")


if __name__ == "__main__":
    main()
