"""Fixed-grasp baseline (paper Fig. 5): the grasps frozen, the keyframes and the motion still optimised."""

from __future__ import annotations

from pathlib import Path

from ..planner import PlanningProblem, PlanOptions, PlanResult
from ..scene import Scene
from .inputs import top_variables


def fixed_grasp(scene: Scene | str | Path, options: PlanOptions | None = None, x_top=None) -> PlanResult:
    """Plan with the top-level variables frozen at `x_top` (default: every grasp at its block's centre).

    The bilevel pose + motion problem of the trilevel planner: an infinite top-level tolerance stops the
    grasp level at its first point while the levels below are solved there (`tol_grasp` is traced, so this
    reuses the planner's compiled solve). For handovers the centre puts both holders' grippers at one place;
    pass `x_top` (e.g. `PlanningProblem(scene).x_top_init`) to freeze another grasp.

    Args:
        scene: a `Scene` or the path of a scene file.
        options: planner options (None: the scene's `[solver]` table); `tol_grasp` is overridden.
        x_top: `(num_top,)` grasps (x, y, theta each) then handover pose offsets (6 each).
    """
    problem = PlanningProblem(scene, options)
    frozen = PlanningProblem(problem.scene, problem.options.replace(tol_grasp=float("inf")))
    return frozen.solve(x_top0=top_variables(frozen, x_top))
