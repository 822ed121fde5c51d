"""Planner tests: exact total gradients against finite differences of the re-solved lower levels, the
blocked-centre scene, multi-start batching, and infeasible targets. All scenes here share one layout (one
block, one obstacle sphere, n = 12) so that the solve compiles once for the whole module."""

import dataclasses
import importlib
import types

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxgrasp import PlanningProblem, PlanOptions, PlanResult, Screening, Weights, replan
from jaxgrasp.errors import JaxgraspError
from jaxgrasp.multilevel import banded_to_dense
from jaxgrasp.planner import batch, starts, terms
from jaxgrasp.planner.aot import compiled
from jaxgrasp.planner.batch import _named_loop
from jaxgrasp.planner.screening import LOCKSTEP_MOTION_STEPS
from jaxgrasp.planner.solve import NESTED_GROUP_MAX, group_loop, home_pose
from jaxgrasp.scene import scene_from_dict

plan_module = importlib.import_module("jaxgrasp.planner.plan")  # the name `planner.plan` is the function

STEPS = 12
UP = [1.5707963268, 0.0, 0.0]  # block +y up: a top-down grasp


def ur5_scene(pick=(0.45, -0.25), place=(0.45, 0.25), obstacle=((0.75, 0.0, 0.10), 0.05), name="test"):
    return scene_from_dict(
        dict(
            name=name,
            robot="ur5",
            steps=STEPS,
            table=dict(height=0.0),
            blocks=[dict(name="b", size=[0.118, 0.023, 0.016], position=[*pick, 0.0115], rpy=UP)],
            obstacles=[dict(type="sphere", center=list(obstacle[0]), radius=obstacle[1])],
            tasks=[
                dict(arm="arm", block="b", pick_step=0, place_step=STEPS, place_position=[*place, 0.0115], place_rpy=UP)
            ],
        )
    )


def blocked_center_scene():
    # A sphere just above the centre of the block at its place pose: a centre grasp puts the gripper
    # into it, a grasp near one end of the block does not.
    return ur5_scene(obstacle=((0.45, 0.25, 0.075), 0.035), name="blocked")


TIGHT = PlanOptions().replace(tol_motion=1e-10, tol_pose=1e-10)


@pytest.fixture(scope="module")
def gradient_problem():
    return PlanningProblem(ur5_scene(pick=(0.42, -0.3), place=(0.5, 0.2)), TIGHT)


def test_total_gradient_matches_finite_differences_of_resolved_levels(gradient_problem):
    problem = gradient_problem
    rng = np.random.default_rng(0)
    for _ in range(2):
        x = problem.x_top_init + jnp.asarray(rng.uniform(-1, 1, 3) * np.array([0.03, 0.004, 0.2]))
        grad = np.asarray(problem.top_gradient(x))
        # Step 1e-5: the lower levels are solved to gradient norm 1e-10, so the re-solved objective carries
        # noise of about 1e-12; the central-difference truncation error is ~h^2 |f'''| ~ 1e-9.
        h = 1e-5
        fd = np.array(
            [(problem.top_objective(x + h * e) - problem.top_objective(x - h * e)) / (2 * h) for e in np.eye(3)]
        )
        assert np.linalg.norm(grad - fd) <= 1e-5 * np.linalg.norm(fd), (grad, fd)


def test_sensitivities_match_finite_differences(gradient_problem):
    problem = gradient_problem
    x = problem.x_top_init + jnp.array([0.02, 0.002, 0.1])
    at = problem.top_derivatives(x)
    h = 1e-5
    for i, e in enumerate(jnp.eye(3)):
        plus, minus = problem.top_derivatives(x + h * e), problem.top_derivatives(x - h * e)
        for name in ("motion", "pose"):
            fd = (np.asarray(getattr(plus, f"x_{name}")) - np.asarray(getattr(minus, f"x_{name}"))) / (2 * h)
            tangent = np.asarray(getattr(at, f"d_{name}"))[..., i]
            assert np.linalg.norm(tangent - fd) <= 1e-5 * max(np.linalg.norm(fd), 1e-3), name
    # The objective and gradient come from the same program as the ones the other tests check.
    np.testing.assert_allclose(at.objective, problem.top_objective(x))
    np.testing.assert_allclose(at.gradient, problem.top_gradient(x))


def test_warm_rederivatives_continue_the_plans_own_branch(gradient_problem):
    """Started from a plan's lower solutions, the re-solved objective is the plan's own, and near the plan its
    gradient matches central differences of re-solves started the same way."""
    problem = gradient_problem
    result = problem.solve()
    x = jnp.asarray(result.x_top)
    np.testing.assert_allclose(float(problem.top_objective(x, warm=result)), result.objective, rtol=1e-9)
    # The plan's grasp lies on the edge of its in-block region, where the penalty's curvature jumps from 0 to
    # 2e5 and central differences across it are off by ~1e5 h. A point a few millimetres inside avoids that.
    x = x - jnp.sign(x) * jnp.array([0.004, 0.001, 0.0])
    grad = np.asarray(problem.top_gradient(x, warm=result))
    h = 1e-5
    fd = np.array(
        [
            (problem.top_objective(x + h * e, warm=result) - problem.top_objective(x - h * e, warm=result)) / (2 * h)
            for e in np.eye(3)
        ]
    )
    assert np.linalg.norm(grad - fd) <= 1e-5 * np.linalg.norm(fd), (grad, fd)


def test_the_motion_levels_one_pass_gradients_and_blocks_are_their_autodiff_ones(gradient_problem):
    """The motion Newton systems take the gradient from the pass that gives their blocks: jax.grad's, with the
    exact Hessian's blocks (forward over reverse per step) or Gauss-Newton's (2 J^T J, 2 J^T r), each against the
    whole trajectory's autodiff, on trajectories that hit the table, the obstacle and joint limits."""
    problem = gradient_problem
    levels, params, arrays = problem.levels, (problem.arrays, problem.weights), problem.arrays
    uppers = (home_pose(problem.layout, arrays), problem.x_top_init)
    shape = arrays.pinned.shape
    objective = lambda v: levels.motion_objective(v.reshape(shape), (), uppers, params)  # noqa: E731
    quadratic_only = (arrays, dataclasses.replace(problem.weights, collision=0.0, limits=0.0))

    def residuals(v):
        q = terms.trajectory(arrays, v.reshape(shape), uppers[0])
        steps = jnp.arange(q.shape[0])
        return jax.vmap(lambda q_i, s: levels.motion_step_residuals(q_i, s, uppers[1], params))(q, steps).ravel()

    @jax.jit
    def gauss_newton_hessian(x0):  # of the quadratic terms plus the squared residuals linearised at x0
        quadratic = lambda v: levels.motion_objective(v.reshape(shape), (), uppers, quadratic_only)  # noqa: E731
        model = lambda v: quadratic(v) + jnp.sum(jnp.square(residuals(x0) + jax.jvp(residuals, (x0,), (v - x0,))[1]))  # noqa: E731
        return jax.hessian(model)(x0)

    # Jitted: the trajectory's Hessians op by op took minutes.
    gradient, hessian = jax.jit(jax.grad(objective)), jax.jit(jax.hessian(objective))
    terms_fn = jax.jit(levels.motion_newton_terms, static_argnums=3)
    rng = np.random.default_rng(0)
    for _ in range(2):
        x_motion = jnp.asarray(rng.uniform(-3.5, 3.5, shape))
        reference = gradient(x_motion.ravel()).reshape(shape)
        quadratic_gradient = levels.motion_newton_terms(x_motion, uppers, quadratic_only, False)[0]
        assert np.linalg.norm(reference - quadratic_gradient) > 1e-2 * np.linalg.norm(reference)  # residuals count
        hessians = {True: hessian(x_motion.ravel()), False: gauss_newton_hessian(x_motion.ravel())}
        assert np.linalg.norm(hessians[True] - hessians[False]) > 1e-3 * np.linalg.norm(hessians[True])
        for exact, expected in hessians.items():
            g, blocks = terms_fn(x_motion, uppers, params, exact)
            np.testing.assert_allclose(g, reference, rtol=1e-10, atol=1e-10 * np.max(np.abs(reference)))
            dense = banded_to_dense(blocks)
            np.testing.assert_allclose(dense, expected, rtol=1e-9, atol=1e-9 * np.max(np.abs(expected)))


@pytest.fixture(scope="module")
def blocked_results():
    problem = PlanningProblem(blocked_center_scene())
    # The grasp frozen at its initial guess (the block centre): an infinite top-level tolerance stops the
    # top level at once, while the pose and motion levels are still solved (a traced change: no recompile).
    frozen = PlanningProblem(blocked_center_scene(), PlanOptions().replace(tol_grasp=float("inf")))
    return problem.solve(), frozen.solve()


def test_a_saved_plan_loads_back_as_it_was(blocked_results, tmp_path):
    optimized, _ = blocked_results
    optimized.save_json(tmp_path / "plan.json")
    loaded = PlanResult.load_json(tmp_path / "plan.json")
    assert loaded.to_dict() == optimized.to_dict()
    for name in ("trajectory", "x_top", "x_pose", "clearance"):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(optimized, name))


def test_optimized_grasp_avoids_the_obstacle_that_blocks_the_centre_grasp(blocked_results):
    optimized, frozen = blocked_results
    # With the grasp frozen at the block centre the plan collides or misses IK...
    assert (
        frozen.min_clearance < 0 or frozen.ik_position_error_mm.max() > 1.0 or frozen.ik_angle_error_deg.max() > 1.0
    ), frozen.costs
    # ...while the optimized grasp moves along the block and the plan is clean.
    assert optimized.min_clearance >= 0, optimized.costs
    assert optimized.ik_position_error_mm.max() < 1.0
    assert optimized.ik_angle_error_deg.max() < 1.0
    assert abs(optimized.grasps[0]["x"]) > 0.02
    assert optimized.status == "converged", optimized.status
    assert np.all(np.isfinite(optimized.trajectory))
    # The second problem has the same layout and static options: it reuses the first one's executable.
    assert frozen.compile_time_s == 0


def test_replan_starts_from_the_previous_plan_and_reuses_its_executable(blocked_results):
    optimized, _ = blocked_results
    moved = ur5_scene(obstacle=((0.45, 0.255, 0.075), 0.035), name="blocked")  # the sphere moved 5 mm
    again = replan(optimized, moved)
    assert again.compile_time_s == 0  # cold and warm starts are one program
    assert again.status == "converged", again.status
    assert again.iterations < optimized.iterations
    assert abs(again.grasps[0]["x"] - optimized.grasps[0]["x"]) < 0.02


def test_options_that_name_the_loop_auto_picks_share_its_program(blocked_results):
    """One start runs the nested loop whether the options say "auto" or "nested": one compiled program."""
    from jaxgrasp.planner import aot

    programs = len(aot._EXECUTABLES)  # the blocked scene's solve: the CPU's defaults, which name "nested"
    auto = PlanningProblem(blocked_center_scene(), PlanOptions().replace(batch_loop="auto"))
    assert auto.static_options.batch_loop == "auto"
    assert auto.solve().compile_time_s == 0 and len(aot._EXECUTABLES) == programs


def collatz_steps(x):
    # A while-loop whose trip count depends on the start: vmapped lanes must not mix.
    return jax.lax.while_loop(
        lambda c: c[0] != 1, lambda c: (jnp.where(c[0] % 2 == 0, c[0] // 2, 3 * c[0] + 1), c[1] + 1), (x, 0)
    )[1]


COLLATZ_STARTS, COLLATZ_STEPS = np.array([1, 6, 7, 12, 27]), [0, 8, 16, 9, 111]


@pytest.mark.parametrize("chunk", [None, 1, 2, 5])
def test_map_starts_covers_every_start_in_order(chunk):
    # 5 starts in chunks of 2 leave a remainder of 1: vmapped lanes and sequential chunks give the same results.
    np.testing.assert_array_equal(starts.map_starts(jax.vmap(collatz_steps), COLLATZ_STARTS, chunk), COLLATZ_STEPS)


@pytest.mark.parametrize("group", [1, 2, 5])
def test_start_groups_cover_every_start_in_order(group):
    # 5 starts in groups of 2: the last group is one start and a copy of the first, whose result is dropped.
    groups = starts.split_groups((COLLATZ_STARTS,), group)
    assert {g[0].shape for g in groups} == {(group,)}  # one program for every run
    run = jax.jit(jax.vmap(collatz_steps))
    np.testing.assert_array_equal(starts.join_groups([run(*g) for g in groups], 5), COLLATZ_STEPS)


@pytest.mark.parametrize("count", [1, 5])
def test_vmap_starts_is_vmap_and_leaves_one_start_unbatched(count):
    # A batch of one start is solved by the unbatched function: its while loop keeps a scalar condition (vmap
    # would make it a reduction over the lanes), which is what spares tracing the batching rules.
    traced = jax.make_jaxpr(starts.vmap_starts(collatz_steps))(COLLATZ_STARTS[:count])
    (loop,) = [e for e in traced.jaxpr.eqns if e.primitive.name == "while"]
    assert (loop.params["cond_jaxpr"].jaxpr.invars[0].aval.shape == ()) == (count == 1)
    np.testing.assert_array_equal(starts.vmap_starts(collatz_steps)(COLLATZ_STARTS[:count]), COLLATZ_STEPS[:count])


def test_compiled_solves_multiply_float32_at_full_precision_and_are_reused():
    # On a GPU the default float32 precision is TF32, too coarse for the Newton systems.
    def scaled_product(scale, a, b):
        return scale * (a @ b)

    a = jnp.ones((3, 3), jnp.float32)
    executable, _ = compiled(scaled_product, (2.0,), (a, a))
    assert "operand_precision={highest,highest}" in executable.as_text()
    np.testing.assert_allclose(executable(a, a), 6.0)
    assert compiled(scaled_product, (2.0,), (a, a)) == (executable, 0.0)


def test_device_defaults_cpu_in_turn_banded_nested_gpu_batched_dense_auto_one_trial_on_both():
    cpu, gpu = jax.devices("cpu"), [types.SimpleNamespace(platform="gpu")]
    defaults = (starts.default_chunk, starts.default_motion_solver, starts.default_batch_loop)
    assert tuple(f(cpu) for f in defaults) == (1, "banded", "nested")
    assert tuple(f(gpu) for f in defaults) == (None, "dense", "auto")
    options = PlanningProblem(ur5_scene()).options  # the scene sets none: the CPU's
    assert (options.line_search_trials, options.motion_solver, options.batch_loop) == (1, "banded", "nested")


def test_auto_batch_loop_is_nested_for_a_small_group_and_flat_for_a_large_one():
    # A few starts pay more for the flat loop's bookkeeping than for lockstep; many starts the other way round.
    assert [group_loop("auto", group) for group in (1, NESTED_GROUP_MAX, NESTED_GROUP_MAX + 1, 1024)] == [
        "nested",
        "nested",
        "flat",
        "flat",
    ]
    assert (group_loop("nested", 1024), group_loop("flat", 1)) == ("nested", "flat")  # an explicit choice stays


def test_a_sharded_batch_names_the_loop_auto_picks_where_all_its_groups_pick_it():
    auto = PlanOptions().replace(batch_loop="auto")
    assert _named_loop(auto, 4, None).batch_loop == "nested"
    assert _named_loop(auto, 64, 32).batch_loop == "flat"  # two groups of 32
    assert _named_loop(auto, 40, 32).batch_loop == "auto"  # 32 starts flat, then 8 nested: the program picks
    assert _named_loop(auto.replace(batch_loop="flat"), 4, None).batch_loop == "flat"


def test_batched_starts_equal_single_solves_and_a_screened_start_continues_its_own_solve():
    problem = PlanningProblem(ur5_scene())
    guesses, _ = problem.start_guesses(4)
    singles = [problem.solve(x_top0=guesses[i : i + 1]) for i in range(4)]
    assert all(single.compile_time_s == 0 for single in singles[1:])  # the batch of one is compiled once
    # On a CPU the four starts run one after the other by the same one-start program: nothing to compile.
    batch = problem.solve(x_top0=guesses)
    assert batch.compile_time_s == 0
    np.testing.assert_array_equal(batch.starts["objectives"], [single.objective for single in singles])

    # Every start two top-level iterations (or none: ranked at their guesses), then the best one on to the cap
    # (warm): on a CPU both rounds are runs of the one-start program (the cap is a traced argument), so screening
    # compiles nothing either. A round whose trajectories are capped has a program of its own, and at the guesses
    # that program is an evaluation (`solve_group`'s `at_guesses`, no top-level loop); a cap of 30 stops none of these.
    for screen in (Screening(2, keep=1), Screening(0, keep=1), Screening(0, keep=1, motion_iterations=30)):
        iterations = screen.iterations
        screened = problem.solve(x_top0=guesses, screen=screen)
        assert (screened.compile_time_s > 0) == (screen.motion_iterations is not None)
        statuses = screened.starts["statuses"]
        (kept,) = [i for i, s in enumerate(statuses) if s != "screened_out"]
        assert screened.starts["best"] == kept and sum(s == "screened_out" for s in statuses) == 3
        # Each batched start is its single solve: the screened-out ones stopped where theirs was after screening.
        after_screening = [single.history["objective"][min(iterations, single.iterations)] for single in singles]
        for i in set(range(4)) - {kept}:
            np.testing.assert_allclose(screened.starts["objectives"][i], after_screening[i], rtol=1e-9)
        # The kept one was the best there, and, continued from its grasp, keyframes and trajectory, it takes the
        # steps of its uninterrupted solve.
        assert after_screening[kept] <= min(after_screening) * (1 + 1e-9)
        alone = singles[kept]
        assert (screened.iterations, screened.status) == (alone.iterations, alone.status)
        np.testing.assert_allclose(screened.objective, alone.objective, rtol=1e-9)
        # The continuation re-solves the levels below at its first point, from their solutions there: the same
        # solutions within the lower tolerances, which moves the objective's ninth digit.
        np.testing.assert_allclose(screened.history["objective"], alone.history["objective"], rtol=1e-8)
        # The screening round stops without a Newton system at its cap; the continuation's gradient fills that entry.
        np.testing.assert_allclose(screened.history["grad_norm"], alone.history["grad_norm"], rtol=1e-5)
        np.testing.assert_allclose(screened.trajectory, alone.trajectory, atol=1e-7)


def test_a_screening_rounds_trajectory_cap_and_evaluation_are_compiled_into_its_own_program_only(monkeypatch):
    # Both ways a screened solve compiles (a plan's one-start program, the bench's sharded one) build the round's
    # program with the cap and every other with the options' own, and a round at the guesses that has a program
    # of its own as an evaluation. Compiling is faked: this checks the options each program is built from, not a
    # solve (the GPU bench and screen_motion_caps.py measure those).
    problem = PlanningProblem(ur5_scene())
    built = []

    def fake_compiled(fn, static, args):
        built.append((static[1].max_motion_iterations, static[-1]))  # the cap, and whether it evaluates at the guesses
        return object(), 0.0

    for module in (plan_module, batch):
        monkeypatch.setattr(module, "compiled", fake_compiled)
    start = batch._cold(problem, *problem.start_guesses(2))
    problem._prepare(0, start, 8)
    problem._prepare(0, start)  # on a CPU an uncapped round at the guesses runs the one-start program
    problem._prepare(None, start)
    batch._prepare(problem, 0, jax.devices()[:1], 1, start, 8)
    batch._prepare(problem, 0, jax.devices()[:1], 1, start)  # the bench's rounds are sharded: programs of their own
    batch._prepare(problem, None, jax.devices()[:1], 1, start)
    # Starts vmapped together (chunk None) are evaluated in lockstep: where they would run the flat loop, only with
    # trajectories capped short; nested loops run in lockstep anyway.
    flat = PlanningProblem(ur5_scene(), dataclasses.replace(problem.options, batch_loop="flat"))
    for vmapped, cap in ((flat, LOCKSTEP_MOTION_STEPS), (flat, LOCKSTEP_MOTION_STEPS + 1), (problem, 9)):
        batch._prepare(vmapped, 0, jax.devices()[:1], None, start, cap)
    lockstep = [(LOCKSTEP_MOTION_STEPS, True), (LOCKSTEP_MOTION_STEPS + 1, False), (9, True)]
    assert built == [(8, True), (40, False), (40, False), (8, True), (40, True), (40, False), *lockstep]


def test_keyframes_solved_from_home_reach_grasps_all_over_the_block():
    # Grasps frozen (the same executable as the blocked scene's frozen plan). With unbounded keyframe Newton
    # steps (max_pose_step = inf) the place keyframe's wrist ran from home into its joint limit for each of
    # these grasps, 25-29 mm off its target.
    frozen = PlanningProblem(ur5_scene(), PlanOptions().replace(tol_grasp=float("inf")))
    for grasp in ((0.047, 0.0095, -0.0247), (0.01, 0.004, 0.035), (-0.035, 0.003, 0.118)):
        result = frozen.solve(x_top0=jnp.asarray(grasp))
        assert result.ik_position_error_mm.max() < 1.0, (grasp, result.ik_position_error_mm)
        assert result.ik_angle_error_deg.max() < 1.0, (grasp, result.ik_angle_error_deg)


def test_out_of_reach_target_is_infeasible_not_an_exception():
    # 1.114 m from the arm's base: inside the bound that `check_arms` refuses beyond (the TCP's 1.057 m reach
    # plus the block's half diagonal, 1.118 m), past what the arm reaches with the gripper pointing down (a block
    # at 1.04 m is still reached), so only the solve can tell.
    result = PlanningProblem(ur5_scene(place=(1.07, 0.3))).solve()
    assert result.status == "infeasible"
    assert np.all(np.isfinite(result.trajectory))
    assert result.ik_position_error_mm.max() > 1.0


@pytest.fixture(scope="module")
def problem():
    return PlanningProblem(ur5_scene())


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda p: p.solve(starts=0), "starts = 0: expected an integer >= 1"),
        (lambda p: p.solve(starts=True), "starts = True: expected an integer >= 1"),
        (lambda p: p.solve(starts=2.5), "starts = 2.5: expected an integer >= 1"),
        (lambda p: p.solve(starts=4, x_top0=np.zeros(3)), "starts = 4 and x_top0: pass one way of starting"),
        (lambda p: p.solve(x_top0=np.zeros(5)), "x_top0: expected shape (1, 3) (x, y, theta per grasp"),
        (lambda p: p.solve(x_top0=[[np.nan, 0, 0]]), "x_top0: every entry must be finite"),
        (lambda p: p.solve(x_top0="abc"), "x_top0: expected numbers, got str"),
        (lambda p: p.solve(screen="3:2"), "screen = '3:2': expected a Screening"),
        (lambda p: p.solve(warm="plan.json"), "warm: expected a PlanResult"),
        (lambda p: p.top_gradient(np.zeros(4)), "x_top: expected shape (3,)"),
        (lambda p: PlanningProblem(123), "scene: expected a Scene or the path of a scene file, got int"),
        (lambda p: PlanningProblem(p.scene, {}), "options: expected a PlanOptions"),
        (lambda p: PlanningProblem(ur5_scene(place=(1.6, 0.3))), "tasks[0].place_position = [1.6, 0.3, 0.0115]: "),
        (lambda p: p.options.replace(smooth=-1), "PlanOptions.smooth = -1: expected a non-negative number"),
        (lambda p: p.options.replace(max_iteration=3), "PlanOptions.max_iteration: unknown solver option (did you"),
        (lambda p: p.options.replace(motion_solver="qr"), 'PlanOptions.motion_solver = "qr": expected "banded"'),
        (
            lambda p: p.options.replace(motion_hessian="bfgs"),
            'PlanOptions.motion_hessian = "bfgs": expected "exact" or "gauss_newton"',
        ),
        (lambda p: p.options.replace(weights=3), "PlanOptions.weights: expected a Weights, got int"),
        (lambda p: PlanOptions(max_iterations=-5), "PlanOptions.max_iterations = -5: expected an integer from 0 to"),
        (lambda p: Screening(3, 0), "screening keep = 0: expected an integer >= 1"),
        (
            lambda p: PlanningProblem(p.scene, PlanOptions(weights=Weights(collision=-1.0))),
            "options.weights.collision = -1.0: expected a non-negative number",
        ),
    ],
)
def test_bad_api_inputs_raise_one_clear_error_before_compiling(problem, call, message):
    with pytest.raises(JaxgraspError) as error:
        call(problem)
    assert message in str(error.value)
    assert error.value.__cause__ is None


def test_a_warm_plan_of_another_layout_is_refused():
    from jaxgrasp.planner.inputs import checked_warm

    result = PlanResult.__new__(PlanResult)  # only the fields checked_warm reads
    result.x_top, result.x_pose, result.trajectory, result.status = np.zeros(3), np.zeros(12), np.zeros((9, 6)), "x"
    with pytest.raises(JaxgraspError, match=r"its trajectory has shape \(9, 6\), this problem needs \(13, 6\)"):
        checked_warm(result, 3, 12, (13, 6))
