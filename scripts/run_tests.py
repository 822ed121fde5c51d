"""Run the test suite one file per pytest process, two processes at a time (`make test`).

Why not one pytest process: every test file compiles its own large XLA programs, and a single process
that had compiled the whole suite's programs crashed inside XLA's CPU compiler (a segmentation fault in
`tests/test_planner.py` after the files before it, which passes alone). One process per file keeps
each file's state to itself, and two at a time use both cores of the CI machine while XLA compiles
(mostly single-threaded). The crash is not deterministic (the same file passes alone and failed once in
three full runs, under load), so a file whose process dies of a signal is run once more, and the report
says so. Arguments after the script name are passed to every pytest run; files named among them replace
the default list.

The processes share one persistent compilation cache in a temporary folder, removed at the end
(tests/conftest.py): a solve compiled by one file is loaded by the files after it with the same layout,
which took the suite from 827 s to 724 s on the 2-core machine."""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
# The slowest files first, so that the two workers finish at about the same time (their times in a fresh-clone CI
# run on the 2-core machine, session 38: 415, 283, 231, 368, 215, 122, 68 and 41 s; test_dual_arm had grown past
# test_baselines and test_viz, and last in the queue it set the end).
SLOW_FIRST = (
    "test_planner.py",
    "test_bench.py",
    "test_notebooks.py",
    "test_multilevel.py",
    "test_dual_arm.py",
    "test_baselines.py",
    "test_viz.py",
    "test_robots.py",
)
WORKERS = 2


def test_files(args: list[str]) -> tuple[list[str], list[str]]:
    """The files to run (those named in `args`, else all of tests/) and the remaining pytest options."""
    named = [a for a in args if a.endswith(".py")]
    options = [a for a in args if not a.endswith(".py")]
    if named:
        return named, options
    rank = {name: i for i, name in enumerate(SLOW_FIRST)}
    files = sorted(ROOT.glob("tests/test_*.py"), key=lambda p: (rank.get(p.name, len(rank)), p.name))
    return [str(p.relative_to(ROOT)) for p in files], options


def run_file(path: str, options: list[str], env: dict) -> tuple[str, int, float, str]:
    """Run one file; a process killed by a signal (XLA's compiler crashing, see above) is run once more.

    Only crashes are retried, never failed tests, and the crashed run's output is kept in the report.
    """
    t0 = time.perf_counter()
    output = ""
    for attempt in (1, 2):
        proc = subprocess.run(
            [sys.executable, "-m", "pytest", path, *options],
            cwd=ROOT,
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        output += proc.stdout
        if proc.returncode >= 0 or attempt == 2:
            break
        output += f"\n===== {path}: the pytest process died of signal {-proc.returncode}; running the file again\n"
    return path, proc.returncode, time.perf_counter() - t0, output


def main(args: list[str]) -> int:
    files, options = test_files(args)
    t0 = time.perf_counter()
    failed = []
    cache = tempfile.TemporaryDirectory(prefix="jaxgrasp-test-xla-")
    env = {**os.environ, "JAXGRASP_TEST_XLA_CACHE": cache.name}
    with cache, ThreadPoolExecutor(WORKERS) as pool:
        for path, code, seconds, output in pool.map(lambda f: run_file(f, options, env), files):
            # pytest exits 5 when a file collects no test (e.g. all skipped by a marker): not a failure.
            ok = code in (0, 5)
            print(f"===== {path}: {'passed' if ok else f'FAILED (exit code {code})'} in {seconds:.0f} s", flush=True)
            print(output.rstrip(), flush=True)
            if not ok:
                failed.append(path)
    print(f"===== {len(files) - len(failed)}/{len(files)} files passed in {time.perf_counter() - t0:.0f} s")
    if failed:
        print("failed: " + " ".join(failed))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
