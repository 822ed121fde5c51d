"""Checks of what a caller passes to a planning problem: each bad value is one JaxgraspError naming it."""

from __future__ import annotations

import numbers
from pathlib import Path

import numpy as np

from ..errors import JaxgraspError
from ..scene import Scene, check_scene, load_scene
from .options import PlanOptions, check_weights
from .result import PlanResult
from .screening import Screening

TOP_LAYOUT = "x, y, theta per grasp, then 6 per handover pose"


def checked_array(name: str, value, shape: tuple[int, ...], layout: str = "") -> np.ndarray:
    """`value` as a finite float array of `shape`, or a JaxgraspError naming `name`."""
    try:
        x = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise JaxgraspError(f"{name}: expected numbers, got {type(value).__name__}") from None
    if x.shape != shape:
        what = f" ({layout})" if layout else ""
        raise JaxgraspError(f"{name}: expected shape {shape}{what}, got {x.shape}")
    if not np.all(np.isfinite(x)):
        raise JaxgraspError(f"{name}: every entry must be finite")
    return x


def checked_top_starts(x_top0, num_top: int) -> np.ndarray:
    """Given initial grasps, `(num_top,)` for one start or `(K, num_top)` for K, as a finite `(K, num_top)` array."""
    try:
        x = np.asarray(x_top0, dtype=float)
    except (TypeError, ValueError):
        raise JaxgraspError(f"x_top0: expected numbers, got {type(x_top0).__name__}") from None
    x = x[None] if x.ndim == 1 else x
    return checked_array("x_top0", x, (max(len(x), 1), num_top) if x.ndim == 2 else (num_top,), TOP_LAYOUT)


def checked_scene(scene) -> Scene:
    """A `Scene`, checked as `load_scene` checks a file (names, references, obstacles clear of the blocks, the
    timeline, arm names and reach), or the path of a scene file, loaded."""
    if isinstance(scene, str | Path):
        return load_scene(scene)
    if not isinstance(scene, Scene):
        raise JaxgraspError(f"scene: expected a Scene or the path of a scene file, got {type(scene).__name__}")
    # A Scene built in Python has not met its robot yet (scene_from_dict), and one changed with
    # dataclasses.replace (an obstacle moved, a target changed) has not been checked at all.
    check_scene(scene)
    return scene


def checked_options(options) -> PlanOptions | None:
    if options is not None and not isinstance(options, PlanOptions):
        raise JaxgraspError(
            f"options: expected a PlanOptions (e.g. PlanOptions.from_dict({{...}})), got {type(options).__name__}"
        )
    if options is not None:
        check_weights(options.weights)
    return options


def checked_starts(starts) -> int:
    if isinstance(starts, bool) or not isinstance(starts, numbers.Integral) or starts < 1:
        raise JaxgraspError(f"starts = {starts!r}: expected an integer >= 1")
    return int(starts)


def checked_screen(screen) -> Screening | None:
    if screen is not None and not isinstance(screen, Screening):
        raise JaxgraspError(
            f"screen = {screen!r}: expected a Screening (e.g. Screening(iterations=3, keep=2), or "
            'Screening.parse("3:2"))'
        )
    return screen


def checked_warm(warm, num_top: int, pose_size: int, trajectory_shape: tuple[int, int]) -> PlanResult | None:
    """A previous plan to start from, its arrays checked against the problem's layout."""
    if warm is None:
        return None
    if not isinstance(warm, PlanResult):
        raise JaxgraspError(
            f"warm: expected a PlanResult (a solve's result, or PlanResult.load_json(path)), got {type(warm).__name__}"
        )
    fits = "warm: a plan of another scene layout (other tasks, robot or steps) cannot start this one"
    for name, shape in (("x_top", (num_top,)), ("x_pose", (pose_size,)), ("trajectory", trajectory_shape)):
        value = np.asarray(getattr(warm, name))
        if value.shape != shape:
            raise JaxgraspError(f"{fits}: its {name} has shape {value.shape}, this problem needs {shape}")
        if not np.all(np.isfinite(value)):
            raise JaxgraspError(f"warm: its {name} has non-finite entries (status {warm.status}); start cold instead")
    return warm
