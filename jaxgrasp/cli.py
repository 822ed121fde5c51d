"""The `jaxgrasp` command line: info, check, plan, render, bench."""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
import warnings
from pathlib import Path

from .errors import JaxgraspError, JaxgraspWarning


def _info(args) -> int:
    from .robots import load_robot

    robot = load_robot(args.robot)
    print(
        f"robot {robot.name}: {len(robot.arms)} arm(s), {robot.dof} planning joints, "
        f"{robot.num_spheres} collision spheres, {len(robot.self_pairs)} self-collision pairs"
    )
    for arm in robot.arms:
        base = ", ".join(f"{x:+.3f}" for x in arm.base)
        print(
            f"  arm {arm.name!r}: {arm.dof} joints, TCP site {arm.tcp_name!r}, "
            f"{len(robot.spheres_of_bodies(arm.chain_bodies))} spheres; the TCP stays within {arm.reach:.3f} m of "
            f"[{base}] m"
        )
        for name, j in zip(arm.joint_names, arm.q_indices, strict=True):
            print(f"    {name:24s} [{float(robot.q_min[j]):+.3f}, {float(robot.q_max[j]):+.3f}] rad")
    return 0


def _check(args) -> int:
    from .planner import solver_options
    from .scene import load_scene

    scene = load_scene(args.scene)
    solver_options(scene)
    print(
        f"scene {scene.name!r}: robot {scene.robot}, n = {scene.steps} steps, {len(scene.blocks)} block(s), "
        f"{len(scene.obstacles)} obstacle(s) ({len(scene.obstacle_spheres())} spheres), "
        f"table {f'at z = {scene.table.height:.3f}' if scene.table else 'none'}"
    )
    for i, task in enumerate(scene.tasks):
        hand = "".join(f", hand over to {h.arm} at {h.step}" for h in task.handovers)
        print(
            f"  task {i}: {task.arm} picks {task.block} at step {task.pick_step}{hand}, "
            f"placed at step {task.place_step}"
        )
    print("ok")
    return 0


def _check_ranges(*checks: tuple[str, int | None, int, int | None]) -> None:
    """(option, value, least, most) for each integer option; None values are not given."""
    for name, value, least, most in checks:
        if value is not None and not least <= value <= (most if most is not None else value):
            expected = f"integers >= {least}" if most is None else f"integers from {least} to {most}"
            raise JaxgraspError(f"{name} {value}: expected {expected}")


def _output_folder(path: str) -> Path:
    """`--out` as a folder that can be written, checked before any work (nothing is created yet)."""
    out = Path(path)
    existing = out
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise JaxgraspError(f"--out {path}: {existing} is a file, not a folder; pass a folder path")
    try:  # a real probe: os.access says yes for root, also where the file system refuses (/proc)
        os.rmdir(tempfile.mkdtemp(prefix=".jaxgrasp-probe-", dir=existing))
    except OSError as err:
        raise JaxgraspError(f"--out {path}: cannot write in {existing} ({err.strerror}); pass another folder") from None
    return out


def _make_folder(out: Path) -> None:
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise JaxgraspError(f"--out {out}: cannot create the folder ({err.strerror}); pass another folder") from None


def _screening(text: str | None):
    """`--screen ITERATIONS:KEEP[:MOTION]` as a `Screening` (None: every start solved in full)."""
    from .planner.screening import Screening

    return None if text is None else Screening.parse(text)


def _plan(args) -> int:
    import dataclasses

    from .planner.options import MAX_ITERATIONS

    _check_ranges(
        ("--starts", args.starts, 1, None),
        ("--max-iterations", args.max_iterations, 1, MAX_ITERATIONS),
        ("--seed", args.seed, 0, 2**31 - 1),
    )
    screen = _screening(args.screen)
    out = _output_folder(args.out)
    import jax

    _select_platform(jax, args.platform)
    if args.dtype == "float64":
        jax.config.update("jax_enable_x64", True)
    from .planner import PlanningProblem, solver_options
    from .scene import load_scene, with_steps

    scene = load_scene(args.scene)
    if args.steps is not None:
        scene = with_steps(scene, args.steps, "--steps")
    options = solver_options(scene)
    if args.max_iterations is not None:
        options = dataclasses.replace(options, max_iterations=args.max_iterations)
    if args.seed is not None:
        options = dataclasses.replace(options, seed=args.seed)
    _compilation_cache(jax, options.exact_hessian)
    problem = PlanningProblem(scene, options)
    print(
        f"planning {scene.name}: {problem.layout.num_top} grasp variables, {problem.layout.pose_size} keyframe "
        f"variables, {(scene.steps + 1) * problem.robot.dof} motion variables, {args.starts} start(s)"
    )
    result = problem.solve(starts=args.starts, screen=screen)
    h = result.history
    for i in range(len(h["objective"])):
        print(
            f"  iter {i:3d}  objective {h['objective'][i]:.6e}  |grad| {h['grad_norm'][i]:.3e}  "
            f"step {h['step_size'][i]:.3g}  inner {int(h['inner_iterations'][i])}"
        )
    print(
        f"status {result.status} after {result.iterations} iterations in {result.solve_time_s:.2f} s "
        f"(compiling took {result.compile_time_s:.1f} s before); IK max {result.ik_position_error_mm.max():.3f} mm / "
        f"{result.ik_angle_error_deg.max():.3f} deg; min clearance {1e3 * result.min_clearance:.1f} mm"
    )
    for g in result.grasps:
        print(
            f"  grasp task {g['task']} ({g['arm']} on {g['block']}): x {g['x']:+.4f} y {g['y']:+.4f} "
            f"theta {g['theta']:+.3f}{'' if g['inside'] else '  (outside the block side)'}"
        )
    for h in result.handovers:
        p, q = h["position"], h["quat"]
        print(
            f"  handover task {h['task']} ({h['block']} to {h['to_arm']} at step {h['step']}): position "
            f"[{p[0]:+.3f}, {p[1]:+.3f}, {p[2]:+.3f}] quat [{q[0]:+.3f}, {q[1]:+.3f}, {q[2]:+.3f}, {q[3]:+.3f}]"
        )
    _make_folder(out)
    from .viz.outputs import write_plan_outputs

    for path in write_plan_outputs(result, scene, out, render=not args.no_render):
        print(f"wrote {path}")
    return _plan_exit_code(result)


def _plan_exit_code(result) -> int:
    """0 for a plan a robot can run; 1 for one written only to be looked at (IK off target or in collision)."""
    from .planner.result import IK_ANGLE_TOLERANCE_DEG, IK_POSITION_TOLERANCE_MM, PENETRATION_TOLERANCE_M

    if result.feasible:
        return 0
    print(
        f"jaxgrasp: the plan is not feasible: IK up to {result.ik_position_error_mm.max():.3f} mm / "
        f"{result.ik_angle_error_deg.max():.3f} deg (at most {IK_POSITION_TOLERANCE_MM:g} mm / "
        f"{IK_ANGLE_TOLERANCE_DEG:g} deg), min clearance {1e3 * result.min_clearance:.2f} mm (at least "
        f"{-1e3 * PENETRATION_TOLERANCE_M:g} mm); written for inspection, exit code 1",
        file=sys.stderr,
    )
    return 1


def _render(args) -> int:
    out = _output_folder(args.out)
    import jax
    import numpy as np

    jax.config.update("jax_enable_x64", True)  # plan.json holds float64 numbers
    from .errors import PlanFileError, SceneError
    from .planner import PlanningProblem, PlanResult
    from .scene import load_scene, with_steps

    scene = load_scene(args.scene)
    plan = PlanResult.load_json(args.plan)
    if (plan.scene, plan.robot) != (scene.name, scene.robot):
        raise PlanFileError(
            f"{args.plan} is a plan of scene {plan.scene!r} ({plan.robot}), but {args.scene} is scene "
            f"{scene.name!r} ({scene.robot}); pass the scene file the plan was made from"
        )
    changed = "the scene file has changed since the plan was made, or it is another scene's plan"
    steps = len(plan.trajectory) - 1
    if steps != scene.steps:  # planned with --steps: the same rescaled timeline
        try:
            scene = with_steps(scene, steps)
        except SceneError:
            raise PlanFileError(
                f"{args.plan}: its trajectory has n = {steps} steps, which {args.scene} cannot be "
                f"rescaled to; {changed}"
            ) from None
    problem = PlanningProblem(scene)
    expected = dict(
        trajectory=(steps + 1, problem.robot.dof), x_top=(problem.layout.num_top,), x_pose=(problem.layout.pose_size,)
    )
    for name, shape in expected.items():
        if getattr(plan, name).shape != shape:
            raise PlanFileError(
                f"{args.plan}: {name} has shape {getattr(plan, name).shape}, the scene needs {shape}; {changed}"
            )
    plan_steps = sorted(k["step"] for k in plan.keyframes)
    scene_steps = sorted(k.step for k in problem.layout.keyframes)
    if plan_steps != scene_steps or tuple(plan.joint_names) != problem.robot.joint_names:
        what = "keyframe steps" if plan_steps != scene_steps else "joint names"
        raise PlanFileError(f"{args.plan}: its {what} differ from the scene's; {changed}")
    if not np.all(np.isfinite(plan.trajectory)):
        raise PlanFileError(
            f"{args.plan}: the trajectory has non-finite entries (status {plan.status}); nothing to show"
        )
    _make_folder(out)
    from .viz.outputs import write_plan_pictures

    for path in write_plan_pictures(plan, scene, out, problem=problem):
        print(f"wrote {path}")
    return 0


def _compilation_cache(jax, exact_hessian: bool = False) -> None:
    # Compiling a plan takes minutes on a small CPU; the persistent cache makes later runs of a scene with the
    # same structure start at once. JAXGRASP_CACHE_DIR="" turns it off.
    cache = os.environ.get("JAXGRASP_CACHE_DIR", str(Path.home() / ".cache" / "jaxgrasp" / "xla"))
    if not cache:
        return
    if exact_hessian and jax.default_backend() == "cpu":
        # XLA:CPU links the kernels of a cached executable recursively, one stack frame chain per kernel, on one
        # thread; the exact Hessian's program has so many that loading it back overflows that thread's stack (a
        # segfault in LLVM's RuntimeDyld, benchmarks/RESULTS.md) while compiling it afresh works.
        print(
            "jaxgrasp: note: exact_hessian = true on a CPU: the persistent compilation cache is off for this run "
            "(XLA crashes loading programs this large back from it), so it compiles in full",
            file=sys.stderr,
        )
        return
    jax.config.update("jax_compilation_cache_dir", cache)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)


def _host_devices(jax, requested: int | None) -> None:
    """As many CPU devices as `requested`, by default one per core (unless XLA_FLAGS sets a count).

    A CPU core solves one start at a time, so the starts use every core only when they are sharded over
    one device per core.
    """
    if requested is None and "xla_force_host_platform_device_count" in os.environ.get("XLA_FLAGS", ""):
        return
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    try:
        jax.config.update("jax_num_cpu_devices", requested or cores)
    except RuntimeError:  # JAX has already started in this process (a call from Python): its devices are fixed
        found = len(jax.devices("cpu"))
        if requested is not None and found != requested:
            raise JaxgraspError(
                f"--host-devices {requested}: JAX has already started here with {found} CPU device(s); "
                "run jaxgrasp bench in a new process"
            ) from None


def _select_platform(jax, platform: str | None) -> None:
    """JAX on `platform` ("cpu", "gpu"; None: JAX's choice), or one error saying what JAX found instead.

    Before anything touches a JAX backend: the platform cannot change once one has started."""
    if platform is not None:
        jax.config.update("jax_platforms", {"cpu": "cpu", "gpu": "cuda"}[platform])
    try:
        found = jax.devices()[0].platform
    except Exception as err:  # a backend that fails to start raises RuntimeError or a bare AssertionError
        found = f"none: {str(err).splitlines()[0]}" if str(err).strip() else "none"
    if platform is not None and found != platform:
        raise JaxgraspError(
            f"--platform {platform}: JAX has no {platform} device (found: {found}); for a GPU install "
            '"jax[cuda12]" on a machine with an NVIDIA GPU, or use --platform cpu'
        )


def _bench(args) -> int:
    from .planner.options import MAX_GATHER_WIDTHS, MAX_ITERATIONS, MAX_LINE_SEARCH_TRIALS
    from .scene.timeline import MAX_STEPS

    _check_ranges(
        ("--starts", min(args.starts), 1, None),
        ("--repeats", args.repeats, 1, None),
        ("--warmup", args.warmup, 0, None),
        ("--max-iterations", args.max_iterations, 1, MAX_ITERATIONS),
        ("--steps", args.steps, 4, MAX_STEPS),
        ("--seed", args.seed, 0, 2**31 - 1),
        ("--chunk", args.chunk, 0, None),
        ("--line-search-trials", args.line_search_trials, 1, MAX_LINE_SEARCH_TRIALS),
        ("--host-devices", args.host_devices, 1, None),
        ("--gather-widths", args.gather_widths, 1, MAX_GATHER_WIDTHS),
        ("--contact-rows", args.contact_rows, 0, MAX_ITERATIONS),
    )
    for flag, share in (("--system-share", args.system_share), ("--lower-share", args.lower_share)):
        if share is not None and not 0 < share <= 1:
            raise JaxgraspError(f"{flag} {share:g}: expected a number greater than 0, at most 1")
    stretch = args.negative_curvature_stretch
    if stretch is not None and not 1 <= stretch < math.inf:
        raise JaxgraspError(
            f"--negative-curvature-stretch {stretch:g}: "
            "expected a finite number of at least 1 (1: saddle-free Newton's)"
        )
    screen = _screening(args.screen)
    out = _output_folder(args.out)
    import jax

    # Before anything touches a JAX backend (loading a robot does): the CPU devices, the platform, the precision.
    _host_devices(jax, args.host_devices)
    _select_platform(jax, args.platform)
    jax.config.update("jax_enable_x64", args.dtype == "float64")
    from .bench import BenchSettings, load_suite, run_bench
    from .bench.suite import DEFAULT_SPECS
    from .bench.summary import report
    from .planner import solver_options
    from .scene import with_steps

    scenes = load_suite(args.scenes or list(DEFAULT_SPECS), args.seed, args.steps)
    if args.steps is not None:
        scenes = [with_steps(s, args.steps, "--steps") for s in scenes]
    _compilation_cache(jax, any(solver_options(s).exact_hessian for s in scenes))
    settings = BenchSettings(
        starts=tuple(dict.fromkeys(args.starts)),
        seed=args.seed,
        steps=args.steps,
        max_iterations=args.max_iterations,
        repeats=args.repeats,
        warmup=args.warmup,
        resume=args.resume,
        chunk="auto" if args.chunk is None else (args.chunk or None),
        line_search_trials=args.line_search_trials,
        motion_solver=args.motion_solver,
        motion_hessian=args.motion_hessian,
        batch_loop=args.batch_loop,
        negative_curvature_stretch=args.negative_curvature_stretch,
        system_share=args.system_share,
        lower_share=args.lower_share,
        gather_widths=args.gather_widths,
        contact_rows=args.contact_rows,
        screen=screen,
    )
    summary = run_bench(scenes, settings, out, log=print)
    print(report(summary))
    print(f"wrote {out / 'results.jsonl'}, {out / 'summary.csv'}, {out / 'summary.json'}")
    return 0


SCREEN_HELP = (
    "screened multi-start: every start runs ITERATIONS top-level iterations (0: ranked at its guess), then only the "
    "KEEP best go on to the full cap; a third number caps each trajectory's Newton iterations in that round "
    "(e.g. 3:2, 0:2 or 0:1:12; default: every start solved in full)"
)


def _screen_values_attached(argv: list[str]) -> list[str]:
    """`--screen -1:2` as `--screen=-1:2`: argparse reads a value starting with '-' as an option and says only
    "expected one argument", where `Screening.parse` names what is wrong with it."""
    out = []
    for token in argv:
        if out and out[-1] == "--screen" and token.startswith("-") and ":" in token:
            out[-1] = f"--screen={token}"
        else:
            out.append(token)
    return out


class _Parser(argparse.ArgumentParser):
    """Argument errors as one line and exit code 2, like every other user error."""

    def error(self, message):
        self.exit(2, f"jaxgrasp: error: {message}\n")


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    # Ours, about a setting the user can change, read as one line like the errors; any other keeps Python's form.
    if issubclass(category, JaxgraspWarning):
        print(f"jaxgrasp: warning: {message}", file=sys.stderr)
    else:
        (file or sys.stderr).write(warnings.formatwarning(message, category, filename, lineno, line))


def main(argv: list[str] | None = None) -> int:
    parser = _Parser(prog="jaxgrasp", description="Simultaneous grasp and motion planning.")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("info", help="print a robot's arms, joints, limits and collision spheres")
    p.add_argument("robot", help="ur5, yumi, or a path to an MJCF/URDF file")
    p.set_defaults(run=_info)
    p = sub.add_parser("check", help="validate a scene file and print a summary")
    p.add_argument("scene")
    p.set_defaults(run=_check)
    p = sub.add_parser("plan", help="plan a scene and write plan.json and pictures")
    p.add_argument("scene")
    p.add_argument("--out", default="out/plan", help="output folder (default out/plan)")
    p.add_argument("--starts", type=int, default=1, help="multi-start: initial guesses solved at once")
    p.add_argument("--steps", type=int, default=None, help="override the scene's number of time steps")
    p.add_argument("--max-iterations", type=int, default=None, help="top-level Newton iterations at most")
    p.add_argument("--seed", type=int, default=None, help="multi-start perturbations (default: the scene's, else 0)")
    p.add_argument("--dtype", choices=("float32", "float64"), default="float64")
    p.add_argument("--platform", choices=("cpu", "gpu"), default=None, help="default: JAX's choice")
    p.add_argument("--no-render", action="store_true", help="skip the MuJoCo pictures")
    p.add_argument("--screen", default=None, metavar="ITERATIONS:KEEP[:MOTION]", help=SCREEN_HELP)
    p.set_defaults(run=_plan)
    p = sub.add_parser("render", help="pictures of a saved plan.json, without planning again")
    p.add_argument("scene", help="the scene file the plan was made from")
    p.add_argument("plan", help="plan.json written by jaxgrasp plan")
    p.add_argument("--out", default="out/plan", help="output folder (default out/plan)")
    p.set_defaults(run=_render)
    p = sub.add_parser("bench", help="multi-start benchmark: K starts per scene, sharded over the devices")
    p.add_argument("--starts", type=int, nargs="+", default=[1, 4, 16], help="K: one batch per value (default 1 4 16)")
    p.add_argument(
        "--scenes", nargs="+", default=None, help="bundled scene names, random:N (N random UR5 tasks) or .toml paths"
    )
    p.add_argument("--steps", type=int, default=None, help="n for every scene (default: each scene's own; 32 random)")
    p.add_argument("--seed", type=int, default=0, help="random tasks and start perturbations")
    p.add_argument("--dtype", choices=("float32", "float64"), default="float64")
    p.add_argument("--platform", choices=("cpu", "gpu"), default=None, help="default: JAX's choice")
    p.add_argument("--out", default="out/bench", help="output folder (default out/bench)")
    p.add_argument("--resume", action="store_true", help="skip the batches already complete in OUT/results.jsonl")
    p.add_argument("--max-iterations", type=int, default=None, help="top-level Newton iterations at most")
    p.add_argument("--repeats", type=int, default=1, help="timed solves per batch after compilation (median)")
    p.add_argument(
        "--warmup", type=int, default=1, help="untimed solves per batch before the timed ones (a first solve is slower)"
    )
    p.add_argument(
        "--chunk",
        type=int,
        default=None,
        help="starts vmapped together per device; 0: all of them (default: all on a GPU, 1 on a CPU)",
    )
    p.add_argument(
        "--line-search-trials",
        type=int,
        default=None,
        help="top-level step sizes per line-search round (default: the scene's, else 1)",
    )
    p.add_argument(
        "--host-devices",
        type=int,
        default=None,
        help="CPU devices to shard the starts over (default: one per core)",
    )
    p.add_argument(
        "--motion-solver",
        choices=("banded", "dense"),
        default=None,
        help="motion level's Newton systems: block scans or one dense Cholesky "
        "(default: the scene's, else dense on a GPU, banded on a CPU)",
    )
    p.add_argument(
        "--motion-hessian",
        choices=("exact", "gauss_newton"),
        default=None,
        help="motion level's Newton steps: exact Hessian blocks where positive definite, else Gauss-Newton's "
        "(default: the scene's, else gauss_newton)",
    )
    p.add_argument(
        "--batch-loop",
        choices=("auto", "flat", "nested"),
        default=None,
        help="starts solved together: one flat loop, or vmapped nested loops in lockstep "
        "(auto: nested up to 16 starts, flat for more; default: the scene's, else auto on a GPU, nested on a CPU)",
    )
    p.add_argument(
        "--negative-curvature-stretch",
        type=float,
        default=None,
        help="top level: factor on the step along directions of negative curvature; 1: saddle-free Newton's "
        "(default: the scene's, else 1)",
    )
    p.add_argument(
        "--system-share",
        type=float,
        default=None,
        help="flat loop: top-level Newton systems per loop iteration, as a share of a group's starts "
        "(default: the scene's, else 0.125)",
    )
    p.add_argument(
        "--lower-share",
        type=float,
        default=None,
        help="flat loop: lower-level rounds per loop iteration, as a share of the lanes "
        "(default: the scene's, else 0.5)",
    )
    p.add_argument(
        "--gather-widths",
        type=int,
        default=None,
        help="flat loop: batch widths each shared piece is compiled at, each 8 times narrower than the one above; "
        "an iteration computes it at the narrowest that holds the starts needing it (default: the scene's, else 3)",
    )
    p.add_argument(
        "--contact-rows",
        type=int,
        default=None,
        help="motion level: Gauss-Newton rows gathered per step from the pairs in contact; 0: every pair's row "
        "(default: the scene's, else 64)",
    )
    p.add_argument("--screen", default=None, metavar="ITERATIONS:KEEP[:MOTION]", help=SCREEN_HELP)
    p.set_defaults(run=_bench)
    args = parser.parse_args(_screen_values_attached(sys.argv[1:] if argv is None else argv))
    try:
        with warnings.catch_warnings():
            warnings.showwarning = _show_warning
            return args.run(args)
    except JaxgraspError as err:
        print(f"jaxgrasp: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    os.environ.setdefault("MUJOCO_GL", "egl")
    sys.exit(main())
