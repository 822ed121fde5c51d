"""The tasks' schedule: feasibility checks and the keyframes each arm must reach.

A task's keyframes are its pick step, its handover steps and its place step. An arm holds the block
over the closed interval from the keyframe where it takes the block to the one where it lets go.
"""

import numpy as np

from jaxgrasp.errors import SceneError
from jaxgrasp.scene.fields import Fields, scene_label, show
from jaxgrasp.scene.types import Scene, Task

# The paper's plans use n = 12 to 50; past this the motion level's arrays and solve times grow out of any use.
MAX_STEPS = 1000


def check_timeline(scene: Scene) -> None:
    """Raise SceneError unless the schedule is feasible.

    Checks: every keyframe in 0..steps; pick < each handover < place, strictly increasing; no
    handover to the arm already holding the block; tasks on one block do not overlap (two arms hold
    a block at once only in a handover); an arm holds one block at a time, with distinct keyframe
    steps.
    """
    fields = Fields(scene_label(scene.source))
    for i, task in enumerate(scene.tasks):
        _check_task(fields, scene.steps, task, f"tasks[{i}]")
    _check_blocks(fields, scene)
    _check_arms_hold_one_block(fields, scene)


def _keyframes(task: Task) -> list[tuple[str, int]]:
    handovers = [(f"handovers[{k}].step", h.step) for k, h in enumerate(task.handovers)]
    return [("pick_step", task.pick_step), *handovers, ("place_step", task.place_step)]


def _check_task(fields: Fields, steps: int, task: Task, path: str) -> None:
    keyframes = _keyframes(task)
    for name, step in keyframes:
        if not 0 <= step <= steps:
            raise fields.error(f"{path}.{name}", step, f"an integer step in 0..steps ({steps})")
    for (before, earlier), (name, step) in zip(keyframes, keyframes[1:], strict=False):
        if step <= earlier:
            raise fields.error(f"{path}.{name}", step, f"a step after {before} ({earlier})")
    holder = task.arm
    for k, handover in enumerate(task.handovers):
        if handover.arm == holder:
            raise fields.error(
                f"{path}.handovers[{k}].arm",
                handover.arm,
                f"an arm other than {show(holder)}, which already holds the block at step {handover.step}",
            )
        holder = handover.arm


def _check_blocks(fields: Fields, scene: Scene) -> None:
    for block in scene.blocks:
        order = scene.tasks_of_block(block.name)
        for earlier, later in zip(order, order[1:], strict=False):
            first, second = scene.tasks[earlier], scene.tasks[later]
            if second.pick_step <= first.place_step:
                raise fields.error(
                    f"tasks[{later}].pick_step",
                    second.pick_step,
                    f"a step after {first.place_step}, when tasks[{earlier}] places block "
                    f"{show(block.name)} (it holds the block over steps {first.pick_step}.."
                    f"{first.place_step}; two arms hold one block at once only in a handover)",
                )


def _check_arms_hold_one_block(fields: Fields, scene: Scene) -> None:
    held: dict[str, list[tuple[int, int, int]]] = {}
    for i, task in enumerate(scene.tasks):
        for arm, start, end in task.holding_intervals():
            held.setdefault(arm, []).append((start, end, i))
    for arm, intervals in held.items():
        intervals.sort()
        for (start, end, i), (next_start, next_end, j) in zip(intervals, intervals[1:], strict=False):
            if next_start <= end:
                raise SceneError(
                    f"{fields.label}: tasks[{j}]: arm {show(arm)} holds block "
                    f"{show(scene.tasks[j].block)} over steps {next_start}..{next_end} while "
                    f"it holds {show(scene.tasks[i].block)} (tasks[{i}], steps {start}..{end}): "
                    f"expected one block per arm at a time, each arm's keyframes at distinct steps"
                )


def arm_events(scene: Scene) -> dict[str, list[tuple[int, str, int]]]:
    """Keyframes of each arm named in a task: arm -> [(step, kind, task index)], sorted by step.

    kind is "pick", "place", "give" (hands the block over) or "receive" (takes it in a handover).
    """
    events: dict[str, list[tuple[int, str, int]]] = {}
    for i, task in enumerate(scene.tasks):
        events.setdefault(task.arm, []).append((task.pick_step, "pick", i))
        holder = task.arm
        for handover in task.handovers:
            events[holder].append((handover.step, "give", i))
            events.setdefault(handover.arm, []).append((handover.step, "receive", i))
            holder = handover.arm
        events[task.placing_arm].append((task.place_step, "place", i))
    return {arm: sorted(arm_list) for arm, arm_list in events.items()}


def block_pose_at_pick(scene: Scene, task_index: int) -> tuple[np.ndarray, np.ndarray]:
    """(position (3,), quat (4,)) of the block when task `task_index` picks it.

    The block's initial pose for the first task on it; otherwise the place pose of the latest task
    on the same block that places it before this pick.
    """
    task = scene.tasks[task_index]
    earlier = [scene.tasks[i] for i in scene.tasks_of_block(task.block) if scene.tasks[i].place_step < task.pick_step]
    if earlier:
        last = max(earlier, key=lambda t: t.place_step)
        return last.place_position, last.place_quat
    block = scene.block(task.block)
    return block.position, block.quat
