"""The experiment notebooks (docs/notebooks) run top to bottom with small settings: a UR5 scene, n = 12, a few
iterations, two obstacle positions. They run one after another in one kernel (its namespace reset before each)
with the XLA flags of conftest.py: the planner's solve is traced and compiled once for all four, which in
fresh kernels took 785 s against 435 s here on the shared 2-core machine (a persistent compilation cache
shared by fresh kernels still re-traces the solve in each). The kernel uses the suite's compilation cache
(scripts/run_tests.py) where there is one, else a temporary folder: the penalty method's program at the
blocked-centre layout is the one tests/test_baselines.py compiles, so whichever file runs second loads it."""

import importlib.util
import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
_spec = importlib.util.spec_from_file_location("run_all", ROOT / "docs" / "notebooks" / "run_all.py")
run_all = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(run_all)

UR5 = "assets/scenes/ur5_blocked_center.toml"
SMALL = dict(STEPS=12, MAX_ITERATIONS=3)  # one layout and one iteration cap: the same compiled solve everywhere
NOTEBOOKS = {
    "fig5_fixed_vs_optimized.ipynb": (dict(SCENE=UR5), ["fig5_velocity.png", "fig5_clearance.png"]),
    "fig6_convergence.ipynb": (dict(SCENES={"blocked centre": UR5}), ["fig6_convergence.png"]),
    # The iteration cap is static: 8, as in tests/test_baselines.py, shares that file's compiled program.
    "penalty_comparison.ipynb": (dict(SCENE=UR5, PENALTY_ITERATIONS=8), ["penalty_comparison.png"]),
    "fig4_moving_obstacle.ipynb": (dict(SCENE=UR5, POSITIONS=2), ["fig4_moving_obstacle.png"]),
}


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory):
    return os.environ.get("JAXGRASP_TEST_XLA_CACHE") or tmp_path_factory.mktemp("xla-cache")


@pytest.fixture(scope="module")
def kernel():
    # conftest's environment: its XLA flags, and the cache size limit that makes JAX lock a shared cache.
    with run_all.shared_kernel(dict(os.environ)) as manager:
        yield manager


def test_every_notebook_is_run_here():
    assert sorted(NOTEBOOKS) == sorted(p.name for p in run_all.notebooks())


@pytest.mark.parametrize("name", list(NOTEBOOKS))
def test_notebook_runs_with_small_settings(name, kernel, cache_dir, tmp_path):
    overrides, figures = NOTEBOOKS[name]
    parameters = {**SMALL, **overrides, "CACHE_DIR": str(cache_dir), "FIGURES": str(tmp_path)}
    run_all.run_notebook(run_all.NOTEBOOKS / name, parameters, kernel=kernel, timeout=900)
    for figure in figures:
        assert (tmp_path / figure).stat().st_size > 10_000, figure


def test_unknown_parameters_are_refused():
    nb = run_all.nbformat.read(run_all.NOTEBOOKS / "fig4_moving_obstacle.ipynb", as_version=4)
    with pytest.raises(ValueError, match=r"unknown parameters \['POSITION'\]"):
        run_all.with_parameters(nb, {"POSITION": 3})
