"""Checked inputs shared by the baselines: a frozen top-level point."""

from __future__ import annotations

import jax.numpy as jnp

from ..planner import PlanningProblem
from ..planner.inputs import TOP_LAYOUT, checked_array


def top_variables(problem: PlanningProblem, x_top) -> jnp.ndarray:
    """`x_top` checked against the layout; None gives the block centres.

    The centre is x = y = theta = 0 for every grasp, with every handover pose at its initial guess (the
    handover entries are offsets from it, so zeros there too).
    """
    size = problem.layout.num_top
    if x_top is None:
        return jnp.zeros(size, problem.arrays.q_home.dtype)
    x = checked_array("x_top", x_top, (size,), TOP_LAYOUT)
    return jnp.asarray(x, problem.arrays.q_home.dtype)
