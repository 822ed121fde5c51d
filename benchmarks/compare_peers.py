"""jaxgrasp against the sequential PyRoki pipeline (centre-grasp IK, then trajectory optimization) on random UR5
pick-and-place tasks: success rates, clearances and wall times side by side, from one run.

    .venv/bin/python benchmarks/compare_peers.py --tasks 16 --steps 32   # needs: pip install -e '.[bench]'

Both planners' trajectories are judged by jaxgrasp's own diagnostics (`terms.min_clearance` at every step,
TCP error at the pick and place steps against each planner's grasp targets): success = IK within 1 mm and
1 degree and no penetration (`jaxgrasp.planner.result.feasible`). Half of the tasks have a sphere just above
the block's centre at pick or place (as `blocked_center_scene` in tests/test_planner.py), which the peer's
fixed centre grasp cannot avoid. Writes benchmarks/results/compare_peers.json.
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import platform
import statistics
import sys
import time
from importlib import metadata
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from jaxgrasp import PlanningProblem, grasp_pose  # noqa: E402
from jaxgrasp.objectives import rotation_angle  # noqa: E402
from jaxgrasp.planner import terms  # noqa: E402
from jaxgrasp.planner.result import feasible  # noqa: E402
from jaxgrasp.robots.kinematics import tcp_and_spheres  # noqa: E402
from jaxgrasp.scene import matrix_from_quat, quat_from_matrix, scene_from_dict  # noqa: E402

try:
    import pyroki_peer
    from ur5_peer_urdf import check_tcp_fk, load_peer_robot
except ImportError as err:
    sys.exit(f"compare_peers.py: error: the PyRoki peer needs the bench extra ({err}): pip install -e '.[bench]'")

OUT = Path(__file__).resolve().parent / "results" / "compare_peers.json"
UP = [np.pi / 2, 0.0, 0.0]  # block +y up: the centre grasp approaches top-down
BLOCK_SIZE = [0.118, 0.023, 0.016]
MAX_OBSTACLES = 12
# Unused obstacle slots hold small spheres 10 m below the table, so that every task has the same array shapes
# and each planner compiles once; nothing comes near them.
PARKED = (0.0, 0.0, -10.0, 0.01)


def _obstacles(rng: np.random.Generator, count: int, clear_of: list[np.ndarray]) -> list[tuple]:
    """`count` spheres in the workspace, off the robot base and off the columns above the block poses."""
    out = []
    while len(out) < count:
        r = rng.uniform(0.03, 0.08)
        c = np.array([rng.uniform(-0.1, 0.8), rng.uniform(-0.7, 0.7), rng.uniform(r, 0.7)])
        if np.hypot(c[0], c[1]) - r < 0.2:
            continue
        if any(np.hypot(*(c[:2] - p[:2])) - r < 0.12 for p in clear_of):
            continue
        out.append((*c, r))
    return out


def random_tasks(count: int, seed: int, steps: int) -> list[dict]:
    """Seeded random one-block UR5 tasks: pick at step 0, place at step n, 0-12 obstacle spheres; every other
    task has a sphere just above the block's centre at its pick or place pose."""
    rng = np.random.default_rng(seed)
    tasks = []
    for i in range(count):
        pick = np.array([rng.uniform(0.35, 0.6), rng.uniform(-0.45, -0.15), 0.0115])
        place = np.array([rng.uniform(0.35, 0.6), rng.uniform(0.15, 0.45), 0.0115])
        yaws = rng.uniform(-np.pi / 2, np.pi / 2, size=2)
        spheres = _obstacles(rng, int(rng.integers(0, MAX_OBSTACLES + 1)), [pick, place])
        blocked = ("pick", "place")[int(rng.integers(2))] if i % 2 else None
        if blocked:
            centre = pick if blocked == "pick" else place
            spheres.append((centre[0], centre[1], 0.075, 0.035))
        padded = spheres + [PARKED] * (MAX_OBSTACLES + 1 - len(spheres))
        scene = scene_from_dict(
            dict(
                name=f"task{i}",
                robot="ur5",
                steps=steps,
                table=dict(height=0.0),
                blocks=[dict(name="b", size=BLOCK_SIZE, position=pick.tolist(), rpy=[UP[0], 0.0, yaws[0]])],
                obstacles=[dict(type="sphere", center=list(s[:3]), radius=s[3]) for s in padded],
                tasks=[
                    dict(
                        arm="arm",
                        block="b",
                        pick_step=0,
                        place_step=steps,
                        place_position=place.tolist(),
                        place_rpy=[UP[0], 0.0, yaws[1]],
                    )
                ],
            )
        )
        tasks.append(dict(scene=scene, blocked=blocked, obstacles=len(spheres)))
    return tasks


@functools.partial(jax.jit, static_argnums=0)
def _diagnostics(levels, arrays, x_top, q):
    """TCP position (m) and angle (rad) errors at the keyframes against the grasp targets of `x_top`, and the
    smallest active clearance (m) at every step of the trajectory `q` `(n + 1, dof)`."""
    layout = levels.layout
    steps = np.array([k.step for k in layout.keyframes])
    arms = np.array([k.arm for k in layout.keyframes])
    r_t, p_t = terms.keyframe_targets(layout, arrays, x_top)
    r_tcp, p_tcp, _ = jax.vmap(lambda qk: tcp_and_spheres(levels.robot, qk))(q[steps])
    idx = np.arange(len(steps))
    grasps, h_rot, h_pos = terms.split_top(layout, arrays, x_top)
    clearance = jax.vmap(lambda qi, s: terms.min_clearance(levels.robot, arrays, qi, s, grasps, h_rot, h_pos))(
        q, jnp.arange(q.shape[0])
    )
    return jnp.linalg.norm(p_tcp[idx, arms] - p_t, axis=-1), rotation_angle(r_tcp[idx, arms], r_t), clearance


def judge(problem: PlanningProblem, x_top, trajectory) -> dict:
    pos, ang, clearance = (
        np.asarray(a) for a in _diagnostics(problem.levels, problem.arrays, jnp.asarray(x_top), jnp.asarray(trajectory))
    )
    ik_mm, ik_deg = 1e3 * pos, np.degrees(ang)
    return dict(
        success=feasible(ik_mm, ik_deg, clearance.min()),
        ik_mm=float(ik_mm.max()),
        ik_deg=float(ik_deg.max()),
        min_clearance_mm=float(1e3 * clearance.min()),
    )


def centre_targets(scene) -> np.ndarray:
    """TCP targets `(2, 7)` (wxyz_xyz) of the centre grasp (x = y = theta = 0) at pick and place."""
    block, task = scene.blocks[0], scene.tasks[0]
    out = []
    for pos, quat in ((block.position, block.quat), (task.place_position, task.place_quat)):
        r, p = grasp_pose(jnp.asarray(matrix_from_quat(quat)), jnp.asarray(pos), jnp.zeros(3))
        out.append(np.concatenate([quat_from_matrix(np.asarray(r)), np.asarray(p)]))
    return np.array(out)


def run_jaxgrasp(scene) -> tuple[PlanningProblem, object, float]:
    t0 = time.perf_counter()
    problem = PlanningProblem(scene)
    result = problem.solve()
    return problem, result, time.perf_counter() - t0


def run_peer(model, scene, max_iterations: int) -> tuple[np.ndarray, float]:
    t0 = time.perf_counter()
    table = scene.table.height if scene.table else -np.inf
    trajectory = pyroki_peer.plan(model, centre_targets(scene), scene.obstacle_spheres(), table, max_iterations)
    return trajectory, time.perf_counter() - t0


def summary(rows: list[dict], key: str, compile_s: float) -> dict:
    blocked = [r for r in rows if r["blocked"]]
    open_ = [r for r in rows if not r["blocked"]]
    rate = lambda rs: sum(r[key]["success"] for r in rs) / max(len(rs), 1)  # noqa: E731
    return dict(
        success=rate(rows),
        success_blocked=rate(blocked),
        success_open=rate(open_),
        median_min_clearance_mm=statistics.median(r[key]["min_clearance_mm"] for r in rows),
        median_time_s=statistics.median(r[key]["time_s"] for r in rows),
        compile_s=compile_s,
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", type=int, default=16)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--steps", type=int, default=32)
    parser.add_argument(
        "--peer-iterations", type=int, default=100, help="Levenberg-Marquardt steps of the PyRoki trajectory solve"
    )
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args()
    if args.tasks < 1 or args.steps < 4 or args.peer_iterations < 1:
        parser.error("--tasks and --peer-iterations must be at least 1, --steps at least 4")

    robot, _ = load_peer_robot()
    print(f"PyRoki TCP = jaxgrasp TCP at 8 random configurations (max difference {check_tcp_fk(robot):.1e})")
    tasks = random_tasks(args.tasks, args.seed, args.steps)
    # First calls compile; compile time = first call minus the same task's timed call below.
    t0 = time.perf_counter()
    problem0, _, _ = run_jaxgrasp(tasks[0]["scene"])
    first_jaxgrasp = time.perf_counter() - t0
    model = pyroki_peer.peer_model(problem0)
    _, first_peer = run_peer(model, tasks[0]["scene"], args.peer_iterations)
    print(f"first calls (compile + solve): jaxgrasp {first_jaxgrasp:.1f} s, PyRoki {first_peer:.1f} s")

    rows = []
    for i, task in enumerate(tasks):
        problem, result, t_ours = run_jaxgrasp(task["scene"])
        trajectory, t_peer = run_peer(model, task["scene"], args.peer_iterations)
        ours = judge(problem, result.x_top, result.trajectory)
        # The planner's own report and this judgement must agree: the same functions on the same plan.
        assert np.allclose(1e3 * result.min_clearance, ours["min_clearance_mm"], atol=1e-6), (
            result.min_clearance,
            ours,
        )
        peer = judge(problem, jnp.zeros(problem.layout.num_top), trajectory)
        rows.append(
            dict(
                task=i,
                blocked=task["blocked"],
                obstacles=task["obstacles"],
                jaxgrasp=dict(**ours, time_s=t_ours, status=result.status, grasp=result.grasps[0]),
                pyroki=dict(**peer, time_s=t_peer),
            )
        )
        print(
            f"task {i:2d} ({task['blocked'] or 'open':5s}, {task['obstacles']:2d} obstacles): "
            + "  ".join(
                f"{name} {'ok ' if r['success'] else 'FAIL'} IK {r['ik_mm']:6.2f} mm {r['ik_deg']:5.2f} deg "
                f"clearance {r['min_clearance_mm']:6.1f} mm {r['time_s']:5.2f} s"
                for name, r in (("jaxgrasp", rows[-1]["jaxgrasp"]), ("pyroki", rows[-1]["pyroki"]))
            ),
            flush=True,
        )
    results = dict(
        jaxgrasp=summary(rows, "jaxgrasp", first_jaxgrasp - rows[0]["jaxgrasp"]["time_s"]),
        pyroki=summary(rows, "pyroki", first_peer - rows[0]["pyroki"]["time_s"]),
    )
    n_blocked = sum(bool(r["blocked"]) for r in rows)
    print(
        f"\n{len(rows)} tasks ({n_blocked} with a blocked centre), n = {args.steps}, seed {args.seed}\n\n"
        "| planner | success | success, blocked centre | success, open | median min clearance (mm) | "
        "median wall time per task (s) | compile (s) |\n|---|---:|---:|---:|---:|---:|---:|"
    )
    for name, s in results.items():
        print(
            f"| {name} | {s['success']:.0%} | {s['success_blocked']:.0%} | {s['success_open']:.0%} | "
            f"{s['median_min_clearance_mm']:.1f} | {s['median_time_s']:.2f} | {s['compile_s']:.1f} |"
        )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(
        json.dumps(
            dict(
                command=" ".join(sys.argv),
                tasks=args.tasks,
                seed=args.seed,
                steps=args.steps,
                peer_iterations=args.peer_iterations,
                machine=dict(platform=platform.platform(), processor=platform.processor(), cpus=os.cpu_count()),
                versions={p: metadata.version(p) for p in ("jax", "jaxlib", "almond-pyroki", "almond-jaxls")},
                summary=results,
                per_task=rows,
            ),
            indent=1,
            default=float,
        )
    )
    print(f"\nwrote {args.out}")


if __name__ == "__main__":
    main()
