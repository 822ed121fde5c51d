"""The `jaxgrasp` command line, in process (`main(argv)`) and once as the installed console script.

`plan` is not run here (slow; tested with the planner), nor a successful `render` (it needs a plan).
"""

import json
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

import jaxgrasp.robots  # noqa: F401  (imported first: MuJoCo's import-time notes stay out of capsys)
from jaxgrasp import JaxgraspWarning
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
    assert "the TCP stays within 1.057 m of [+0.000, +0.000, +0.089] m" in out  # Arm.reach from Arm.base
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
        ("line_search_trials = 0", "solver.line_search_trials = 0: expected an integer from 1 to 64"),
        ('motion_solver = "sparse"', 'solver.motion_solver = "sparse": expected "banded" or "dense"'),
        ("batch_loop = 1", 'solver.batch_loop = 1: expected "auto", "flat" or "nested"'),
        ("system_quorum = 2", "solver.system_quorum = 2: expected a number from 0 to 1"),
        ("system_share = 0", "solver.system_share = 0: expected a number greater than 0, at most 1"),
        ("lower_share = 1.5", "solver.lower_share = 1.5: expected a number greater than 0, at most 1"),
        ("gather_widths = 0", "solver.gather_widths = 0: expected an integer from 1 to 4"),
        ("max_pose_step = 0", "solver.max_pose_step = 0: expected a positive number (rad)"),
        ("max_grasp_step = -0.1", "solver.max_grasp_step = -0.1: expected a positive number (m)"),
        (
            "negative_curvature_stretch = 0.5",
            "solver.negative_curvature_stretch = 0.5: expected a finite number of at least 1 (1: saddle-free Newton's "
            "step)",
        ),
        ("max_iterations = 100000", "solver.max_iterations = 100000: expected an integer from 0 to 10000"),
    ],
)
def test_check_rejects_bad_solver_settings(capsys, tmp_path, solver, message):
    path = tmp_path / "tiny.toml"
    path.write_text(SCENE.format(steps=8, solver=f"[solver]\n{solver}\n"))
    assert main(["check", str(path)]) == 2
    assert f"jaxgrasp: error: {path}: {message}" in _error_line(capsys)


@pytest.mark.parametrize("limit, warned", [(65530, True), (262144, False)])
def test_exact_hessian_warns_of_a_low_memory_map_limit(tmp_path, limit, warned):
    from jaxgrasp.planner.memory import warn_of_few_memory_maps

    setting = tmp_path / "max_map_count"
    setting.write_text(f"{limit}\n")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        warn_of_few_memory_maps(str(setting))
    messages = [str(w.message) for w in caught if issubclass(w.category, JaxgraspWarning)]
    assert len(messages) == warned
    assert all(f"vm.max_map_count is {limit}" in m and "sudo sysctl vm.max_map_count=262144" in m for m in messages)


def test_the_cli_prints_our_warnings_as_one_line_and_others_as_python_does(capsys):
    from jaxgrasp.cli import _show_warning

    _show_warning(JaxgraspWarning("raise it"), JaxgraspWarning, "plan.py", 7)
    _show_warning(DeprecationWarning("old"), DeprecationWarning, "other.py", 3)
    err = capsys.readouterr().err
    assert err.splitlines()[0] == "jaxgrasp: warning: raise it"
    assert "other.py:3: DeprecationWarning: old" in err


def _saved_plan(tmp_path, **fields) -> Path:
    """A plan.json with every field of PlanResult (the values of a 1-grasp UR5 plan at n = 8), `fields` replaced."""
    plan = dict(
        scene="tiny",
        robot="ur5",
        status="converged",
        solver_status="converged",
        grasps=[dict(task=0, block="b1", arm="arm", x=0.0, y=0.0, theta=0.0, inside=True)],
        handovers=[],
        keyframes=[
            dict(arm="arm", step=0, kind="pick", task=0, q=[0.0] * 6),
            dict(arm="arm", step=8, kind="place", task=0, q=[0.0] * 6),
        ],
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
        (dict(trajectory=[[0.0] * 5] * 9), "trajectory has shape (9, 5), not (n + 1, 6) for the 6 joint names"),
        (
            dict(trajectory=[[0.0] * 5] * 9, joint_names=list(UR5_JOINTS[:5]), arm_joints=dict(arm=list(range(5)))),
            "trajectory has shape (9, 5), the scene needs (9, 6)",
        ),
        (dict(trajectory=[[None] * 6] * 9), "non-finite"),
        (dict(history=dict(objective=[1.0])), "history.grad_norm is missing or not a list of numbers"),
        (
            dict(history=dict(objective=[1.0, 0.5], grad_norm=[1.0], step_size=[1.0], inner_iterations=[1])),
            "history fields objective, grad_norm, step_size, inner_iterations must be non-empty lists of one length",
        ),
        (dict(joint_names=5), "joint_names is not a non-empty list of joint names"),
        (dict(grasps="junk"), "grasps is not a list of grasp records"),
        (dict(arm_joints=dict(arm=[0, 9])), "arm_joints is not a table of each arm's trajectory columns (0..5)"),
        (dict(objective="abc"), "objective = 'abc' is not a number"),
        (dict(joint_names=["j1"]), "trajectory has shape (9, 6), not (n + 1, 1) for the 1 joint names"),
        (
            dict(keyframes=[dict(arm="arm", step=999, q=[0.0] * 6)]),
            "keyframes[0].step = 999 is not a step of the 9-row trajectory",
        ),
        (dict(keyframes=[dict(arm="arm", step="0", q=[0.0] * 6)]), "keyframes[0].step = '0' is not a step"),
        (dict(keyframes=[dict(arm="arm", step=3, q=[0.0] * 6)]), "its keyframe steps differ from the scene's"),
        (
            dict(trajectory=[[0.0] * 6] * 3, keyframes=[dict(arm="arm", step=2, q=[0.0] * 6)]),
            "its trajectory has n = 2 steps, which",
        ),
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


@pytest.mark.parametrize("screen", ["2-1", "-1:2"])
def test_plan_rejects_a_bad_screening_before_planning(capsys, tmp_path, screen):
    scene = str(SCENES[0])
    assert main(["plan", scene, "--starts", "8", "--screen", screen, "--out", str(tmp_path / "out")]) == 2
    assert _error_line(capsys) == (
        f"jaxgrasp: error: --screen '{screen}': expected ITERATIONS:KEEP or ITERATIONS:KEEP:MOTION, integers >= 0 "
        "(e.g. 3:2, 0:2 or 0:1:12)"
    )
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    "command",
    [
        ["plan", str(SCENES[0]), "--starts", "0"],
        ["plan", str(SCENES[0]), "--starts", "-1"],
        ["plan", str(SCENES[0]), "--max-iterations", "-5"],
        ["plan", str(SCENES[0]), "--max-iterations", "100000"],
        ["plan", str(SCENES[0]), "--seed", "-1"],
        ["bench", "--scenes", "random:1", "--seed", "-1"],
    ],
    ids=lambda c: " ".join(c[-2:]),
)
def test_out_of_range_options_are_refused_before_any_work(capsys, tmp_path, command):
    out = tmp_path / "out"
    assert main([*command, "--out", str(out)]) == 2
    option, value = command[-2:]
    assert _error_line(capsys).startswith(f"jaxgrasp: error: {option} {value}: expected integers ")
    assert not out.exists()


def test_plan_passes_seed_and_max_iterations_to_the_problem(tmp_path, monkeypatch):
    import jaxgrasp.planner

    built = []

    def record(scene, options):  # stands in for the compile and solve, which other tests run
        built.append(options)
        raise KeyboardInterrupt

    monkeypatch.setattr(jaxgrasp.planner, "PlanningProblem", record)
    command = ["plan", str(SCENES[0]), "--seed", "7", "--max-iterations", "3", "--out", str(tmp_path / "out")]
    assert main(command) == 130
    assert (built[0].seed, built[0].max_iterations) == (7, 3)


@pytest.mark.parametrize("command", ["plan", "render", "bench"])
def test_an_out_that_is_a_file_is_refused_before_any_work(capsys, tmp_path, command):
    blocker = tmp_path / "taken"
    blocker.write_text("")
    scene = tmp_path / "tiny.toml"
    scene.write_text(SCENE.format(steps=8, solver=""))
    args = {"plan": ["plan", str(scene)], "render": ["render", str(scene), str(_saved_plan(tmp_path))]}
    for out in (blocker, blocker / "sub"):
        assert main([*args.get(command, ["bench", "--scenes", "random:1"]), "--out", str(out)]) == 2
        assert (
            _error_line(capsys)
            == f"jaxgrasp: error: --out {out}: {blocker} is a file, not a folder; pass a folder path"
        )
    assert blocker.read_text() == ""


def test_steps_that_break_the_timeline_are_blamed_on_steps(capsys, tmp_path):
    pyramid = next(p for p in SCENES if p.stem == "yumi_pyramid")
    assert main(["plan", str(pyramid), "--steps", "5", "--out", str(tmp_path / "out")]) == 2
    line = _error_line(capsys)
    assert line.startswith("jaxgrasp: error: --steps 5: the timeline rescaled from the scene's n = ")
    assert line.endswith("; use more steps")
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    "content, message",
    [
        ('{"a": 1}\n', "line 1 is not a result of jaxgrasp bench"),
        ("[1, 2]\n", "line 1 is not a result of jaxgrasp bench"),
        (None, "results.jsonl is a folder, where the results file goes"),
    ],
)
def test_bench_resume_refuses_a_results_file_it_did_not_write(capsys, tmp_path, content, message):
    results = tmp_path / "results.jsonl"
    if content is None:
        results.mkdir()
    else:
        results.write_text(content)
    command = ["bench", "--scenes", "random:1", "--starts", "1", "--steps", "8", "--out", str(tmp_path), "--resume"]
    assert main(command) == 2
    assert message in _error_line(capsys)
    assert content is None or results.read_text() == content  # left as it was


@pytest.mark.parametrize(
    "fields, code",
    [
        ({}, 0),
        (dict(status="max_iterations", solver_status="max_iterations"), 0),  # stopped early, still runnable
        (dict(status="infeasible", ik_position_error_mm=[0.0, 2.5]), 1),
        (dict(status="infeasible", clearance=[0.01] * 8 + [-0.003]), 1),
    ],
)
def test_plan_exits_with_1_when_the_plan_it_wrote_is_not_feasible(capsys, tmp_path, fields, code):
    from jaxgrasp import PlanResult
    from jaxgrasp.cli import _plan_exit_code

    assert _plan_exit_code(PlanResult.load_json(_saved_plan(tmp_path, **fields))) == code
    err = capsys.readouterr().err
    assert ("the plan is not feasible" in err) == (code == 1)
