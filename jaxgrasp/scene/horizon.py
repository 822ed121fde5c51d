"""Changing a scene's horizon: the number of steps, with its task events rescaled."""

from __future__ import annotations

import dataclasses

from jaxgrasp.errors import SceneError
from jaxgrasp.scene.timeline import check_timeline
from jaxgrasp.scene.types import Scene


def with_steps(scene: Scene, steps: int) -> Scene:
    """The scene with n = `steps`; pick, handover and place steps scale by steps / n, rounded.

    Raises SceneError if `steps` is not an integer >= 4 or the rounded events no longer form a valid timeline.
    """
    if isinstance(steps, bool) or not isinstance(steps, int) or steps < 4:
        raise SceneError(f"steps = {steps!r}: expected an integer >= 4")
    scale = steps / scene.steps
    tasks = []
    for task in scene.tasks:
        hand = tuple(dataclasses.replace(h, step=round(h.step * scale)) for h in task.handovers)
        tasks.append(
            dataclasses.replace(
                task, pick_step=round(task.pick_step * scale), place_step=round(task.place_step * scale), handovers=hand
            )
        )
    rescaled = dataclasses.replace(scene, steps=steps, tasks=tuple(tasks))
    check_timeline(rescaled)
    return rescaled
