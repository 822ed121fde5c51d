"""The `jaxgrasp` command line, in process (`main(argv)`) and once as the installed console script.

`plan` is not run here (slow; tested with the planner), nor a successful `render` (it needs a plan).
"""

import json
import subprocess
import sys
from pathlib import Path

import pytest

import jaxgrasp.robots  # noqa: F401  (imported first: MuJoCo's import-time notes stay out of capsys)
from jaxgrasp.cli import main

SCENES = sorted((Path(__file__).resolve().parent.parent / "assets" / "scenes").glob("*.toml"))
UR5_JOINTS = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)
SCENE = """\
name = "tiny"
robot = "ur5"
steps = {steps}

[[blocks]]
name = "b1"
size = [0.118, 0.023, 0.016]
position = [0.45, -0.25, 0.0115]

[[tasks]]
arm = "arm"
block = "b1"
pick_step = 0
place_step = 8
place_position = [0.45, 0.25, 0.0115]
{solver}
"""


def _error_line(capsys) -> str:
    """The single stderr line of a failed command (and no stdout, no traceback)."""
    out, err = capsys.readouterr()
    assert out == ""
    assert "Traceback" not in err
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("jaxgrasp: error: ")
    return lines[0]


def test_info_ur5(capsys):
    assert main(["info", "ur5"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("robot ur5: 1 arm(s), 6 planning joints")
    assert "arm 'arm': 6 joints" in out
    joint_lines = [line.split()[0] for line in out.splitlines() if line.endswith(" rad")]
    assert tuple(joint_lines) == UR5_JOINTS
    assert "[-6.283, +6.283] rad" in out  # the shoulder pan range of the MJCF


def test_info_yumi_two_arms_of_seven_joints(capsys):
    assert main(["info", "yumi"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("robot yumi: 2 arm(s), 14 planning joints")
    assert "arm 'right': 7 joints" in out and "arm 'left': 7 joints" in out
    joint_lines = [line.split()[0] for line in out.splitlines() if line.endswith(" rad")]
    order = (1, 2, 7, 3, 4, 5, 6)
    assert joint_lines == [f"yumi_joint_{i}_{s}" for s in "rl" for i in order]


@pytest.mark.parametrize("scene", SCENES, ids=lambda p: p.stem)
def test_check_bundled_scenes(capsys, scene):
    assert main(["check", str(scene)]) == 0
    out, err = capsys.readouterr()
    assert out.startswith(f"scene {scene.stem!r}: robot ")
    assert out.splitlines()[-1] == "ok" and err == ""


def test_bundled_scenes_found():
    assert len(SCENES) == 6


def test_info_unknown_robot(capsys):
    assert main(["info", "panda"]) == 2
    line = _error_line(capsys)
    assert "unknown robot 'panda'" in line and "ur5" in line and "yumi" in line


def test_check_missing_scene(capsys, tmp_path):
    path = tmp_path / "absent.toml"
    assert main(["check", str(path)]) == 2
    assert "absent.toml: no such scene file" in _error_line(capsys)


def test_check_valid_scene_written_here(capsys, tmp_path):
    """The scene template below is valid, so the failures that follow come from one bad field."""
    path = tmp_path / "tiny.toml"
    path.write_text(SCENE.format(steps=8, solver=""))
    assert main(["check", str(path)]) == 0
    assert capsys.readouterr().out.splitlines()[-1] == "ok"


def test_check_bad_field(capsys, tmp_path):
    path = tmp_path / "tiny.toml"
    path.write_text(SCENE.format(steps='"eight"', solver=""))
    assert main(["check", str(path)]) == 2
    line = _error_line(capsys)
    assert 'tiny.toml: steps = "eight": expected an integer' in line


def test_check_unknown_solver_option_suggests_the_name(capsys, tmp_path):
    path = tmp_path / "tiny.toml"
    path.write_text(SCENE.format(steps=8, solver="[solver]\nmax_iteration = 3\n"))
    assert main(["check", str(path)]) == 2
    line = _error_line(capsys)
    assert "max_iteration" in line and "did you mean 'max_iterations'?" in line


def test_console_script_error_has_no_traceback():
    script = Path(sys.executable).parent / "jaxgrasp"
    proc = subprocess.run([str(script), "info", "nothing"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert proc.stderr.splitlines()[-1].startswith("jaxgrasp: error: unknown robot 'nothing'")
    # stdout is not checked: mujoco.mjx prints "Failed to import warp" there when warp is absent


@pytest.mark.parametrize(
    "solver, message",
    [
        ("line_search_trials = 0", "solver.line_search_trials = 0: expected an integer >= 1"),
        ('motion_solver = "sparse"', 'solver.motion_solver = \'sparse\': expected "banded" or "dense"'),
        ("batch_loop = 1", 'solver.batch_loop = 1: expected "flat" or "nested"'),
        ("system_quorum = 2", "solver.system_quorum = 2: expected a number from 0 to 1"),
        ("max_pose_step = 0", "solver.max_pose_step = 0: expected a positive number (rad)"),
        ("max_grasp_step = -0.1", "solver.max_grasp_step = -0.1: expected a positive number (m)"),
    ],
)
def test_check_rejects_bad_solver_settings(capsys, tmp_path, solver, message):
    path = tmp_path / "tiny.toml"
    path.write_text(SCENE.format(steps=8, solver=f"[solver]\n{solver}\n"))
    assert main(["check", str(path)]) == 2
    assert message in _error_line(capsys)


@pytest.mark.parametrize("limit, warned", [(65530, True), (262144, False)])
def test_exact_hessian_warns_of_a_low_memory_map_limit(capsys, tmp_path, limit, warned):
    import jax

    from jaxgrasp.cli import _warn_memory_maps

    setting = tmp_path / "max_map_count"
    setting.write_text(f"{limit}\n")
    _warn_memory_maps(jax, setting=str(setting))
    err = capsys.readouterr().err
    assert (f"vm.max_map_count is {limit}" in err) == warned
    assert ("sudo sysctl vm.max_map_count=262144" in err) == warned


def _saved_plan(tmp_path, **fields) -> Path:
    """A plan.json with every field of PlanResult (the values of a 1-grasp UR5 plan at n = 8), `fields` replaced."""
    plan = dict(
        scene="tiny",
        robot="ur5",
        status="converged",
        solver_status="converged",
        grasps=[dict(task=0, block="b1", arm="arm", x=0.0, y=0.0, theta=0.0, inside=True)],
        handovers=[],
        keyframes=[dict(arm="arm", step=0, kind="pick", task=0, q=[0.0] * 6)],
        joint_names=list(UR5_JOINTS),
        arm_joints=dict(arm=list(range(6))),
        trajectory=[[0.0] * 6] * 9,
        objective=1.0,
        iterations=0,
        history=dict(objective=[1.0], grad_norm=[1.0], step_size=[1.0], inner_iterations=[1]),
        costs={},
        ik_position_error_mm=[0.0, 0.0],
        ik_angle_error_deg=[0.0, 0.0],
        clearance=[0.01] * 9,
        solve_time_s=0.0,
        compile_time_s=0.0,
        starts=dict(objectives=[1.0], statuses=["converged"], best=0),
        x_top=[0.0] * 3,
        x_pose=[0.0] * 12,
    )
    plan.update(fields)
    path = tmp_path / "plan.json"
    path.write_text(json.dumps(plan))
    return path


@pytest.mark.parametrize(
    "plan, message",
    [
        ("not json", "not JSON"),
        (dict(scene="tiny"), "no field 'robot'"),
        (dict(trajectory=[[0.0, "a"]]), "field 'trajectory' is not a numeric array"),
        (dict(keyframes=[dict(arm="arm")]), "malformed history, keyframes, handovers or starts (KeyError: 'q')"),
        (dict(scene="other"), "is a plan of scene 'other' (ur5), but"),
        (dict(trajectory=[[0.0] * 5] * 9), "trajectory has shape (9, 5), the scene needs (9, 6)"),
        (dict(trajectory=[[None] * 6] * 9), "non-finite"),
    ],
)
def test_render_rejects_a_plan_that_is_not_one_of_the_scene(capsys, tmp_path, plan, message):
    scene = tmp_path / "tiny.toml"
    scene.write_text(SCENE.format(steps=8, solver=""))
    if plan == "not json":
        path = tmp_path / "plan.json"
        path.write_text("{")
    elif plan == dict(scene="tiny"):
        path = tmp_path / "plan.json"
        path.write_text(json.dumps(plan))
    else:
        path = _saved_plan(tmp_path, **plan)
    out = tmp_path / "pictures"
    assert main(["render", str(scene), str(path), "--out", str(out)]) == 2
    assert message in _error_line(capsys)
    assert not out.exists()  # nothing written half-way


def test_exact_hessian_plans_skip_the_persistent_cache_on_a_cpu(capsys, tmp_path, monkeypatch):
    import jax

    from jaxgrasp.cli import _compilation_cache

    monkeypatch.setenv("JAXGRASP_CACHE_DIR", str(tmp_path / "cache"))
    before = jax.config.jax_compilation_cache_dir
    _compilation_cache(jax, exact_hessian=True)  # XLA:CPU segfaults loading such a program back
    assert jax.config.jax_compilation_cache_dir == before
    assert "persistent compilation cache is off" in capsys.readouterr().err


def test_plan_rejects_a_bad_screening_before_planning(capsys, tmp_path):
    scene = str(SCENES[0])
    assert main(["plan", scene, "--starts", "8", "--screen", "2-1", "--out", str(tmp_path / "out")]) == 2
    assert _error_line(capsys) == (
        "jaxgrasp: error: --screen '2-1': expected ITERATIONS:KEEP, two positive integers (e.g. 3:2)"
    )
    assert not (tmp_path / "out").exists()
