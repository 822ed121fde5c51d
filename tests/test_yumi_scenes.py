"""The paper's dual-arm scenes plan to feasible, converged solutions (small n), and the handover pose is the
optimizer's: moving the place target moves it.

Each scene is a separate compilation of the nested solve plus a solve of minutes on a 2-core machine (the
pyramid alone took 488 s, more than the CI budget leaves), so these run with `JAXGRASP_SLOW_TESTS=1` (or
`make test-slow`), not in the default suite.
"""

import os
from pathlib import Path

import numpy as np
import pytest

from jaxgrasp import PlanningProblem, load_scene
from jaxgrasp.scene import scene_from_dict, with_steps

SCENES = Path(__file__).resolve().parent.parent / "assets" / "scenes"
SLOW = pytest.mark.skipif(not os.environ.get("JAXGRASP_SLOW_TESTS"), reason="set JAXGRASP_SLOW_TESTS=1")
UP = [1.5707963268, 0.0, 0.0]


def assert_paper_quality(problem: PlanningProblem, result, converged: bool = True):
    if converged:
        assert result.status == "converged", (result.status, result.costs)
    assert result.ik_position_error_mm.max() < 1.0
    assert result.ik_angle_error_deg.max() < 1.0
    assert result.min_clearance >= 0.0, result.costs
    half = np.asarray(problem.arrays.block_half)
    for g, h in zip(result.grasps, half, strict=True):
        assert abs(g["x"]) <= h[0] and abs(g["y"]) <= h[1], g
    assert np.all(np.isfinite(result.trajectory))


@pytest.mark.parametrize(
    "name, steps",
    [
        pytest.param("yumi_pyramid", 12, marks=SLOW),
        # Its own n = 30: rescaled to 12, one step would remain between a place and the next pick.
        pytest.param("yumi_triple_truss", None, marks=SLOW),
        pytest.param("yumi_truss_handover", 12, marks=SLOW),
        pytest.param("yumi_flip", 12, marks=SLOW),
    ],
)
def test_bundled_scene_converges(name, steps):
    scene = load_scene(SCENES / f"{name}.toml")
    problem = PlanningProblem(scene if steps is None else with_steps(scene, steps))
    assert_paper_quality(problem, problem.solve())


def handover_scene(place_y: float):
    """The right arm picks a block, hands it to the left arm at step 5, which places it at `place_y`."""
    return scene_from_dict(
        dict(
            name="handover",
            robot="yumi",
            steps=10,
            table=dict(height=0.0),
            blocks=[dict(name="b", size=[0.118, 0.023, 0.016], position=[0.4, -0.3, 0.0115], rpy=UP)],
            tasks=[
                dict(
                    arm="right",
                    block="b",
                    pick_step=0,
                    handovers=[dict(step=5, arm="left")],
                    place_step=10,
                    place_position=[0.4, place_y, 0.0115],
                    place_rpy=UP,
                )
            ],
            solver=dict(smooth=0.01, slow=0.01, rest=1.0, objective_rtol=1e-5),
        )
    )


@SLOW
def test_moving_the_place_target_moves_the_handover_pose():
    near, far = (PlanningProblem(handover_scene(y)) for y in (0.2, 0.35))
    assert near.layout == far.layout  # one compiled solve for both
    results = [p.solve() for p in (near, far)]
    for problem, result in zip((near, far), results, strict=True):
        # Handover top levels still end at the iteration cap (benchmarks/RESULTS.md): feasible, not converged.
        assert_paper_quality(problem, result, converged=False)
    (h_near,), (h_far,) = (r.handovers for r in results)
    shift = np.asarray(h_far["position"]) - np.asarray(h_near["position"])
    # The handover moves towards the farther target (+y), by a clear margin.
    assert shift[1] > 0.005, shift
