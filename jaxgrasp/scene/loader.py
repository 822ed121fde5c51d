"""Reading and validating scene files (TOML, see docs/scene_format.md)."""

import tomllib
from pathlib import Path

import numpy as np

from jaxgrasp.errors import SceneError
from jaxgrasp.scene.checks import check_references, obstacle_contains
from jaxgrasp.scene.fields import Fields, closest, scene_label, show
from jaxgrasp.scene.obstacles import box_covering_spheres
from jaxgrasp.scene.timeline import MAX_STEPS, check_timeline
from jaxgrasp.scene.types import (
    Block,
    BoxObstacle,
    Handover,
    Scene,
    SphereObstacle,
    Table,
    Task,
)

# Must match the built-in robots of jaxgrasp.robots.load_robot.
BUILTIN_ROBOTS = ("ur5", "yumi")
ROBOT_SUFFIXES = (".xml", ".urdf")

_ROTATION = "[roll, pitch, yaw] (radians)"
_QUAT = "[w, x, y, z], nonzero"
_TOP_KEYS = {
    "name": "a scene name (string)",
    "robot": "a built-in robot name or a path to an .xml/.urdf file",
    "steps": f"an integer number of steps from 4 to {MAX_STEPS}",
    "table": "a table ([table])",
    "blocks": "a non-empty array of tables ([[blocks]])",
    "obstacles": "an array of tables ([[obstacles]])",
    "tasks": "a non-empty array of tables ([[tasks]])",
    "solver": "a table of planner options ([solver])",
}
_TABLE_KEYS = {"height": "the table height z (m), a number"}
_BLOCK_KEYS = {
    "name": "a block name (string)",
    "size": "3 full edge lengths (m) along the block's x, y, z",
    "position": "the block centre [x, y, z] (m)",
    "rpy": _ROTATION,
    "quat": _QUAT,
}
_SPHERE_KEYS = {
    "type": '"sphere" or "box"',
    "name": "an obstacle name (string)",
    "center": "the centre [x, y, z] (m)",
    "radius": "a positive radius (m)",
}
_BOX_KEYS = {
    "type": '"sphere" or "box"',
    "name": "an obstacle name (string)",
    "center": "the centre [x, y, z] (m)",
    "size": "3 full edge lengths (m) along the box's x, y, z",
    "rpy": _ROTATION,
    "quat": _QUAT,
    "max_radius": "the largest covering sphere radius (m)",
}
_TASK_KEYS = {
    "arm": "the picking arm's name",
    "block": "the name of the block to move",
    "pick_step": "an integer pick step",
    "place_step": "an integer place step",
    "place_position": "the placed block's centre [x, y, z] (m)",
    "place_rpy": _ROTATION,
    "place_quat": _QUAT,
    "grasp_guess": "an initial grasp [x, y, theta] in the block frame",
    "handovers": "an array of { step = ..., arm = ... } tables",
    "handover_step": "an integer handover step",
    "handover_arm": "the receiving arm's name",
}
_HANDOVER_KEYS = {"step": "an integer handover step", "arm": "the receiving arm's name"}


def load_scene(path: str | Path, check_robot: bool = True) -> Scene:
    """Read and validate a scene file; with `check_robot` also its arm names (`check_arms`)."""
    path = Path(path)
    try:
        with path.open("rb") as file:
            data = tomllib.load(file)
    except FileNotFoundError:
        raise SceneError(f"{path}: no such scene file") from None
    except tomllib.TOMLDecodeError as error:
        raise SceneError(f"{path}: TOML syntax error: {error}") from None
    except (OSError, UnicodeDecodeError) as error:
        raise SceneError(f"{path}: cannot read the scene file: {error}") from None
    scene = scene_from_dict(data, source=path)
    if check_robot:
        check_arms(scene)
    return scene


def scene_from_dict(data: dict, source: str | Path | None = None) -> Scene:
    """Validate parsed TOML data (timeline included, arm names not) into a Scene.

    `source` is the file the data came from: errors name it and a relative robot path is resolved
    from its folder (from the current directory if None).
    """
    source = None if source is None else Path(source)
    fields = Fields(scene_label(source))
    top = fields.table(data, "", _TOP_KEYS, required=("robot", "steps", "blocks", "tasks"))
    if "name" in top:
        name = fields.string(top["name"], "name")
    else:
        name = source.stem if source is not None else "scene"
    robot = _robot(fields, top["robot"], source)
    steps = fields.integer(top["steps"], "steps", _TOP_KEYS["steps"], minimum=4, maximum=MAX_STEPS)
    table = None
    if "table" in top:
        table_data = fields.table(top["table"], "table", _TABLE_KEYS, required=("height",))
        table = Table(fields.number(table_data["height"], "table.height"))
    blocks = [_block(fields, item, f"blocks[{i}]") for i, item in enumerate(fields.tables(top["blocks"], "blocks"))]
    obstacles = []
    if "obstacles" in top and top["obstacles"] != []:
        items = fields.tables(top["obstacles"], "obstacles")
        obstacles = [_obstacle(fields, item, f"obstacles[{i}]", i) for i, item in enumerate(items)]
    tasks = [_task(fields, item, f"tasks[{i}]", steps) for i, item in enumerate(fields.tables(top["tasks"], "tasks"))]
    scene = Scene(
        name=name,
        source=source,
        robot=robot,
        steps=steps,
        table=table,
        blocks=tuple(blocks),
        obstacles=tuple(obstacles),
        tasks=tuple(tasks),
        solver=_solver(fields, top.get("solver", {})),
    )
    check_references(scene)
    check_timeline(scene)
    return scene


def check_scene(scene: Scene) -> None:
    """Every check `load_scene` makes of a file's Scene, for a Scene made otherwise (`scene_from_dict` without
    its robot, `dataclasses.replace`): references, obstacles clear of the blocks, the timeline and the arms."""
    check_references(scene)
    check_timeline(scene)
    check_arms(scene)


def check_arms(scene: Scene) -> None:
    """Raise SceneError unless every task arm and handover arm is an arm of the scene's robot, no obstacle holds
    an arm's base, and each block's pick and place positions lie within reach of the arm that picks or
    places it."""
    from jaxgrasp.robots import load_robot  # imported here: robot models pull in MuJoCo

    robot = load_robot(scene.robot)
    arm_names = tuple(robot.arm_names)
    fields = Fields(scene_label(scene.source))
    for i, task in enumerate(scene.tasks):
        named = [(f"tasks[{i}].arm", task.arm)]
        named += [(f"tasks[{i}].handovers[{k}].arm", h.arm) for k, h in enumerate(task.handovers)]
        for path, arm in named:
            if arm not in arm_names:
                expected = f"an arm of robot {show(scene.robot)}: {', '.join(arm_names)}"
                raise fields.error(path, arm, expected + closest(arm, arm_names))
    for k, obstacle in enumerate(scene.obstacles):
        for arm_name in arm_names:
            base = np.asarray(robot.arm(arm_name).base)
            if obstacle_contains(obstacle, base):
                raise fields.error(
                    f"obstacles[{k}].center",
                    obstacle.center.tolist(),
                    f"an obstacle clear of the robot: it holds the base of arm {arm_name!r} (on its first joint's "
                    f"axis) at {np.round(base, 3).tolist()}; move or shrink the obstacle",
                )
    blocks = {block.name: block for block in scene.blocks}
    for i, task in enumerate(scene.tasks):
        block = blocks[task.block]
        placing_arm = task.handovers[-1].arm if task.handovers else task.arm
        targets = [
            (f"blocks[{scene.blocks.index(block)}].position", block.position, task.arm),
            (f"tasks[{i}].place_position", task.place_position, placing_arm),
        ]
        for path, position, arm_name in targets:
            arm = robot.arm(arm_name)
            distance = float(np.linalg.norm(position - np.asarray(arm.base)))
            to_centre = 0.5 * float(np.linalg.norm(block.size))  # a grasp point lies on the block's surface
            if distance > arm.reach + to_centre:
                raise fields.error(
                    path,
                    position.tolist(),
                    f"a position within reach of arm {arm_name!r} (for tasks[{i}]): it is {distance:.3g} m from the "
                    f"arm's base on its first joint's axis at {np.round(arm.base, 3).tolist()}, and the arm reaches "
                    f"at most {arm.reach:.4g} m, plus {to_centre:.3g} m to the block's centre (positions in metres)",
                )


def _robot(fields: Fields, value, source: Path | None) -> str:
    name = fields.string(value, "robot")
    if name in BUILTIN_ROBOTS:
        return name
    path = Path(name).expanduser()
    if path.suffix.lower() not in ROBOT_SUFFIXES:
        known = ", ".join(show(r) for r in BUILTIN_ROBOTS)
        raise fields.error("robot", value, f"a built-in robot ({known}) or a path to an .xml (MJCF) or .urdf file")
    try:
        path = ((source.parent if source is not None else Path.cwd()) / path).resolve()
        found = path.is_file()
    except (OSError, ValueError):  # a name the file system refuses (a NUL byte, too long)
        raise fields.error("robot", value, "a valid path to a robot file") from None
    if not found:
        raise fields.error("robot", value, f"an existing robot file (looked for {path})")
    return str(path)


def _block(fields: Fields, data, path: str) -> Block:
    data = fields.table(data, path, _BLOCK_KEYS, required=("name", "size", "position"))
    return Block(
        name=fields.string(data["name"], f"{path}.name"),
        size=fields.vector(data["size"], f"{path}.size", 3, positive=True),
        position=fields.vector(data["position"], f"{path}.position", 3),
        quat=fields.orientation(data, path, "rpy", "quat"),
    )


def _obstacle(fields: Fields, data, path: str, index: int) -> SphereObstacle | BoxObstacle:
    kind = fields.table(data, path, {**_SPHERE_KEYS, **_BOX_KEYS}, required=("type",))["type"]
    if kind not in ("sphere", "box"):
        raise fields.error(f"{path}.type", kind, _SPHERE_KEYS["type"])
    keys = _SPHERE_KEYS if kind == "sphere" else _BOX_KEYS
    required = ("center", "radius") if kind == "sphere" else ("center", "size")
    fields.table(data, path, keys, required)
    name = fields.string(data["name"], f"{path}.name") if "name" in data else f"obstacle{index}"
    center = fields.vector(data["center"], f"{path}.center", 3)
    if kind == "sphere":
        return SphereObstacle(name, center, fields.number(data["radius"], f"{path}.radius", True))
    max_radius = None
    if "max_radius" in data:
        max_radius = fields.number(data["max_radius"], f"{path}.max_radius", positive=True)
    box = BoxObstacle(
        name=name,
        center=center,
        size=fields.vector(data["size"], f"{path}.size", 3, positive=True),
        quat=fields.orientation(data, path, "rpy", "quat"),
        max_radius=max_radius,
    )
    try:  # refused here, with the field named, rather than when a plan first asks for the spheres
        box_covering_spheres(box.center, box.size, box.quat, box.max_radius)
    except SceneError as err:
        raise SceneError(f"{fields.label}: {path}: {err}") from None
    return box


def _task(fields: Fields, data, path: str, steps: int) -> Task:
    required = ("arm", "block", "pick_step", "place_step", "place_position")
    data = fields.table(data, path, _TASK_KEYS, required)
    expected_step = f"an integer step in 0..steps ({steps})"
    grasp_guess = None
    if "grasp_guess" in data:
        grasp_guess = fields.vector(data["grasp_guess"], f"{path}.grasp_guess", 3)
    return Task(
        arm=fields.string(data["arm"], f"{path}.arm"),
        block=fields.string(data["block"], f"{path}.block"),
        pick_step=fields.integer(data["pick_step"], f"{path}.pick_step", expected_step),
        place_step=fields.integer(data["place_step"], f"{path}.place_step", expected_step),
        place_position=fields.vector(data["place_position"], f"{path}.place_position", 3),
        place_quat=fields.orientation(data, path, "place_rpy", "place_quat"),
        handovers=_handovers(fields, data, path, expected_step),
        grasp_guess=grasp_guess,
    )


def _handovers(fields: Fields, data: dict, path: str, expected_step: str) -> tuple[Handover, ...]:
    shorthand = [key for key in ("handover_step", "handover_arm") if key in data]
    if shorthand and "handovers" in data:
        raise SceneError(
            f"{fields.label}: {path}.handovers and {path}.{shorthand[0]}: expected either the "
            f"handovers list or the handover_step/handover_arm shorthand, not both"
        )
    if shorthand:
        fields.table(data, path, _TASK_KEYS, required=("handover_step", "handover_arm"))
        item = {"step": data["handover_step"], "arm": data["handover_arm"]}
        entries = [(item, f"{path}.handover_step", f"{path}.handover_arm")]
    else:
        items = data.get("handovers", [])
        if not isinstance(items, list):
            raise fields.error(f"{path}.handovers", items, _TASK_KEYS["handovers"])
        entries = []
        for k, item in enumerate(items):
            item_path = f"{path}.handovers[{k}]"
            fields.table(item, item_path, _HANDOVER_KEYS, required=("step", "arm"))
            entries.append((item, f"{item_path}.step", f"{item_path}.arm"))
    return tuple(
        Handover(
            step=fields.integer(item["step"], step_path, expected_step),
            arm=fields.string(item["arm"], arm_path),
        )
        for item, step_path, arm_path in entries
    )


def _solver(fields: Fields, data) -> dict[str, int | float | bool | str]:
    if not isinstance(data, dict):
        raise fields.error("solver", data, _TOP_KEYS["solver"])
    for key, value in data.items():
        if isinstance(value, float):
            fields.number(value, f"solver.{key}")  # rejects nan and inf
        elif not isinstance(value, int | bool | str):
            raise fields.error(f"solver.{key}", value, "a number, boolean or string")
    return dict(data)
