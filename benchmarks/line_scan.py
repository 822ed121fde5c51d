"""The top-level objective along its steepest descent, at a plan's iterate: smooth, or jumping?

Plans a bundled scene for `--iterations` top-level iterations, then evaluates the reduced objective
F(x + t d), d = -g / |g|, on a grid of t, with the lower levels re-solved two ways: warm-started from the plan's
own lower solutions (what the solver's line search does; `top_objective(x, warm=plan)`) and cold, from the
initial guess (`top_objective(x)`). Also checks dF/dt at t = 0 against central differences. float64.

    .venv/bin/python benchmarks/line_scan.py --scene yumi_flip --steps 12 --iterations 12
"""

from __future__ import annotations

import argparse
import time

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from jaxgrasp import PlanningProblem  # noqa: E402
from jaxgrasp.bench import load_suite  # noqa: E402
from jaxgrasp.planner.plan import scene_options  # noqa: E402
from jaxgrasp.scene import with_steps  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default="yumi_flip", help="bundled scene name or .toml path")
    parser.add_argument("--steps", type=int, default=12)
    parser.add_argument("--iterations", type=int, default=12, help="top-level iterations before the scan")
    parser.add_argument("--t-max", type=float, default=2e-3, help="the grid runs from 0 to this, in 20 steps")
    args = parser.parse_args()
    (scene,) = load_suite([args.scene], 0, None)
    scene = with_steps(scene, args.steps)
    problem = PlanningProblem(scene, scene_options(scene).replace(max_iterations=args.iterations))
    t0 = time.perf_counter()
    plan = problem.solve()
    print(
        f"plan: {plan.status} after {plan.iterations} iterations, objective {plan.objective:.6g} "
        f"({time.perf_counter() - t0:.0f} s)",
        flush=True,
    )

    x = jnp.asarray(plan.x_top)

    def reduced(x_top):  # warm: from the plan's own lower solutions
        return float(problem.top_objective(x_top, warm=plan))

    f_warm, f_cold = reduced(x), float(problem.top_objective(x))
    g = np.asarray(problem.top_gradient(x, warm=plan))
    slope = -float(np.linalg.norm(g))
    d = jnp.asarray(g / slope)
    print(f"F at the iterate: warm {f_warm:.6g}, cold {f_cold:.6g}; |g| {-slope:.6g}", flush=True)
    for h in (1e-5, 1e-6):
        fd = (reduced(x + h * d) - reduced(x - h * d)) / (2 * h)
        print(f"dF/dt: analytic {slope:.7g}, central difference (h = {h:g}) {fd:.7g}", flush=True)
    print("t, warm F(t) - F(0), cold F(t) - F_cold(0), linear model", flush=True)
    for t in np.linspace(0.0, args.t_max, 21):
        warm_t = reduced(x + t * d) - f_warm
        cold_t = float(problem.top_objective(x + t * d)) - f_cold
        print(f"{t:.2e}  {warm_t:+.6e}  {cold_t:+.6e}  {t * slope:+.6e}", flush=True)


if __name__ == "__main__":
    main()
