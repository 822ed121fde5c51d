"""jaxgrasp against the sequential PyRoki pipeline (centre-grasp IK, then trajectory optimization) on random UR5
pick-and-place tasks: success rates, clearances and wall times side by side, from one run.

    .venv/bin/python benchmarks/compare_peers.py --tasks 20 --steps 32   # needs: pip install -e '.[bench]'

Both planners' trajectories are judged by jaxgrasp's own diagnostics (`jaxgrasp.planner.solve.diagnostics`:
the smallest active sphere clearance at every step, the TCP error at the pick and place steps against the
planner's grasp targets): success = IK within 1 mm and 1 degree and no penetration
(`jaxgrasp.planner.result.feasible`). A task has a *blocked centre* when the centre grasp alone puts the
gripper into an obstacle at pick or place; the peer, whose grasp is fixed there, cannot succeed on those.
Writes benchmarks/results/compare_peers.json.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from importlib import metadata
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from jaxgrasp import PlanningProblem, grasp_pose, sphere_centers, tcp_poses  # noqa: E402
from jaxgrasp.bench import random_task  # noqa: E402
from jaxgrasp.bench.suite import MAX_OBSTACLES, PAD_CENTER, pad_obstacles  # noqa: E402
from jaxgrasp.planner.result import feasible  # noqa: E402
from jaxgrasp.planner.solve import diagnostics  # noqa: E402
from jaxgrasp.scene import matrix_from_quat, quat_from_matrix  # noqa: E402

try:
    import pyroki_peer
    from ur5_peer_urdf import check_tcp_fk, load_peer_robot
except ImportError as err:
    print(
        f"compare_peers.py: error: the PyRoki peer needs the bench extra ({err}): pip install -e '.[bench]'",
        file=sys.stderr,
    )
    sys.exit(2)

OUT = Path(__file__).resolve().parent / "results" / "compare_peers.json"


def random_tasks(count: int, seed: int, steps: int) -> list:
    """`jaxgrasp bench`'s seeded random UR5 tasks (one block picked at step 0 and placed at step n, 0-12 obstacle
    spheres, a third with one over the block centre), padded to 12 spheres so that each planner compiles once."""
    return [pad_obstacles(random_task(seed, i, steps), MAX_OBSTACLES) for i in range(count)]


def centre_targets(scene) -> np.ndarray:
    """TCP targets `(2, 7)` (wxyz_xyz) of the centre grasp (x = y = theta = 0) at pick and place."""
    block, task = scene.blocks[0], scene.tasks[0]
    out = []
    for pos, quat in ((block.position, block.quat), (task.place_position, task.place_quat)):
        r, p = grasp_pose(jnp.asarray(matrix_from_quat(quat)), jnp.asarray(pos), jnp.zeros(3))
        out.append(np.concatenate([quat_from_matrix(np.asarray(r)), np.asarray(p)]))
    return np.array(out)


def blocked_centre(problem: PlanningProblem) -> str | None:
    """Where ("pick", "place" or "both") the centre grasp puts a gripper sphere into an obstacle sphere.

    The gripper is rigid in the TCP frame, so no IK is needed: its spheres are placed at the centre-grasp TCP
    targets and checked against the obstacles.
    """
    robot, q = problem.robot, problem.arrays.q_home
    gripper = robot.spheres_of_bodies(robot.arms[0].gripper_bodies)
    r_tcp, p_tcp = (np.asarray(a)[0] for a in tcp_poses(robot, q))
    local = (np.asarray(sphere_centers(robot, q))[gripper] - p_tcp) @ r_tcp
    radius = np.asarray(robot.sphere_radius)[gripper]
    obstacles = problem.scene.obstacle_spheres()
    hits = []
    for where, target in zip(("pick", "place"), centre_targets(problem.scene), strict=True):
        centres = local @ matrix_from_quat(target[:4]).T + target[4:]
        gap = np.linalg.norm(centres[:, None] - obstacles[None, :, :3], axis=-1) - radius[:, None] - obstacles[:, 3]
        if gap.min() < 0:
            hits.append(where)
    return {0: None, 1: hits[0] if hits else None, 2: "both"}[len(hits)]


_diagnostics = jax.jit(diagnostics, static_argnums=0)


def judge(problem: PlanningProblem, x_top, trajectory: np.ndarray) -> dict:
    """jaxgrasp's verdict on a trajectory `(n + 1, dof)` that grasps with `x_top`: the largest TCP errors at the
    keyframes against the grasp targets, the smallest clearance over all steps, and success."""
    layout = problem.layout
    x_pose = np.concatenate([trajectory[k.step, list(layout.arm_joints[k.arm])] for k in layout.keyframes])
    d = _diagnostics(
        problem.levels, problem.arrays, problem.weights, *(jnp.asarray(a) for a in (x_top, x_pose, trajectory))
    )
    ik_mm, ik_deg, clearance = 1e3 * np.asarray(d.ik_position_error), np.degrees(d.ik_angle_error), d.clearance
    return dict(
        success=feasible(ik_mm, ik_deg, float(clearance.min())),
        ik_mm=float(ik_mm.max()),
        ik_deg=float(ik_deg.max()),
        min_clearance_mm=float(1e3 * clearance.min()),
    )


def run_jaxgrasp(scene):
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
    rate = lambda rs: sum(r[key]["success"] for r in rs) / len(rs) if rs else None  # noqa: E731
    return dict(
        success=rate(rows),
        success_blocked=rate([r for r in rows if r["blocked"]]),
        success_open=rate([r for r in rows if not r["blocked"]]),
        median_min_clearance_mm=statistics.median(r[key]["min_clearance_mm"] for r in rows),
        median_time_s=statistics.median(r[key]["time_s"] for r in rows),
        compile_s=compile_s,
    )


def _percent(value) -> str:
    return "-" if value is None else f"{value:.0%}"


def _git(*args: str) -> str:
    return subprocess.run(["git", *args], capture_output=True, text=True, cwd=Path(__file__).parent).stdout.strip()


def _source() -> dict:
    # The shared checkout may hold other engineers' uncommitted edits; the results say so.
    return dict(commit=_git("rev-parse", "HEAD"), modified=_git("status", "--porcelain", "-uno").splitlines())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--steps", type=int, default=32)
    parser.add_argument("--peer-iterations", type=int, default=100, help="LM steps of the PyRoki trajectory solve")
    parser.add_argument(
        "--max-iterations", type=int, default=None, help="jaxgrasp's top-level cap (default: the tasks' own, 50)"
    )
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args()
    if args.tasks < 1 or args.steps < 4 or args.peer_iterations < 1 or (args.max_iterations or 1) < 1:
        parser.error("--tasks, --peer-iterations and --max-iterations must be at least 1, --steps at least 4")

    source = _source()  # at start-up, the state of the checkout the modules were just imported from
    robot, _ = load_peer_robot()
    print(f"PyRoki TCP = jaxgrasp TCP at 8 random configurations (max difference {check_tcp_fk(robot):.1e})")
    scenes = random_tasks(args.tasks, args.seed, args.steps)
    if args.max_iterations is not None:
        scenes = [dataclasses.replace(s, solver={**s.solver, "max_iterations": args.max_iterations}) for s in scenes]
    # First calls compile; compile time = first call minus the same task's timed call below.
    problem0, _, first_jaxgrasp = run_jaxgrasp(scenes[0])
    model = pyroki_peer.peer_model(problem0)
    _, first_peer = run_peer(model, scenes[0], args.peer_iterations)
    print(f"first calls (compile + solve): jaxgrasp {first_jaxgrasp:.1f} s, PyRoki {first_peer:.1f} s")

    rows = []
    for scene in scenes:
        problem, result, t_ours = run_jaxgrasp(scene)
        trajectory, t_peer = run_peer(model, scene, args.peer_iterations)
        ours = judge(problem, result.x_top, result.trajectory)
        # The same functions on the same plan: this judgement must equal the planner's own report.
        assert abs(1e3 * result.min_clearance - ours["min_clearance_mm"]) < 1e-6, (result.min_clearance, ours)
        rows.append(
            dict(
                task=scene.name,
                blocked=blocked_centre(problem),
                obstacles=int(np.sum(scene.obstacle_spheres()[:, 2] != PAD_CENTER[2])),
                jaxgrasp=dict(**ours, time_s=t_ours, status=result.status, grasp=result.grasps[0]),
                pyroki=dict(**judge(problem, np.zeros(problem.layout.num_top), trajectory), time_s=t_peer),
            )
        )
        print(
            f"{scene.name} ({rows[-1]['blocked'] or 'open':5s}, {rows[-1]['obstacles']:2d} obstacles): "
            + "  ".join(
                f"{name} {'ok  ' if r['success'] else 'FAIL'} IK {r['ik_mm']:6.2f} mm {r['ik_deg']:5.2f} deg "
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
            f"| {name} | {_percent(s['success'])} | {_percent(s['success_blocked'])} | {_percent(s['success_open'])} "
            f"| {s['median_min_clearance_mm']:.1f} | {s['median_time_s']:.2f} | {s['compile_s']:.1f} |"
        )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    report = dict(
        command=" ".join(sys.argv),
        args=dict(
            tasks=args.tasks,
            seed=args.seed,
            steps=args.steps,
            peer_iterations=args.peer_iterations,
            max_iterations=args.max_iterations,
        ),
        machine=dict(platform=platform.platform(), cpus=os.cpu_count(), load_average=os.getloadavg()),
        versions={p: metadata.version(p) for p in ("jax", "jaxlib", "almond-pyroki", "almond-jaxls")},
        source=source,
        summary=results,
        per_task=rows,
    )
    args.out.write_text(json.dumps(report, indent=1, default=float))
    print(f"\nwrote {args.out}")


if __name__ == "__main__":
    main()
