"""Time the lean kinematics (`tcp_and_spheres`) against `mjx.kinematics`, on CPU, in float64.

For each robot (ur5, yumi) and each path, a jitted function is compiled and warmed up, then called
`--repeats` times with `block_until_ready`; the median wall time per call is reported, and per
configuration for the batched rows. Both paths return the same things: TCP frames of every arm and
the centres of the collision spheres. Prints a Markdown table.

    .venv/bin/python benchmarks/bench_kinematics.py [--repeats 50] [--batch 1024]
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

os.environ.setdefault("JAX_PLATFORMS", "cpu")

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)  # a script, not the library: it may set global config

import jax.numpy as jnp  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from mujoco import mjx  # noqa: E402

from jaxgrasp.robots import load_robot, tcp_and_spheres  # noqa: E402
from jaxgrasp.robots.robot import SPHERE_GROUP  # noqa: E402


def _time(fn, arg, repeats: int) -> tuple[float, float]:
    """(compile + first call in s, median of `repeats` timed calls in us after one more warm-up)."""
    start = time.perf_counter()
    jax.block_until_ready(fn(arg))
    first = time.perf_counter() - start
    jax.block_until_ready(fn(arg))
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        jax.block_until_ready(fn(arg))
        times.append(time.perf_counter() - start)
    return first, 1e6 * statistics.median(times)


def _paths(robot):
    """`{label: (function of q or of a batch of q, batched)}` for one robot."""
    m = robot.mjx_model
    tcp_sites = jnp.asarray([arm.tcp_site for arm in robot.arms])
    spheres = jnp.asarray(
        np.flatnonzero(
            (np.asarray(m.geom_type) == int(mujoco.mjtGeom.mjGEOM_SPHERE)) & (np.asarray(m.geom_group) == SPHERE_GROUP)
        )
    )

    def lean(q):
        return tcp_and_spheres(robot, q)

    def reference(q):  # the general MJX path, reduced to the same outputs
        d = mjx.make_data(m).replace(qpos=robot.qpos_from_q(q))
        d = mjx.kinematics(m, d)
        return d.site_xmat[tcp_sites], d.site_xpos[tcp_sites], d.geom_xpos[spheres]

    return {
        "tcp_and_spheres": (jax.jit(lean), False),
        "tcp_and_spheres, vmap": (jax.jit(jax.vmap(lean)), True),
        "jacfwd(tcp_and_spheres)": (jax.jit(jax.jacfwd(lean)), False),
        "mjx.kinematics": (jax.jit(reference), False),
        "mjx.kinematics, vmap": (jax.jit(jax.vmap(reference)), True),
    }


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=50, help="timed calls per row (default 50)")
    parser.add_argument("--batch", type=int, default=1024, help="vmapped batch size (default 1024)")
    args = parser.parse_args(argv)
    rng = np.random.default_rng(0)
    print(
        f"jax {jax.__version__}, mujoco {mujoco.__version__}, device {jax.devices()[0]}, "
        f"{os.cpu_count()} CPU cores, {platform.processor() or platform.machine()}; float64; "
        f"median of {args.repeats} calls after warm-up\n"
    )
    print("| robot | path | batch | compile + 1st call (s) | us / call | us / configuration |")
    print("|---|---|---:|---:|---:|---:|")
    for name in ("ur5", "yumi"):
        robot = load_robot(name)
        lo, hi = np.asarray(robot.q_min), np.asarray(robot.q_max)
        for label, (fn, batched) in _paths(robot).items():
            size = args.batch if batched else 1
            q = lo + (hi - lo) * rng.random((size, robot.dof))
            q = jnp.asarray(q if batched else q[0])
            first, per_call = _time(fn, q, args.repeats)
            print(
                f"| {name} | {label} | {size} | {first:.2f} | {per_call:,.1f} | {per_call / size:,.2f} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
