"""Scene files: loading, validation messages, timeline checks, box covering, rotations."""

import dataclasses
import tomllib
from pathlib import Path

import numpy as np
import pytest

from jaxgrasp.errors import SceneError
from jaxgrasp.scene import (
    BUILTIN_ROBOTS,
    BoxObstacle,
    arm_events,
    block_pose_at_pick,
    box_covering_spheres,
    check_arms,
    load_scene,
    matrix_from_quat,
    normalize_quat,
    quat_from_matrix,
    quat_from_rpy,
    scene_from_dict,
)

SCENE_DIR = Path(__file__).parents[1] / "assets" / "scenes"
SCENES = sorted(SCENE_DIR.glob("*.toml"))
BUILTIN_ARMS = {"ur5": ("arm",), "yumi": ("right", "left")}

BASE = """\
robot = "ur5"
steps = 32

[table]
height = 0.0

[[blocks]]
name = "b1"
size = [0.118, 0.023, 0.016]
position = [0.45, -0.25, 0.0115]
rpy = [1.5707963268, 0.0, 0.0]

[[obstacles]]
type = "sphere"
center = [0.4, 0.0, 0.2]
radius = 0.05

[[tasks]]
arm = "arm"
block = "b1"
pick_step = 0
place_step = 32
place_position = [0.45, 0.25, 0.0115]
place_rpy = [1.5707963268, 0.0, 0.0]
"""


def _load_robot():
    robots = pytest.importorskip("jaxgrasp.robots")
    if not hasattr(robots, "load_robot"):
        pytest.skip("jaxgrasp.robots.load_robot is not written yet")
    return robots.load_robot


def _write(tmp_path: Path, text: str, name: str = "scene.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize("path", SCENES, ids=[p.stem for p in SCENES])
def test_bundled_scene_loads(path):
    scene = load_scene(path, check_robot=False)
    assert scene.name == path.stem
    assert scene.robot in BUILTIN_ROBOTS
    assert scene.table is not None and scene.tasks
    for arm, events in arm_events(scene).items():
        assert arm in BUILTIN_ARMS[scene.robot]
        assert [e[0] for e in events] == sorted({e[0] for e in events})  # distinct, sorted steps


def test_bundled_scene_list():
    expected = {
        "ur5_pick_place",
        "ur5_blocked_center",
        "yumi_pyramid",
        "yumi_triple_truss",
        "yumi_truss_handover",
        "yumi_flip",
    }
    assert expected <= {p.stem for p in SCENES}


@pytest.mark.parametrize("path", SCENES, ids=[p.stem for p in SCENES])
def test_bundled_scene_arms_exist_on_robot(path):
    _load_robot()
    check_arms(load_scene(path, check_robot=False))


def test_blocked_center_geometry():
    """The obstacle sphere cuts the vertical column above the placed block's centre only."""
    scene = load_scene(SCENE_DIR / "ur5_blocked_center.toml", check_robot=False)
    (task,) = scene.tasks
    (sphere,) = scene.obstacle_spheres()
    block_top = task.place_position[2] + 0.5 * scene.block(task.block).size[1]
    assert sphere[2] - sphere[3] > block_top + 0.01  # the placed block fits under it
    for x_grasp, blocked in ((0.0, True), (0.045, False), (-0.045, False)):
        # Horizontal distance from a vertical line through the grasp point to the sphere centre.
        offset = np.hypot(task.place_position[0] + x_grasp - sphere[0], task.place_position[1] - sphere[1])
        assert (offset < sphere[3]) == blocked


def test_builtin_robot_names_match_robots_package():
    robots = pytest.importorskip("jaxgrasp.robots")
    if not hasattr(robots, "BUILTIN_ROBOTS"):
        pytest.skip("jaxgrasp.robots.BUILTIN_ROBOTS is not written yet")
    assert set(BUILTIN_ROBOTS) == set(robots.BUILTIN_ROBOTS)


@pytest.mark.parametrize(
    ("arm", "message"),
    [
        ("left", 'tasks[0].arm = "left": expected an arm of robot "ur5": arm'),
        ("rm", "(did you mean 'arm'?)"),
    ],
)
def test_check_arms_rejects_unknown_arm(tmp_path, arm, message):
    _load_robot()
    path = _write(tmp_path, BASE.replace('arm = "arm"', f'arm = "{arm}"'))
    with pytest.raises(SceneError) as error:
        load_scene(path)
    assert message in str(error.value)


def test_a_target_out_of_reach_is_refused_with_its_distance(tmp_path):
    _load_robot()
    path = _write(tmp_path, BASE.replace("place_position = [0.45, 0.25, 0.0115]", "place_position = [450, 250, 11.5]"))
    with pytest.raises(SceneError) as error:
        load_scene(path)
    assert str(error.value).startswith(
        f"{path}: tasks[0].place_position = [450.0, 250.0, 11.5]: expected a position within reach of arm 'arm' "
        "(for tasks[0]): it is 515 m from the arm's base on its first joint's axis"
    )


def test_an_obstacle_around_the_robot_base_is_refused(tmp_path):
    _load_robot()
    path = _write(tmp_path, BASE.replace("center = [0.4, 0.0, 0.2]", "center = [0.0, 0.0, 0.1]"))
    with pytest.raises(SceneError) as error:
        load_scene(path)
    assert "obstacles[0].center = [0.0, 0.0, 0.1]: expected an obstacle clear of the robot: it holds the base of " in (
        str(error.value)
    )


def test_a_quaternion_too_large_for_its_norm_is_normalised(tmp_path):
    path = _write(tmp_path, BASE.replace("rpy = [1.5707963268, 0.0, 0.0]", "quat = [1e308, 1e308, 0, 0]", 1))
    np.testing.assert_allclose(load_scene(path, check_robot=False).blocks[0].quat, [0.5**0.5, 0.5**0.5, 0, 0])


def test_round_trip_of_values(tmp_path):
    (tmp_path / "arm.urdf").write_text("<robot/>")
    text = """\
robot = "arm.urdf"
steps = 20
[table]
height = -0.1
[[blocks]]
name = "a"
size = [0.2, 0.1, 0.05]
position = [0.3, 0.0, 0.1]
quat = [2.0, 0.0, 0.0, 0.0]
[[blocks]]
name = "b"
size = [0.1, 0.1, 0.1]
position = [0.0, 0.3, 0.05]
[[obstacles]]
type = "box"
name = "wall"
center = [0.5, 0.0, 0.2]
size = [0.02, 0.4, 0.4]
rpy = [0.0, 0.0, 0.3]
max_radius = 0.05
[[obstacles]]
type = "sphere"
center = [0.1, 0.2, 0.3]
radius = 0.04
[[tasks]]
arm = "right"
block = "a"
pick_step = 2
handover_step = 8
handover_arm = "left"
place_step = 12
place_position = [0.4, 0.1, 0.1]
place_quat = [0.0, 0.0, 0.0, 3.0]
grasp_guess = [0.05, -0.01, 1.0]
[[tasks]]
arm = "right"
block = "a"
pick_step = 14
place_step = 20
place_position = [0.1, 0.1, 0.1]
[solver]
max_iterations = 30
tolerance = 1e-6
verbose = true
"""
    scene = load_scene(_write(tmp_path, text, "my_scene.toml"), check_robot=False)
    assert scene.name == "my_scene" and scene.steps == 20 and scene.table.height == -0.1
    assert scene.robot == str((tmp_path / "arm.urdf").resolve())
    a = scene.block("a")
    np.testing.assert_array_equal(a.size, [0.2, 0.1, 0.05])
    np.testing.assert_array_equal(a.quat, [1.0, 0.0, 0.0, 0.0])  # normalised
    np.testing.assert_array_equal(scene.block("b").quat, [1.0, 0.0, 0.0, 0.0])  # default
    wall, ball = scene.obstacles
    assert isinstance(wall, BoxObstacle) and wall.max_radius == 0.05
    np.testing.assert_allclose(wall.quat, quat_from_rpy([0.0, 0.0, 0.3]))
    assert ball.name == "obstacle1" and ball.radius == 0.04
    spheres = scene.obstacle_spheres()
    assert spheres.shape == (len(wall.spheres()) + 1, 4)
    np.testing.assert_array_equal(spheres[-1], [0.1, 0.2, 0.3, 0.04])
    first, second = scene.tasks
    assert (first.arm, first.block, first.pick_step, first.place_step) == ("right", "a", 2, 12)
    assert [(h.step, h.arm) for h in first.handovers] == [(8, "left")]
    assert first.placing_arm == "left"
    np.testing.assert_array_equal(first.place_quat, [0.0, 0.0, 0.0, 1.0])
    np.testing.assert_array_equal(first.grasp_guess, [0.05, -0.01, 1.0])
    assert second.grasp_guess is None
    assert scene.solver == {"max_iterations": 30, "tolerance": 1e-6, "verbose": True}
    assert scene.tasks_of_block("a") == (0, 1) and scene.tasks_of_block("b") == ()
    position, quat = block_pose_at_pick(scene, 1)  # the first task's place pose
    np.testing.assert_array_equal(position, [0.4, 0.1, 0.1])
    np.testing.assert_array_equal(quat, [0.0, 0.0, 0.0, 1.0])
    position, _ = block_pose_at_pick(scene, 0)  # the initial pose
    np.testing.assert_array_equal(position, [0.3, 0.0, 0.1])
    assert arm_events(scene) == {
        "right": [(2, "pick", 0), (8, "give", 0), (14, "pick", 1), (20, "place", 1)],
        "left": [(8, "receive", 0), (12, "place", 0)],
    }


def test_scene_is_immutable():
    scene = scene_from_dict(tomllib.loads(BASE))
    with pytest.raises(dataclasses.FrozenInstanceError):
        scene.steps = 3
    with pytest.raises(ValueError, match="read-only"):
        scene.blocks[0].position[0] = 1.0
    with pytest.raises(SceneError, match="no block named 'b2'"):
        scene.block("b2")


# (text in BASE, its replacement, a distinctive part of the expected message)
BAD_FILES = [
    ("steps = 32", "steps = = 32", "TOML syntax error: Invalid value (at line 2"),
    ("steps = 32", "stepz = 32", "stepz: unknown key (did you mean 'steps'?)"),
    ("size =", "sise =", "blocks[0].sise: unknown key (did you mean 'size'?)"),
    ("pick_step = 0", "pick_stp = 0", "tasks[0].pick_stp: unknown key (did you mean 'pick_step'?)"),
    ("height = 0.0", "hieght = 0.0", "table.hieght: unknown key (did you mean 'height'?)"),
    ("position = [0.45, -0.25, 0.0115]\n", "", "blocks[0].position is missing: expected"),
    ('robot = "ur5"\n', "", "robot is missing"),
    ("radius = 0.05", 'radius = "big"', 'obstacles[0].radius = "big": expected a positive number'),
    ("height = 0.0", "height = true", "table.height = true: expected a finite number"),
    ("steps = 32", "steps = 32.0", "steps = 32.0: expected an integer number of steps from 4 to 1000"),
    ("steps = 32", "steps = 3", "steps = 3: expected an integer number of steps from 4 to 1000"),
    ("steps = 32", "steps = 100000", "steps = 100000: expected an integer number of steps from 4 to 1000"),
    (
        'type = "sphere"\ncenter = [0.4, 0.0, 0.2]\nradius = 0.05',
        'type = "box"\ncenter = [0.4, 0.0, 0.2]\nsize = [0.1, 0.1, 0.1]\nmax_radius = 1e-9',
        "obstacles[0]: covering a box of size [0.1, 0.1, 0.1] m with spheres of radius at most 1e-09 m needs more "
        "than 10000 spheres; set a larger max_radius (m)",
    ),
    ('robot = "ur5"', 'robot = "a\\u0000b.xml"', 'robot = "a\\u0000b.xml": expected a valid path to a robot file'),
    ("pick_step = 0", "pick_step = 0.5", "tasks[0].pick_step = 0.5: expected an integer step"),
    ("position = [0.45, -0.25, 0.0115]", "position = [0.45, -0.25]", "blocks[0].position = "),
    ("center = [0.4, 0.0, 0.2]", "center = [nan, 0.0, 0.2]", "obstacles[0].center[0] = nan"),
    ("radius = 0.05", "radius = inf", "obstacles[0].radius = inf: expected a positive number"),
    ("size = [0.118, 0.023", "size = [0.118, 0.0", "blocks[0].size[1] = 0.0: expected a positive"),
    ("radius = 0.05", "radius = -0.05", "obstacles[0].radius = -0.05: expected a positive number"),
    ("rpy = [1.5707963268, 0.0, 0.0]", "quat = [0, 0, 0, 0]", "blocks[0].quat = [0, 0, 0, 0]"),
    ("rpy = [1.5707963268, 0.0, 0.0]\n", "rpy = [0, 0, 0]\nquat = [1, 0, 0, 0]\n", "not both"),
    (
        "[[obstacles]]",
        '[[blocks]]\nname = "b1"\nsize = [1, 1, 1]\nposition = [0, 0, 1]\n[[obstacles]]',
        'blocks[1].name = "b1": expected a unique name (blocks[0] has it too)',
    ),
    ('block = "b1"', 'block = "b2"', 'tasks[0].block = "b2": expected one of the blocks: b1'),
    (
        'robot = "ur5"',
        'robot = "ur10"',
        'robot = "ur10": expected a built-in robot ("ur5", "yumi")',
    ),
    ('robot = "ur5"', 'robot = "robots/missing.xml"', "expected an existing robot file"),
    ('robot = "ur5"', 'robot = "arm.sdf"', "or a path to an .xml (MJCF) or .urdf file"),
    ("0.45, -0.25, 0.0115]", "0.45, -0.25, 0.005]", "blocks[0].position = [0.45, -0.25, 0.005]"),
    ("0.45, 0.25, 0.0115]", "0.45, 0.25, 0.0]", "tasks[0].place_position = [0.45, 0.25, 0.0]"),
    ('type = "sphere"', 'type = "cylinder"', 'obstacles[0].type = "cylinder": expected "sphere"'),
    (
        "radius = 0.05",
        "radius = 0.5",
        "obstacles[0].center = [0.4, 0.0, 0.2]: expected an obstacle clear of the blocks: this sphere holds the "
        "centre of blocks[0] ('b1') at its start position",
    ),
    (
        'type = "sphere"\ncenter = [0.4, 0.0, 0.2]\nradius = 0.05',
        'type = "box"\ncenter = [0.45, 0.25, 0.0]\nsize = [0.2, 0.2, 0.2]',
        "this box holds the centre of tasks[0].place_position (block 'b1')",
    ),
    ('type = "sphere"', 'type = "box"', "obstacles[0].radius: unknown key"),
    ('type = "sphere"\n', "", "obstacles[0].type is missing"),
    (
        "place_step = 32",
        "place_step = 40",
        "tasks[0].place_step = 40: expected an integer step in 0..steps (32)",
    ),
    ("place_step = 32", "place_step = 32\ngrasp_guess = [0.07, 0, 0]", "tasks[0].grasp_guess"),
    ("place_step = 32", "place_step = 32\nhandover_step = 16", "tasks[0].handover_arm is missing"),
    (
        "place_step = 32",
        'place_step = 32\nhandovers = [{ step = 16, arms = "x" }]',
        "tasks[0].handovers[0].arms: unknown key (did you mean 'arm'?)",
    ),
    (
        "steps = 32",
        "steps = 32\n[solver]\nmode = [1, 2]",
        "solver.mode = [1, 2]: expected a number",
    ),
]


@pytest.mark.parametrize(("old", "new", "message"), BAD_FILES, ids=[c[2][:40] for c in BAD_FILES])
def test_bad_scene_file(tmp_path, old, new, message):
    assert old in BASE
    path = _write(tmp_path, BASE.replace(old, new, 1))
    with pytest.raises(SceneError) as error:
        load_scene(path, check_robot=False)
    text = str(error.value)
    assert text.startswith(f"{path}: ")
    assert message in text
    assert error.value.__cause__ is None  # no chained traceback from inside


def test_missing_file(tmp_path):
    with pytest.raises(SceneError, match="no such scene file"):
        load_scene(tmp_path / "nope.toml")


def test_not_a_table_of_blocks():
    with pytest.raises(SceneError, match=r"<scene>: blocks = 3: expected a non-empty array"):
        scene_from_dict({**tomllib.loads(BASE), "blocks": 3})


def _timeline_scene(tasks: list[dict], steps: int = 40) -> dict:
    block = {"size": [0.118, 0.023, 0.016], "position": [0.4, -0.3, 0.0115]}
    target = {"place_position": [0.4, 0.0, 0.0115]}
    return {
        "robot": "yumi",
        "steps": steps,
        "blocks": [
            {"name": "b1", **block},
            {"name": "b2", **block, "position": [0.4, 0.3, 0.0115]},
        ],
        "tasks": [{**target, **task} for task in tasks],
    }


def _task(arm, block, pick, place, **extra):
    return {"arm": arm, "block": block, "pick_step": pick, "place_step": place, **extra}


@pytest.mark.parametrize(
    ("tasks", "message"),
    [
        ([_task("right", "b1", 10, 5)], "tasks[0].place_step = 5: expected a step after pick_step"),
        ([_task("right", "b1", 10, 10)], "tasks[0].place_step = 10: expected a step after"),
        (
            [_task("right", "b1", 0, 20), _task("left", "b1", 10, 30)],
            "tasks[1].pick_step = 10: expected a step after 20, when tasks[0] places block",
        ),
        (
            [_task("right", "b1", 0, 20), _task("left", "b1", 20, 30)],
            "two arms hold one block at once only in a handover",
        ),
        (
            [_task("right", "b1", 0, 30, handovers=[{"step": 50, "arm": "left"}])],
            "tasks[0].handovers[0].step = 50: expected an integer step in 0..steps (40)",
        ),
        (
            [_task("right", "b1", 0, 30, handovers=[{"step": 40, "arm": "left"}])],
            "tasks[0].place_step = 30: expected a step after handovers[0].step (40)",
        ),
        (
            [_task("right", "b1", 0, 20), _task("right", "b2", 10, 30)],
            'tasks[1]: arm "right" holds block "b2" over steps 10..30 while it holds "b1"',
        ),
        (
            [_task("right", "b1", 0, 20), _task("right", "b2", 20, 30)],
            "each arm's keyframes at distinct steps",
        ),
        (
            [
                _task("left", "b1", 0, 30, handovers=[{"step": 10, "arm": "right"}]),
                _task("right", "b2", 5, 15),
            ],
            'arm "right" holds block "b1" over steps 10..30 while it holds "b2" (tasks[1]',
        ),
        (
            [_task("right", "b1", 0, 30, handovers=[{"step": 10, "arm": "right"}])],
            'tasks[0].handovers[0].arm = "right": expected an arm other than "right"',
        ),
        (
            [
                _task(
                    "right",
                    "b1",
                    0,
                    30,
                    handovers=[{"step": 20, "arm": "left"}, {"step": 10, "arm": "right"}],
                )
            ],
            "tasks[0].handovers[1].step = 10: expected a step after handovers[0].step (20)",
        ),
    ],
)
def test_bad_timeline(tasks, message):
    with pytest.raises(SceneError) as error:
        scene_from_dict(_timeline_scene(tasks))
    assert message in str(error.value)


def test_good_timeline_flip_and_concurrency():
    flip = _task("right", "b1", 0, 30, handovers=[{"step": 10, "arm": "left"}, {"step": 20, "arm": "right"}])
    scene = scene_from_dict(_timeline_scene([flip, _task("left", "b2", 25, 40)]))
    assert arm_events(scene) == {
        "right": [(0, "pick", 0), (10, "give", 0), (20, "receive", 0), (30, "place", 0)],
        "left": [(10, "receive", 0), (20, "give", 0), (25, "pick", 1), (40, "place", 1)],
    }
    assert scene.tasks[0].holding_intervals() == (
        ("right", 0, 10),
        ("left", 10, 20),
        ("right", 20, 30),
    )


@pytest.mark.parametrize(
    ("size", "rpy", "max_radius"),
    [
        ([0.118, 0.023, 0.016], [0.3, -0.2, 1.0], None),
        ([0.1, 0.1, 0.1], [0.0, 0.0, 0.0], None),
        ([1.0, 0.6, 0.02], [0.1, 0.2, 0.3], 0.08),
        ([0.3, 0.05, 0.2], [1.0, 0.5, -0.7], 0.02),
    ],
)
def test_box_covering_contains_every_point(size, rpy, max_radius):
    rng = np.random.default_rng(0)
    center, quat = np.array([0.3, -0.2, 0.5]), quat_from_rpy(rpy)
    spheres = box_covering_spheres(center, size, quat, max_radius)
    bound = np.sqrt(3) * 0.5 * min(size) if max_radius is None else max_radius
    assert np.all(spheres[:, 3] <= bound * (1 + 1e-9))
    # Uniform samples and the box corners (the hardest points), in the world frame.
    local = rng.uniform(-0.5, 0.5, (4000, 3)) * size
    corners = np.array(np.meshgrid(*[[-0.5, 0.5]] * 3, indexing="ij")).reshape(3, -1).T * size
    points = center + np.concatenate([local, corners]) @ matrix_from_quat(quat).T
    distance = np.linalg.norm(points[:, None] - spheres[None, :, :3], axis=-1)
    assert np.all(np.min(distance - spheres[None, :, 3], axis=1) <= 1e-12)


def test_box_covering_is_small():
    assert len(box_covering_spheres(np.zeros(3), [0.1, 0.1, 0.1], [1, 0, 0, 0])) == 1
    assert len(box_covering_spheres(np.zeros(3), [0.118, 0.023, 0.016], [1, 0, 0, 0])) <= 16
    with pytest.raises(SceneError, match="max_radius"):
        box_covering_spheres(np.zeros(3), [0.1, 0.1, 0.1], [1, 0, 0, 0], max_radius=0.0)


def test_no_obstacles_gives_empty_sphere_array():
    data = tomllib.loads(BASE)
    del data["obstacles"]
    assert scene_from_dict(data).obstacle_spheres().shape == (0, 4)


def _rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def test_rpy_is_fixed_axis_product():
    rng = np.random.default_rng(1)
    rpys = rng.uniform(-np.pi, np.pi, (50, 3))
    expected = np.stack([_rz(y) @ _ry(p) @ _rx(r) for r, p, y in rpys])
    np.testing.assert_allclose(matrix_from_quat(quat_from_rpy(rpys)), expected, atol=1e-12)
    # The block convention: R_x(90 deg) turns the block's y axis up.
    np.testing.assert_allclose(matrix_from_quat(quat_from_rpy([np.pi / 2, 0, 0])) @ [0, 1, 0], [0, 0, 1], atol=1e-12)


def test_quat_matrix_round_trip():
    rng = np.random.default_rng(2)
    quats = normalize_quat(rng.normal(size=(200, 4)))
    quats = np.where(quats[:, :1] < 0, -quats, quats)
    matrices = matrix_from_quat(quats)
    np.testing.assert_allclose(
        matrices @ np.swapaxes(matrices, -1, -2),
        np.broadcast_to(np.eye(3), (200, 3, 3)),
        atol=1e-12,
    )
    np.testing.assert_allclose(np.linalg.det(matrices), 1.0, atol=1e-12)
    np.testing.assert_allclose(quat_from_matrix(matrices), quats, atol=1e-12)
    # Half turns have trace -1: the w-first formula would divide by zero.
    for matrix in (_rx(np.pi), _ry(np.pi), _rz(np.pi), _rz(np.pi) @ _rx(np.pi / 2)):
        np.testing.assert_allclose(matrix_from_quat(quat_from_matrix(matrix)), matrix, atol=1e-12)
    with pytest.raises(ValueError, match="zero quaternion"):
        normalize_quat([0.0, 0.0, 0.0, 0.0])


def test_docs_example_loads():
    text = (SCENE_DIR.parents[1] / "docs" / "scene_format.md").read_text()
    example = text.split("```toml\n")[1].split("```")[0]
    scene = scene_from_dict(tomllib.loads(example))
    assert scene.name == "ur5_pick_place" and len(scene.obstacles) == 2
    assert scene.solver == {"max_iterations": 30}


def test_a_scene_changed_in_python_is_checked_when_planned():
    from jaxgrasp.planner.inputs import checked_scene

    scene = load_scene(SCENES[0])
    swallowed = dataclasses.replace(scene.obstacles[0], center=scene.blocks[0].position)
    with pytest.raises(SceneError, match=r"obstacles\[0\].center = .*: expected an obstacle clear of the blocks"):
        checked_scene(dataclasses.replace(scene, obstacles=(swallowed, *scene.obstacles[1:])))
