"""Test session: float64 everywhere, so finite differences and tight tolerances mean something.

The library never sets global JAX configuration (STYLE.md, item 9); only the tests do. XLA's backend
optimisation level is lowered for the tests: nested solves produce large programs whose LLVM optimisation
dominates compile time on a 2-core CI machine, while the tests care about results, not speed (benchmarks run
with the default level). At that level XLA:CPU's older emitters compile the tests' programs faster too: with them
the suite took 618 to 667 s instead of 790 to 939 s (at the default level they gain nothing measurable,
benchmarks/RESULTS.md, session 47).
"""

import os
from importlib.metadata import version

# The emitters' flag is asked for in jaxlib 0.10 only, the version tested: 0.11.2 has no such flag, and an unknown
# flag in XLA_FLAGS ends the process.
OLDER_EMITTERS = " --xla_cpu_use_fusion_emitters=false" if version("jaxlib").startswith("0.10.") else ""
os.environ.setdefault(
    "XLA_FLAGS", "--xla_backend_optimization_level=0 --xla_llvm_disable_expensive_passes=true" + OLDER_EMITTERS
)
# The CLI turns on a persistent compilation cache in the user's home; tests that call it in-process must not
# (it would also apply to every later compilation of the test session).
os.environ.setdefault("JAXGRASP_CACHE_DIR", "")
# scripts/run_tests.py gives its test processes one compilation cache, so that a solve compiled by one file (e.g.
# the planner tests' UR5 layout) is loaded by the next. A size limit makes JAX lock the cache (with `filelock`)
# while it reads or writes an entry: two processes run at once and may compile the same program. The limit is
# set in the environment, so that the notebooks' kernel (tests/test_notebooks.py) locks it too.
if os.environ.get("JAXGRASP_TEST_XLA_CACHE"):
    os.environ["JAX_COMPILATION_CACHE_MAX_SIZE"] = str(16 * 2**30)

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
if os.environ.get("JAXGRASP_TEST_XLA_CACHE"):
    jax.config.update("jax_compilation_cache_dir", os.environ["JAXGRASP_TEST_XLA_CACHE"])
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)
