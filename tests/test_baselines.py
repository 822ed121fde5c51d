"""Baselines on the UR5 blocked-centre scene (paper Fig. 4): the fixed-grasp and sequential pipelines collide
or miss IK where the trilevel planner does not; the sequential keyframes are the pose level's at the centre
grasp; the penalty method decreases its objective plus penalty. One layout (one block, one obstacle sphere,
n = 12, the layout of tests/test_planner.py) so that each solve compiles once."""

import numpy as np
import pytest

from jaxgrasp import JaxgraspError, PlanningProblem, PlanOptions, SceneError
from jaxgrasp.baselines import fixed_grasp, penalty_method, penalty_terms, sequential
from jaxgrasp.scene import scene_from_dict

STEPS = 12
UP = [1.5707963268, 0.0, 0.0]  # block +y up: a top-down grasp


def blocked_center_scene():
    # A sphere just above the centre of the block at its place pose: a centre grasp puts the gripper into it.
    return scene_from_dict(
        dict(
            name="blocked",
            robot="ur5",
            steps=STEPS,
            table=dict(height=0.0),
            blocks=[dict(name="b", size=[0.118, 0.023, 0.016], position=[0.45, -0.25, 0.0115], rpy=UP)],
            obstacles=[dict(type="sphere", center=[0.45, 0.25, 0.075], radius=0.035)],
            tasks=[
                dict(
                    arm="arm",
                    block="b",
                    pick_step=0,
                    place_step=STEPS,
                    place_position=[0.45, 0.25, 0.0115],
                    place_rpy=UP,
                )
            ],
        )
    )


@pytest.fixture(scope="module")
def scene():
    return blocked_center_scene()


@pytest.fixture(scope="module")
def results(scene):
    return dict(
        planner=PlanningProblem(scene).solve(),
        fixed=fixed_grasp(scene),
        sequential=sequential(scene),
    )


def test_fixed_grasp_and_sequential_fail_where_the_planner_succeeds(results):
    for name in ("fixed", "sequential"):
        r = results[name]
        assert r.grasps[0]["x"] == r.grasps[0]["y"] == r.grasps[0]["theta"] == 0.0, name  # the block centre
        assert r.status == "infeasible", (name, r.status)
        assert r.min_clearance < 0 or r.ik_position_error_mm.max() > 1.0 or r.ik_angle_error_deg.max() > 1.0
    planner = results["planner"]
    assert planner.feasible and planner.status == "converged", (planner.status, planner.costs)
    assert planner.objective < results["fixed"].objective


def test_sequential_keyframes_are_the_pose_level_at_the_centre_grasp(results):
    # The fixed-grasp plan solves the pose level inside the trilevel solver at the centre grasp; the sequential
    # pipeline solves it alone. The pose objective does not read the trajectory, so the motion level then
    # sees the same keyframes and both pipelines give the same plan.
    fixed, seq = results["fixed"], results["sequential"]
    np.testing.assert_allclose(seq.x_pose, fixed.x_pose, atol=1e-8)
    np.testing.assert_allclose(seq.trajectory, fixed.trajectory, atol=1e-7)
    assert seq.objective == pytest.approx(fixed.objective, rel=1e-7)
    assert seq.solver_status == "converged"
    assert len(seq.history["objective"]) == 1 and seq.history["inner_iterations"][0] > 0
    assert seq.costs["collision"] > 0


def test_penalty_method_decreases_objective_plus_penalty(scene, results):
    result = penalty_method(scene, penalty_weight=1e-2, max_iterations=8)
    f = result.history["objective"] + result.history["penalty"]
    assert f.shape == (result.iterations + 1,) and result.iterations == 8
    assert np.all(np.isfinite(f)) and np.all(np.isfinite(result.trajectory))
    # Armijo steps: F never increases (up to rounding), and it falls by orders of magnitude from the start.
    assert np.all(np.diff(f) <= 1e-12 * f[:-1]), f
    assert f[-1] < 1e-2 * f[0], f
    problem = PlanningProblem(scene)
    top, penalty = penalty_terms(problem, result.x_top, result.x_pose, result.trajectory, 1e-2)
    assert top == pytest.approx(result.objective, rel=1e-9)
    assert penalty == pytest.approx(result.history["penalty"][-1], rel=1e-9)
    # The planner's lower levels are solved: its penalty vanishes (sec. VI-A's gap between the curves).
    planner = results["planner"]
    assert penalty_terms(problem, planner.x_top, planner.x_pose, planner.trajectory, 1e-2)[1] < 1e-9


def test_bad_inputs_raise_clear_errors(scene):
    with pytest.raises(JaxgraspError, match=r"x_top: expected shape \(3,\)"):
        fixed_grasp(scene, x_top=[0.0, 0.0])
    with pytest.raises(JaxgraspError, match="x_top: every entry must be finite"):
        sequential(scene, x_top=[np.nan, 0.0, 0.0])
    with pytest.raises(JaxgraspError, match="options: expected a PlanOptions"):
        sequential(scene, options={"max_iterations": 3})
    with pytest.raises(JaxgraspError, match="scene: expected a Scene or the path"):
        fixed_grasp(42)
    with pytest.raises(SceneError, match="no such scene file"):
        penalty_method("no/such/scene.toml")
    for bad in (0.0, -1.0, float("nan"), "1"):
        with pytest.raises(JaxgraspError, match="penalty_weight"):
            penalty_method(scene, penalty_weight=bad)
    with pytest.raises(JaxgraspError, match="max_iterations = 0: expected an integer from 1 to 10000"):
        penalty_method(scene, PlanOptions(), max_iterations=0)
    with pytest.raises(JaxgraspError, match=r"trajectory: expected shape \(13, 6\)"):
        penalty_terms(PlanningProblem(scene), np.zeros(3), np.zeros(12), np.zeros((12, 6)))
