"""Changing a scene's horizon: the number of steps, with its task events rescaled."""

from __future__ import annotations

import dataclasses

from jaxgrasp.errors import SceneError
from jaxgrasp.scene.timeline import MAX_STEPS, check_timeline
from jaxgrasp.scene.types import Scene


def with_steps(scene: Scene, steps: int, name: str = "steps =") -> Scene:
    """The scene with n = `steps`; pick, handover and place steps scale by steps / n, rounded.

    Raises SceneError if `steps` is not an integer from 4 to MAX_STEPS or the rounded events no longer form a
    valid timeline; its message calls the value `name` (the CLI's "--steps").
    """
    if not isinstance(scene, Scene):
        raise SceneError(f"scene: expected a Scene (load_scene(path) reads a file), got {type(scene).__name__}")
    if isinstance(steps, bool) or not isinstance(steps, int) or not 4 <= steps <= MAX_STEPS:
        raise SceneError(f"{name} {steps!r}: expected an integer from 4 to {MAX_STEPS}")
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
    try:
        check_timeline(rescaled)
    except SceneError as err:  # the file is valid at its own n: the message blames the new one
        raise SceneError(
            f"{name} {steps}: the timeline rescaled from the scene's n = {scene.steps} is invalid ({err}); "
            "use more steps"
        ) from None
    return rescaled
