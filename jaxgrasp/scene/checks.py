"""Cross-field checks of a scene: names, references between fields, the table."""

import numpy as np

from jaxgrasp.scene.fields import Fields, closest, scene_label
from jaxgrasp.scene.rotations import matrix_from_quat
from jaxgrasp.scene.types import Scene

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
