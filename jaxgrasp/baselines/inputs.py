"""Checked inputs shared by the baselines: the planning problem and a frozen top-level point."""

from __future__ import annotations

from pathlib import Path

import jax.numpy as jnp
import numpy as np

from ..errors import JaxgraspError
from ..planner import PlanningProblem, PlanOptions
from ..scene import Scene


def planning_problem(scene: Scene | str | Path, options: PlanOptions | None) -> PlanningProblem:
    """The problem of `scene` (a `Scene` or a TOML path) with `options` (None: the scene's `[solver]` table)."""
    if options is not None and not isinstance(options, PlanOptions):
        raise JaxgraspError(
            f"options: expected a PlanOptions (e.g. PlanOptions.from_dict({{...}})), got {type(options).__name__}"
        )
    if isinstance(scene, Path):
        scene = str(scene)
    if not isinstance(scene, Scene | str):
        raise JaxgraspError(f"scene: expected a Scene or the path of a scene file, got {type(scene).__name__}")
    return PlanningProblem(scene, options)


def top_variables(problem: PlanningProblem, x_top) -> jnp.ndarray:
    """`x_top` checked against the layout; None gives the block centres.

    The centre is x = y = theta = 0 for every grasp, with every handover pose at its initial guess (the
    handover entries are offsets from it, so zeros there too).
    """
    size = problem.layout.num_top
    if x_top is None:
        return jnp.zeros(size, problem.arrays.q_home.dtype)
    x = checked_array("x_top", x_top, (size,), "x, y, theta per grasp, then 6 per handover pose")
    return jnp.asarray(x, problem.arrays.q_home.dtype)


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
