"""Run a benchmark suite: every scene with every K, each batch written to disk before the next starts."""

from __future__ import annotations

import dataclasses
import statistics
from collections.abc import Callable
from pathlib import Path

import jax
import jax.numpy as jnp
from tqdm import tqdm

from ..errors import JaxgraspError
from ..planner import PlanningProblem, PlanOptions, scene_options
from ..planner.batch import solve_starts
from ..planner.screening import Screening
from ..planner.starts import default_chunk
from ..scene import Scene
from . import records
from .suite import pad_obstacles
from .summary import write_summary

RESULTS = "results.jsonl"


@dataclasses.dataclass(frozen=True)
class BenchSettings:
    """One benchmark run's settings; `steps` None keeps each scene's own n."""

    starts: tuple[int, ...]
    seed: int = 0
    steps: int | None = None
    max_iterations: int | None = None
    repeats: int = 1  # timed solves per batch after compilation (the median is reported)
    # Untimed solves per batch before the timed ones: a program's first solve takes 2.6 to 11 times the later ones
    # (benchmarks/RESULTS.md, "The first solve after a compile"), which would otherwise be the reported time.
    warmup: int = 1
    chunk: int | None | str = "auto"  # starts vmapped together per device (planner.batch.solve_starts)
    # Solver settings that change results; None: the scene's own, or the device's default where it sets none
    # (planner.scene_options).
    line_search_trials: int | None = None  # top level's step sizes per line-search round
    motion_solver: str | None = None  # "banded" or "dense"
    motion_hessian: str | None = None  # "exact" or "gauss_newton"
    batch_loop: str | None = None  # "auto", "flat" or "nested"
    negative_curvature_stretch: float | None = None  # top level's steps along negative curvature
    # The flat loop's shares and widths (PlanOptions.system_share, lower_share, gather_widths) and the motion
    # level's gathered rows: they change the time, not the results.
    system_share: float | None = None
    lower_share: float | None = None
    gather_widths: int | None = None
    contact_rows: int | None = None  # the motion level's gathered Gauss-Newton rows (PlanOptions.contact_rows)
    screen: Screening | None = None  # screened multi-start (planner.screening); None: every start in full
    resume: bool = False

    def __post_init__(self):
        for name, least in (("repeats", 1), ("warmup", 0)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < least:
                raise JaxgraspError(f"bench {name} = {value!r}: expected an integer >= {least}")


def run_bench(
    scenes: list[Scene], settings: BenchSettings, out: Path, log: Callable[[str], None] = lambda _: None
) -> dict:
    """Solve every (scene, K) batch not already complete in `out/results.jsonl`; write and return the summary.

    Scenes are padded to one obstacle-sphere count, so scenes of the same layout share one compiled solve.
    """
    if not scenes:
        raise JaxgraspError("scenes: expected at least one scene")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / RESULTS
    if path.is_dir():
        raise JaxgraspError(f"{path} is a folder, where the results file goes; choose another --out")
    if path.exists() and path.stat().st_size and not settings.resume:
        raise JaxgraspError(f"{path} exists: pass --resume to continue it, or choose another --out")
    kept, dropped = records.complete_lines(path) if settings.resume else ([], False)
    if dropped:  # an interrupted batch: its lines are solved again, not duplicated
        records.rewrite(path, kept)
    devices = jax.devices()
    context = dict(
        dtype=str(jnp.result_type(float)),  # float64 with jax_enable_x64, else float32
        platform=devices[0].platform,
        device_kind=devices[0].device_kind,
        device_count=len(devices),
        seed=settings.seed,
        max_iterations=settings.max_iterations,
        chunk=default_chunk(devices) if settings.chunk == "auto" else settings.chunk,
        screen=None if settings.screen is None else str(settings.screen),
    )
    done = {records.batch_key(line) for line in kept}
    pad_to = max(len(s.obstacle_spheres()) for s in scenes)
    batches = [(scene, k) for scene in scenes for k in settings.starts]
    with tqdm(total=len(batches), desc="bench", unit="batch", disable=None) as bar:
        for scene in scenes:
            problem = None
            solver = solver_settings(scene, settings)
            for k in settings.starts:
                key = records.batch_key(dict(context, scene=scene.name, K=k, steps=scene.steps, **solver))
                if key not in done:
                    problem = problem or bench_problem(pad_obstacles(scene, pad_to), settings)
                    lines = _batch_lines(problem, scene, k, settings, context)
                    records.append_batch(path, lines)
                    kept += lines
                    n_ok, first = sum(line["success"] for line in lines), lines[0]
                    round_s = first["screen_round_s"]
                    screening = "" if round_s is None else f", {round_s:.3f} s screening"
                    log(
                        f"{scene.name} K={k}: {n_ok}/{k} succeeded, {first['wall_s']:.3f} s{screening} "
                        f"({first['time_per_start_s']:.4f} s per start), compile {first['compile_s']:.1f} s"
                    )
                bar.update()
    wanted = {
        records.batch_key(dict(context, scene=s.name, K=k, steps=s.steps, **solver_settings(s, settings)))
        for s, k in batches
    }
    lines = [line for line in kept if records.batch_key(line) in wanted]
    settings_out = dict(
        context, starts=list(settings.starts), steps=settings.steps, repeats=settings.repeats, warmup=settings.warmup
    )
    return write_summary(out, lines, settings_out)


SOLVER_SETTINGS = ("line_search_trials", "motion_solver", "motion_hessian", "batch_loop", "negative_curvature_stretch")
# Recorded in every line but no part of a batch's key: like `chunk`, they change how long a batch takes, not its plans.
LOOP_SETTINGS = ("system_share", "lower_share", "gather_widths", "contact_rows")


def _bench_options(scene: Scene, settings: BenchSettings) -> PlanOptions:
    """The scene's options (device defaults included) with the settings' overrides."""
    overrides = {name: getattr(settings, name) for name in (*SOLVER_SETTINGS, *LOOP_SETTINGS, "max_iterations")}
    return dataclasses.replace(scene_options(scene), **{k: v for k, v in overrides.items() if v is not None})


def solver_settings(scene: Scene, settings: BenchSettings) -> dict:
    """The solver settings a scene is benched with: the settings' where given, else the scene's options'."""
    options = _bench_options(scene, settings)
    return {name: getattr(options, name) for name in SOLVER_SETTINGS}


def bench_problem(scene: Scene, settings: BenchSettings) -> PlanningProblem:
    """The problem `jaxgrasp bench` solves for a scene: its solver table and the settings' overrides (the
    problem raises the tolerances to what the float precision can reach)."""
    return PlanningProblem(scene, dataclasses.replace(_bench_options(scene, settings), seed=settings.seed))


def _batch_lines(problem: PlanningProblem, scene: Scene, k: int, settings: BenchSettings, context: dict):
    # No more devices than starts: a padded copy of a start would only compete with the real ones.
    devices = jax.devices()[:k]

    def solve():
        return solve_starts(problem, k, devices=devices, chunk=settings.chunk, screen=settings.screen)

    solves = [solve() for _ in range(settings.warmup + settings.repeats)]
    first, runs = solves[0], solves[settings.warmup :]
    out = runs[0]
    timings = [run.solve_s for run in runs]
    wall = statistics.median(timings)
    rounds = [run.screen_round_s for run in runs]  # a screened batch's screening round alone; None unscreened
    round_s = None if rounds[0] is None else statistics.median(rounds)
    return [
        dict(
            scene=scene.name,
            start=i,
            K=k,
            objective=records.number(out.objective[i]),
            status=out.status[i],
            solver_status=out.solver_status[i],
            success=bool(out.success[i]),
            ik_max_mm=float(out.ik_position_error_mm[i].max(initial=0)),
            ik_max_deg=float(out.ik_angle_error_deg[i].max(initial=0)),
            min_clearance_m=records.number(out.min_clearance[i]),
            iterations=int(out.iterations[i]),
            grad_norm=records.number(out.grad_norm[i]),
            x_top=[float(v) for v in out.x_top[i]],
            wall_s=wall,
            time_per_start_s=wall / k,
            compile_s=first.compile_s,
            first_solve_s=first.solve_s,
            warmup=settings.warmup,
            solve_s_repeats=timings,
            screen_round_s=round_s,
            screen_round_s_repeats=None if round_s is None else rounds,
            steps=scene.steps,
            **dict(context, device_count=len(devices)),
            **{name: getattr(problem.options, name) for name in (*SOLVER_SETTINGS, *LOOP_SETTINGS)},
        )
        for i in range(k)
    ]
