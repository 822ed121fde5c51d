"""Files of a plan: plan.json, convergence and joint plots, and rendered key moments."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..planner import PlanningProblem, PlanResult, block_trajectories
from ..robots import robot_xml_path
from ..scene import Scene, quat_from_matrix
from .plots import plot_convergence, plot_joints


def write_plan_outputs(
    result: PlanResult, scene: Scene, out: Path, render: bool = True, problem: PlanningProblem | None = None
) -> list[Path]:
    """Write plan.json, then the pictures of `write_plan_pictures`."""
    out = Path(out)
    result.save_json(out / "plan.json")
    return [out / "plan.json", *write_plan_pictures(result, scene, out, render, problem)]


def write_plan_pictures(
    result: PlanResult, scene: Scene, out: Path, render: bool = True, problem: PlanningProblem | None = None
) -> list[Path]:
    """Write convergence.png, joints.png and (with `render`) plan.gif and keyframes.png."""
    out = Path(out)
    paths = [out / "convergence.png", out / "joints.png"]
    plot_convergence(
        np.asarray(result.history["objective"]),
        np.asarray(result.history["grad_norm"]),
        paths[0],
        title=f"{scene.name}: top-level objective",
    )
    plot_joints(
        result.trajectory, result.joint_names, paths[1], keyframe_steps=sorted({k["step"] for k in result.keyframes})
    )
    if render:
        paths += render_plan(result, scene, out, problem)
    return paths


def render_plan(result: PlanResult, scene: Scene, out: Path, problem: PlanningProblem | None = None) -> list[Path]:
    """Render the plan with MuJoCo's offscreen renderer: an animated GIF and a strip of key moments."""
    from .render import BlockTrack, render_frames, save_gif, save_keyframe_strip

    problem = problem or PlanningProblem(scene)
    rots, poss = block_trajectories(problem, result)
    robot = problem.robot
    qpos = np.asarray(robot.qpos_from_q(result.trajectory))
    tracks = [
        BlockTrack(size=block.size, positions=poss[:, b], quats=quat_from_matrix(rots[:, b]))
        for b, block in enumerate(scene.blocks)
    ]
    frames = render_frames(
        robot_xml_path(scene.robot),
        qpos,
        blocks=tracks,
        spheres=scene.obstacle_spheres(),
        table_height=scene.table.height if scene.table else None,
        width=480,
        height=360,
    )
    key_steps = sorted({0, *(k["step"] for k in result.keyframes), len(qpos) - 1})
    gif, strip = out / "plan.gif", out / "keyframes.png"
    save_gif(frames, gif, fps=8)
    save_keyframe_strip(frames, strip, key_steps[:6] if len(key_steps) > 6 else key_steps)
    return [gif, strip]
