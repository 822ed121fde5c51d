"""`jaxgrasp bench`: the results files, resuming, a killed run, argument errors, the random suite, float32
tolerances, and the same results sharded over 4 CPU devices (the flat loop per device) as on one (solved in turn,
nested loops).

Every solve here is one layout (random UR5 tasks at n = 8, obstacles padded) with K = 4 and two top-level
iterations, so the in-process solve compiles once. The 4-device run is a subprocess (the device count is
fixed when JAX starts); it is started before the in-process run so that the two compilations overlap.
"""

import csv
import json
import os
import subprocess
import sys
import types

import jax
import numpy as np
import pytest

from jaxgrasp.bench import load_suite, random_task, records, runner
from jaxgrasp.bench.suite import MAX_ITERATIONS, MAX_OBSTACLES, REACH, SCENES, pad_obstacles
from jaxgrasp.bench.summary import batch_rows, totals
from jaxgrasp.cli import main
from jaxgrasp.errors import JaxgraspError
from jaxgrasp.planner import PlanningProblem, Weights
from jaxgrasp.planner.precision import reachable_tolerances
from jaxgrasp.planner.result import STATUS_NAMES

K = 4
CLI = [sys.executable, "-m", "jaxgrasp.cli"]
# The bundled pick-and-place with the top level stopped at its initial point (a traced tolerance): a scene of
# the random tasks' layout whose starts succeed after the lower levels' solve.
EASY = (SCENES / "ur5_pick_place.toml").read_text().replace('name = "ur5_pick_place"', 'name = "easy"')
EASY = EASY.replace("[solver]\n", "[solver]\ntol_grasp = 1e9\n")


def _exit_code(argv) -> int:
    try:
        return main(argv)
    except SystemExit as exit_:  # argparse errors
        return exit_.code


def _lines(out):
    return [json.loads(text) for text in (out / "results.jsonl").read_text().splitlines()]


@pytest.fixture(scope="module")
def args(tmp_path_factory):
    easy = tmp_path_factory.mktemp("scenes") / "easy.toml"
    easy.write_text(EASY)
    return ["bench", "--scenes", "random:1", str(easy), "--steps", "8", "--starts", str(K), "--max-iterations", "2"]


@pytest.fixture(scope="module")
def sharded(args, tmp_path_factory):
    out = tmp_path_factory.mktemp("sharded")
    flags = os.environ.get("XLA_FLAGS", "") + " --xla_force_host_platform_device_count=4"  # keeps conftest's
    with (out / "log.txt").open("w") as log:
        proc = subprocess.Popen(
            # Each shard's starts by the flat loop; the reference solves them one by one in nested loops. One width
            # per gathered piece keeps the compile short (tests/test_multilevel.py covers the widths).
            [*CLI, *args, "--platform", "cpu", "--chunk", "0", "--batch-loop", "flat", "--gather-widths", "1"]
            + ["--out", str(out)],
            env=dict(os.environ, XLA_FLAGS=flags, JAXGRASP_CACHE_DIR=""),
            stdout=log,
            stderr=subprocess.STDOUT,
        )
    yield proc, out
    if proc.poll() is None:
        proc.kill()
        proc.wait()


@pytest.fixture(scope="module")
def unsharded(args, sharded, tmp_path_factory):
    out = tmp_path_factory.mktemp("unsharded")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("JAXGRASP_CACHE_DIR", "")
        assert main([*args, "--host-devices", "1", "--out", str(out)]) == 0
    return out


def test_results_lines_and_summaries_parse(unsharded):
    lines = _lines(unsharded)
    scenes = ("random_000", "easy")
    assert [(line["scene"], line["start"]) for line in lines] == [(n, s) for n in scenes for s in range(K)]
    for line in lines:
        assert line["K"] == K and line["steps"] == 8 and line["dtype"] == "float64"
        assert line["platform"] == "cpu" and line["device_count"] == 1 and line["device_kind"]
        # The CPU defaults: every extra trial costs there, and the banded scans do the least work.
        settings = ("line_search_trials", "motion_solver", "motion_hessian", "batch_loop", "negative_curvature_stretch")
        assert tuple(line[s] for s in settings) == (1, "banded", "gauss_newton", "nested", 1.0)
        # the flat loop's, recorded regardless
        assert (line["system_share"], line["lower_share"], line["gather_widths"]) == (0.125, 0.5, 3)
        assert line["success"] == (line["status"] == "converged")
        assert line["status"] in {line["solver_status"], "infeasible"}
        assert line["solver_status"] in set(STATUS_NAMES.values()) - {"nonfinite"}
        assert np.isfinite(line["objective"]) and 0 <= line["iterations"] <= 2
        assert line["time_per_start_s"] == pytest.approx(line["wall_s"] / K)
        assert line["compile_s"] >= 0 and line["ik_max_mm"] >= 0
        # One untimed solve first (the default warm-up), then the timed one the wall time is.
        assert line["warmup"] == 1 and line["first_solve_s"] > 0 and line["solve_s_repeats"] == [line["wall_s"]]
        assert line["screen_round_s"] is None and line["screen_round_s_repeats"] is None  # unscreened
    # The second scene reuses the first one's compiled solve (same layout, obstacles padded).
    assert lines[0]["compile_s"] > 0 and lines[-1]["compile_s"] == 0
    with (unsharded / "summary.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [(r["scene"], r["K"]) for r in rows] == [("random_000", "4"), ("easy", "4")]
    assert any(line["success"] for line in lines[K:])  # the easy scene
    for r, scene in zip(rows, ("random_000", "easy"), strict=True):
        group = [line for line in lines if line["scene"] == scene]
        assert float(r["success_rate"]) == sum(line["success"] for line in group) / K
        assert float(r["median_objective"]) == pytest.approx(np.median([line["objective"] for line in group]))
        best = min((line["objective"] for line in group if line["success"]), default=None)
        assert r["best_objective"] == ("" if best is None else str(best)) == r[f"best_of_{K}"]
        assert r["best_of_16"] == ""  # more than K starts: not measured
    summary = json.loads((unsharded / "summary.json").read_text())
    assert summary["settings"]["dtype"] == "float64"
    assert set(summary["totals"]["by_K"]) == {str(K)} and set(summary["totals"]["best_of_k"]) == {"1", "4"}
    slowest = max(rows, key=lambda r: float(r["wall_s"]))
    by_k = summary["totals"]["by_K"][str(K)]
    assert (by_k["slowest_scene"], by_k["max_wall_s"]) == (slowest["scene"], pytest.approx(float(slowest["wall_s"])))


def test_bench_settings_refuse_no_timed_solve_and_a_negative_warmup():
    for change, message in (
        ({"repeats": 0}, "bench repeats = 0: expected an integer >= 1"),
        ({"warmup": -1}, "bench warmup = -1: expected an integer >= 0"),
    ):
        with pytest.raises(JaxgraspError, match=message):
            runner.BenchSettings((K,), **change)


def test_resume_skips_complete_batches(args, unsharded, monkeypatch):
    calls = []
    monkeypatch.setattr(runner, "solve_starts", lambda *a, **o: calls.append(a))
    monkeypatch.setenv("JAXGRASP_CACHE_DIR", "")
    assert main([*args, "--out", str(unsharded), "--resume"]) == 0
    assert calls == [] and len(_lines(unsharded)) == 2 * K


def test_a_screened_batch_gives_best_of_k_for_its_own_k_only():
    def batch(scene, k, screen, successes):
        base = dict(scene=scene, K=k, screen=screen, wall_s=1.0, time_per_start_s=1.0 / k, compile_s=0.0)
        return [dict(base, start=i, objective=float(i + 1), success=i in successes) for i in range(k)]

    # Start 0 was screened out (a failure), start 2 kept and solved: what 1 start would give is unknown here.
    one, screened, full = batch_rows(batch("s", 1, "3:2", {}) + batch("s", 4, "3:2", {2}) + batch("t", 4, None, {2}))
    assert (screened["best_of_1"], screened["best_of_4"], screened["solved_within"]) == (None, 3.0, {4: True})
    assert (full["best_of_1"], full["best_of_4"], full["solved_within"]) == (None, 3.0, {1: False, 4: True})
    assert one["solved_within"] == {1: False}  # K <= keep: solved in full
    best_of = totals([one, screened])["best_of_k"]
    assert best_of[1]["scenes_solved"] == 0.0 and best_of[4]["median_best_objective"] == 3.0


def test_a_batch_is_identified_by_its_batch_loop_and_screening():
    line = dict(scene="s", K=4, batch_loop="nested", screen=None)
    keys = {records.batch_key(dict(line, **change)) for change in ({}, {"batch_loop": "flat"}, {"screen": "3:2"})}
    assert len(keys) == 3


def test_existing_results_without_resume_is_an_error(args, unsharded, capsys):
    capsys.readouterr()
    assert main([*args, "--out", str(unsharded)]) == 2
    out, err = capsys.readouterr()
    assert err.startswith("jaxgrasp: error: ") and "--resume" in err and len(err.splitlines()) == 1


def test_killed_run_keeps_finished_batches_and_resume_completes_it(args, unsharded, tmp_path, monkeypatch):
    monkeypatch.setenv("JAXGRASP_CACHE_DIR", "")
    path, real, on_disk = tmp_path / "results.jsonl", runner.solve_starts, []

    def dies_in_second_batch(problem, k, **options):
        on_disk.append(len(path.read_text().splitlines()) if path.exists() else 0)
        if on_disk[-1] == K:
            raise KeyboardInterrupt
        return real(problem, k, **options)

    monkeypatch.setattr(runner, "solve_starts", dies_in_second_batch)
    assert main([*args, "--out", str(tmp_path)]) == 130
    # The first batch (its warm-up and its timed solve) was on disk before the second batch's first solve.
    assert on_disk == [0, 0, K] and len(_lines(tmp_path)) == K
    # A kill while writing the second batch: part of its lines and a cut line. Resuming solves it again.
    reference = _lines(unsharded)
    with path.open("a") as f:
        f.write("".join(json.dumps(line) + "\n" for line in reference[K : K + 2]) + '{"scene": "rand')
    solved = []
    monkeypatch.setattr(runner, "solve_starts", lambda problem, k, **o: solved.append(k) or real(problem, k, **o))
    assert main([*args, "--out", str(tmp_path), "--resume"]) == 0
    assert solved == [K, K]  # the second batch alone, warm-up and timed solve
    lines = _lines(tmp_path)
    assert [(line["scene"], line["start"]) for line in lines] == [(r["scene"], r["start"]) for r in reference]
    assert [line["objective"] for line in lines] == [r["objective"] for r in reference]


@pytest.mark.parametrize(
    "args, message",
    [
        (["--starts", "0"], "--starts 0: expected integers >= 1"),
        (["--warmup", "-1"], "--warmup -1: expected integers >= 0"),
        (["--starts", "x"], "argument --starts: invalid int value: 'x'"),
        (["--steps", "3"], "--steps 3: expected integers from 4 to 1000"),
        (["--line-search-trials", "0"], "--line-search-trials 0: expected integers from 1 to 64"),
        (["--system-share", "0"], "--system-share 0: expected a number greater than 0, at most 1"),
        (["--lower-share", "2"], "--lower-share 2: expected a number greater than 0, at most 1"),
        (["--gather-widths", "5"], "--gather-widths 5: expected integers from 1 to 4"),
        (
            ["--negative-curvature-stretch", "0.5"],
            "--negative-curvature-stretch 0.5: expected a finite number of at least 1 (1: saddle-free Newton's)",
        ),
        (["--motion-solver", "sparse"], "argument --motion-solver: invalid choice: 'sparse'"),
        (["--batch-loop", "lockstep"], "argument --batch-loop: invalid choice: 'lockstep'"),
        (["--motion-hessian", "bfgs"], "argument --motion-hessian: invalid choice: 'bfgs'"),
        (["--host-devices", "0"], "--host-devices 0: expected integers >= 1"),
        (
            ["--screen", "3"],
            "--screen '3': expected ITERATIONS:KEEP or ITERATIONS:KEEP:MOTION, integers >= 0 (e.g. 3:2, 0:2 or 0:1:12)",
        ),
        (["--screen", "3:0"], "--screen '3:0': screening keep = 0: expected an integer >= 1"),
        (["--dtype", "float16"], "argument --dtype: invalid choice: 'float16'"),
        (["--platform", "tpu"], "argument --platform: invalid choice: 'tpu'"),
        (["--scenes", "nosuch"], "--scenes 'nosuch': expected a bundled scene (ur5_blocked_center, ur5_pick_place"),
        (["--scenes", "random:0"], "--scenes 'random:0': expected random:N with an integer N >= 1"),
        (["--scenes", "missing.toml"], "--scenes 'missing.toml': no such scene file"),
        (["--scenes", "random:1", "random:1"], "two scenes are named 'random_000'"),
    ],
)
def test_bad_arguments_exit_2_with_one_line(args, message, capsys, tmp_path):
    capsys.readouterr()
    assert _exit_code(["bench", *args, "--out", str(tmp_path)]) == 2
    out, err = capsys.readouterr()
    assert out == "" and len(err.splitlines()) == 1 and err.startswith("jaxgrasp: error: "), err
    assert message in err
    assert not (tmp_path / "results.jsonl").exists()


def test_host_devices_once_jax_has_started_exit_2_with_one_line(capsys, tmp_path):
    found = len(jax.devices("cpu"))  # starts JAX in this process, if nothing has yet
    assert _exit_code(["bench", "--host-devices", str(found + 1), "--scenes", "random:1", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.strip() == (
        f"jaxgrasp: error: --host-devices {found + 1}: JAX has already started here with {found} CPU device(s); "
        "run jaxgrasp bench in a new process"
    )


@pytest.mark.skipif(any(d.platform == "gpu" for d in jax.devices()), reason="a GPU is present")
@pytest.mark.parametrize("command", [["bench", "--scenes", "random:1"], ["plan", str(SCENES / "ur5_pick_place.toml")]])
def test_missing_gpu_exits_2_with_one_line(tmp_path, command):
    out = tmp_path / "out"
    proc = subprocess.run(
        [*CLI, *command, "--platform", "gpu", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert len(proc.stderr.splitlines()) == 1, proc.stderr
    assert proc.stderr.startswith("jaxgrasp: error: --platform gpu: JAX has no gpu device")
    assert not out.exists()


def test_sharded_over_4_devices_matches_one_device(sharded, unsharded):
    proc, out = sharded
    assert proc.wait(timeout=900) == 0, (out / "log.txt").read_text()[-3000:]
    lines, reference = _lines(out), _lines(unsharded)
    assert {line["device_count"] for line in lines} == {4}
    assert {line["chunk"] for line in lines} == {None} and {r["chunk"] for r in reference} == {1}
    assert {line["batch_loop"] for line in lines} == {"flat"} and {r["batch_loop"] for r in reference} == {"nested"}
    assert [(line["scene"], line["start"]) for line in lines] == [(r["scene"], r["start"]) for r in reference]
    # Each start is the same computation on either device layout.
    np.testing.assert_allclose([line["objective"] for line in lines], [r["objective"] for r in reference], rtol=1e-9)
    assert [line["status"] for line in lines] == [r["status"] for r in reference]


def test_random_tasks_share_one_layout_and_are_reproducible():
    scenes = load_suite(["ur5_pick_place", "random:6"], seed=0, steps=None)
    assert random_task(0, 4, 32).blocks[0].position.tolist() == scenes[5].blocks[0].position.tolist()
    assert random_task(1, 4, 32).blocks[0].position.tolist() != scenes[5].blocks[0].position.tolist()
    padded = [pad_obstacles(s, MAX_OBSTACLES) for s in scenes]
    assert {len(s.obstacle_spheres()) for s in padded} == {MAX_OBSTACLES}
    problems = [PlanningProblem(s) for s in padded]
    assert len({p.layout for p in problems}) == 1
    assert len({p.options for p in problems}) == 1  # one compiled solve needs equal options too
    assert problems[1].options.max_iterations == MAX_ITERATIONS  # the random tasks' own [solver] table
    assert len({tuple(a.shape for a in jax.tree.leaves(p.arrays)) for p in problems}) == 1
    for scene in scenes[1:]:
        for xy in (scene.blocks[0].position[:2], scene.tasks[0].place_position[:2]):
            assert REACH[0] <= np.linalg.norm(xy) <= REACH[1] and xy[0] >= 0  # in reach, in front of the base
    pads = padded[1].obstacle_spheres()[len(scenes[1].obstacle_spheres()) :]
    assert np.all(pads[:, 2] < -9)  # far under the table: no cost, never the closest pair


def test_float32_tolerances_sit_above_the_rounding_floor():
    w = Weights()
    assert reachable_tolerances(w, 8, np.float64) == w  # the defaults are reachable in float64
    w32 = reachable_tolerances(w, 8, np.float32)
    # Gradient-norm floors measured in float32 at n = 8 (the float64 optimum rounded): motion 3.6e-3, pose 2.9e-2.
    assert 3.6e-3 < w32.tol_motion < 0.1 and 2.9e-2 < w32.tol_pose < 1.0
    assert w32.tol_grasp == w.tol_grasp


def test_every_float32_problem_plans_with_tolerances_it_can_reach():
    # Not only the bench's: `jaxgrasp.plan` in JAX's default float32 once ran every lower solve to its cap.
    with jax.enable_x64(False):
        problem = PlanningProblem("assets/scenes/ur5_pick_place.toml")
    assert problem.arrays.q_home.dtype == np.float32
    n = problem.layout.num_steps
    assert problem.options.weights == reachable_tolerances(Weights(), n, np.float32) != Weights()
    assert problem.weights.tol_motion.dtype == np.float32
    again = PlanningProblem("assets/scenes/ur5_pick_place.toml")  # float64 again: no float32 robot cached for it
    assert again.arrays.q_home.dtype == np.float64 and again.options.weights == Weights()


def test_starts_memory_reads_the_batch_program_the_bench_compiled(args, unsharded):
    from jaxgrasp.planner import aot
    from jaxgrasp.planner.batch import starts_memory

    scenes = load_suite(args[2:4], seed=0, steps=8)
    pad_to = max(len(scene.obstacle_spheres()) for scene in scenes)
    problem = runner.bench_problem(pad_obstacles(scenes[0], pad_to), runner.BenchSettings((K,), max_iterations=2))
    programs = len(aot._EXECUTABLES)
    memory = starts_memory(problem, K, devices=jax.devices()[:K])
    assert len(aot._EXECUTABLES) == programs  # the bench's own program, not a new one
    assert set(memory) == {"argument", "output", "temp", "generated_code"}
    trajectories = K * (8 + 1) * 6 * np.dtype(jax.numpy.result_type(float)).itemsize
    assert memory["argument"] >= trajectories  # the K starts' motion guesses go in
    assert memory["temp"] > memory["argument"]  # the loops' carries: Newton systems of every start


def test_a_batch_too_large_for_the_device_says_how_many_starts_fit():
    from jaxgrasp.planner.memory import too_large

    mib, gib = 2**20, 2**30
    error = too_large(4096 * 25 * mib, 79 * gib, 4096, "NVIDIA H100 80GB HBM3", "pass --chunk {fitting} at most")
    assert str(error) == (
        "4096 starts at once need 100.0 GiB of device memory (25.0 MiB each), but the NVIDIA H100 80GB HBM3 has "
        "79.0 GiB free: pass --chunk 2912 at most"
    )
    assert too_large(1024 * 25 * mib, 79 * gib, 1024, "NVIDIA H100", "{fitting}") is None
    assert too_large(10**15, None, 1, "cpu", "{fitting}") is None  # a CPU keeps no limit: the OS pages


def test_a_programs_sizes_are_read_from_xla_once():
    """A screened batch and every replan check the same executable before each run; XLA's memory analysis walks
    the whole buffer assignment each time (half a second for a large program on a GPU), so it is read once."""
    from jaxgrasp.planner.memory import program_bytes, program_sizes

    class Executable:
        calls = 0

        def memory_analysis(self):
            self.calls += 1
            return types.SimpleNamespace(
                argument_size_in_bytes=1, output_size_in_bytes=2, temp_size_in_bytes=4, generated_code_size_in_bytes=8
            )

    executable, other = Executable(), Executable()
    assert program_bytes(executable) == 7 and program_bytes(executable) == 7
    program_sizes(executable)["temp"] = 0  # a caller's copy: the kept sizes stay as read
    assert program_sizes(executable) == {"argument": 1, "output": 2, "temp": 4, "generated_code": 8}
    assert executable.calls == 1
    assert program_bytes(other) == 7 and other.calls == 1
