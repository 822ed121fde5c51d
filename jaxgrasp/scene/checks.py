"""Cross-field checks of a scene: names, references between fields, the table."""

import numpy as np

from jaxgrasp.scene.fields import Fields, closest, scene_label
from jaxgrasp.scene.rotations import matrix_from_quat
from jaxgrasp.scene.types import BoxObstacle, Scene, SphereObstacle

# Below-table tolerance (m), so that a block resting on the table with rounded numbers passes.
TABLE_TOLERANCE = 1e-6


def _lowest_z(position: np.ndarray, quat: np.ndarray, size: np.ndarray) -> float:
    """z of a box's lowest corner: centre z minus sum_j |R_zj| h_j."""
    return float(position[2] - np.abs(matrix_from_quat(quat)[2]) @ (0.5 * size))


def check_references(scene: Scene) -> None:
    """Raise SceneError unless names are unique, tasks name known blocks, grasp guesses lie on their
    block and blocks (initial and placed) rest above the table."""
    fields = Fields(scene_label(scene.source))
    for group, items in (("blocks", scene.blocks), ("obstacles", scene.obstacles)):
        seen: dict[str, int] = {}
        for i, item in enumerate(items):
            if item.name in seen:
                raise fields.error(
                    f"{group}[{i}].name",
                    item.name,
                    f"a unique name ({group}[{seen[item.name]}] has it too)",
                )
            seen[item.name] = i
    names = [block.name for block in scene.blocks]
    for i, task in enumerate(scene.tasks):
        if task.block not in names:
            raise fields.error(
                f"tasks[{i}].block",
                task.block,
                f"one of the blocks: {', '.join(names)}{closest(task.block, names)}",
            )
        half = 0.5 * scene.block(task.block).size
        if task.grasp_guess is not None and np.any(np.abs(task.grasp_guess[:2]) > half[:2]):
            raise fields.error(
                f"tasks[{i}].grasp_guess",
                task.grasp_guess.tolist(),
                f"x, y on the block: |x| <= {half[0]:g}, |y| <= {half[1]:g}",
            )
    _check_obstacles_clear(scene, fields)
    if scene.table is None:
        return
    height = scene.table.height
    poses = [(f"blocks[{i}].position", b.position, b.quat, b.size) for i, b in enumerate(scene.blocks)]
    poses += [
        (f"tasks[{i}].place_position", t.place_position, t.place_quat, scene.block(t.block).size)
        for i, t in enumerate(scene.tasks)
    ]
    for path, position, quat, size in poses:
        lowest = _lowest_z(position, quat, size)
        if lowest < height - TABLE_TOLERANCE:
            raise fields.error(
                path,
                position.tolist(),
                f"a pose above the table (the block's lowest corner is at z = {lowest:.6g}, "
                f"below table.height = {height:g})",
            )


def obstacle_contains(obstacle: SphereObstacle | BoxObstacle, point: np.ndarray) -> bool:
    """Whether `point` lies strictly inside `obstacle`."""
    if isinstance(obstacle, SphereObstacle):
        return bool(np.linalg.norm(point - obstacle.center) < obstacle.radius)
    local = matrix_from_quat(obstacle.quat).T @ (point - obstacle.center)
    return bool(np.all(np.abs(local) < 0.5 * obstacle.size))


def _check_obstacles_clear(scene: Scene, fields: Fields) -> None:
    """No obstacle may hold a block's centre where the block starts or is placed: no plan could pick or place it
    there (a typo in a centre or radius, or a radius given as a diameter, say)."""
    points = [(f"blocks[{i}] ({b.name!r}) at its start position", b.position) for i, b in enumerate(scene.blocks)]
    points += [(f"tasks[{i}].place_position (block {t.block!r})", t.place_position) for i, t in enumerate(scene.tasks)]
    for k, obstacle in enumerate(scene.obstacles):
        for what, point in points:
            if obstacle_contains(obstacle, point):
                shape = "sphere" if isinstance(obstacle, SphereObstacle) else "box"
                raise fields.error(
                    f"obstacles[{k}].center",
                    obstacle.center.tolist(),
                    f"an obstacle clear of the blocks: this {shape} holds the centre of {what}, "
                    f"{np.round(point, 4).tolist()}; move or shrink the obstacle, or the block",
                )
