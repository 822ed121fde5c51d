"""Do runs of a sharded program overlap across CPU devices? (Why `solve_starts` maps each shard inside one run.)

Two CPU devices, a `shard_map` of a while-loop whose trip count is each device's input. Two runs with the long
and short loops swapped take as long as two long loops if each run waits for its slowest device, and about one
long plus one short loop if each device goes on to its next run on its own.

    .venv/bin/python benchmarks/sharded_runs_lockstep.py
"""

import time

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding
from jax.sharding import PartitionSpec as P

LONG, SHORT = 400, 40


def main() -> None:
    jax.config.update("jax_num_cpu_devices", 2)
    mesh = Mesh(np.array(jax.devices("cpu")), ("starts",))
    along = NamedSharding(mesh, P("starts"))

    def loop(trips):
        def body(carry):
            i, x = carry
            return i + 1, jnp.sin(x) @ jnp.cos(x) / 300.0

        return jax.lax.while_loop(lambda c: c[0] < trips[0], body, (0, jnp.ones((300, 300))))[1].sum(keepdims=True)

    run = jax.jit(jax.shard_map(loop, mesh=mesh, in_specs=P("starts"), out_specs=P("starts")))
    for runs in ([[LONG, SHORT], [SHORT, LONG]], [[LONG, LONG]], [[LONG, SHORT]]):
        inputs = [jax.device_put(np.array(r, np.int32), along) for r in runs]
        jax.block_until_ready(run(inputs[0]))  # compiled
        t0 = time.perf_counter()
        jax.block_until_ready([run(x) for x in inputs])
        print(f"trip counts per run {runs}: {time.perf_counter() - t0:.3f} s")


if __name__ == "__main__":
    main()
