# Developer entry points; `make venv` is quick when .venv is up to date with pyproject.toml.
PYTHON := .venv/bin/python
VENV := .venv/.installed

.PHONY: venv demo test test-slow lint bench experiments clean

venv: $(VENV)

$(VENV): pyproject.toml
	test -x $(PYTHON) || python3 -m venv .venv
	$(PYTHON) -m pip install -q --upgrade pip
	$(PYTHON) -m pip install -q -e '.[dev]'
	scripts/setup_render.sh || true
	touch $@

demo: $(VENV)
	MUJOCO_GL=egl .venv/bin/jaxgrasp plan assets/scenes/ur5_pick_place.toml --out out/ur5_pick_place

# One pytest process per test file, two at a time (scripts/run_tests.py says why).
test: $(VENV)
	$(PYTHON) scripts/run_tests.py

# Also the dual-arm scenes that each compile their own solve (tens of minutes on a 2-core machine).
test-slow: $(VENV)
	JAXGRASP_SLOW_TESTS=1 $(PYTHON) -m pytest -q tests/test_yumi_scenes.py

lint: $(VENV)
	.venv/bin/ruff check .
	.venv/bin/ruff format --check .

bench: $(VENV)
	$(PYTHON) benchmarks/bench_kinematics.py

# The paper's experiments (docs/notebooks) with their full settings: executed notebooks in out/notebooks,
# figures in docs/figures. Slow: each compiles the planner's solve (the YuMi ones take longest).
experiments: $(VENV)
	$(PYTHON) docs/notebooks/run_all.py

clean:
	rm -rf out build dist .pytest_cache .ruff_cache *.egg-info
	find . -path ./.venv -prune -o -name __pycache__ -type d -exec rm -rf {} +
