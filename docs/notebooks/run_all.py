"""Run the experiment notebooks top to bottom with nbclient (`make experiments`).

    python docs/notebooks/run_all.py [NOTEBOOK ...] [--set NAME=VALUE ...] [--out DIR] [--shared-kernel]

Each notebook's first code cell, tagged `parameters`, holds its settings; `--set` values (Python literals)
are injected in a cell right after it, as papermill does. The executed notebooks go to `--out`
(default out/notebooks, not committed); the figures to each notebook's FIGURES (default docs/figures).
"""

from __future__ import annotations

import argparse
import ast
import contextlib
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import nbformat
from jupyter_client.manager import KernelManager
from nbclient import NotebookClient

ROOT = Path(__file__).resolve().parents[2]
NOTEBOOKS = Path(__file__).resolve().parent


def notebooks() -> list[Path]:
    return sorted(NOTEBOOKS.glob("*.ipynb"))


def with_parameters(nb: nbformat.NotebookNode, parameters: dict) -> nbformat.NotebookNode:
    """A copy of `nb` with `parameters` assigned in a new cell after the cell tagged `parameters`."""
    nb = nbformat.from_dict(nb)
    tagged = _parameters_cell(nb)
    known = parameter_names(nb)
    if set(parameters) - known:
        raise ValueError(f"unknown parameters {sorted(set(parameters) - known)}; the notebook has {sorted(known)}")
    if parameters:
        plain = {name: str(v) if isinstance(v, Path) else v for name, v in parameters.items()}  # a literal
        source = "\n".join(f"{name} = {value!r}" for name, value in plain.items())
        cell = nbformat.v4.new_code_cell(source, metadata={"tags": ["injected-parameters"]})
        nb.cells.insert(tagged + 1, cell)
    return nb


def parameter_names(nb: nbformat.NotebookNode) -> set[str]:
    """The names assigned in the notebook's `parameters` cell."""
    tree = ast.parse(nb.cells[_parameters_cell(nb)].source)
    return {t.id for node in tree.body if isinstance(node, ast.Assign) for t in node.targets}


def _parameters_cell(nb: nbformat.NotebookNode) -> int:
    tagged = [i for i, cell in enumerate(nb.cells) if "parameters" in cell.get("metadata", {}).get("tags", [])]
    if len(tagged) != 1:
        raise ValueError(f"expected one cell tagged 'parameters', found {len(tagged)}")
    return tagged[0]


def run_notebook(
    path: Path,
    parameters: dict | None = None,
    output: Path | None = None,
    timeout: int = 3600,
    env: dict | None = None,
    kernel: KernelManager | None = None,
) -> nbformat.NotebookNode:
    """Execute the notebook at `path` top to bottom; returns it executed.

    By default in a fresh kernel started in the repository root with `env`. With `kernel` (see `shared_kernel`)
    in that running kernel instead, its namespace reset first: imported modules and their compiled functions
    stay, so notebooks that solve the same scene structure trace and compile it once. Raises nbclient's
    CellExecutionError (with the failing cell's traceback) if a cell fails.
    """
    nb = with_parameters(nbformat.read(path, as_version=4), parameters or {})
    if kernel is not None:
        nb.cells.insert(0, nbformat.v4.new_code_cell('get_ipython().run_line_magic("reset", "-f")'))
    client = NotebookClient(
        nb, km=kernel, timeout=timeout, kernel_name="python3", resources={"metadata": {"path": str(ROOT)}}
    )
    try:
        client.execute(**({"env": env} if env is not None and kernel is None else {}))
    finally:
        if output is not None:
            output.parent.mkdir(parents=True, exist_ok=True)
            nbformat.write(nb, output)
    return nb


@contextlib.contextmanager
def shared_kernel(env: dict | None = None) -> Iterator[KernelManager]:
    """A Python kernel started in the repository root with `env`, for several `run_notebook` calls."""
    manager = KernelManager(kernel_name="python3")
    manager.start_kernel(cwd=str(ROOT), **({"env": env} if env is not None else {}))
    try:
        yield manager
    finally:
        manager.shutdown_kernel(now=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("notebooks", nargs="*", help="notebook files (default: every docs/notebooks/*.ipynb)")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help="override a parameter")
    parser.add_argument("--out", default=str(ROOT / "out" / "notebooks"), help="where executed notebooks go")
    parser.add_argument("--timeout", type=int, default=3600, help="seconds per cell at most")
    parser.add_argument(
        "--shared-kernel", action="store_true", help="run them all in one kernel (traces shared solves once)"
    )
    args = parser.parse_args(argv)
    parameters = {}
    for item in args.set:
        name, sep, value = item.partition("=")
        try:
            parameters[name.strip()] = ast.literal_eval(value)
        except (ValueError, SyntaxError):
            parser.error(f"--set {item!r}: expected NAME=VALUE with a Python literal value")
    paths = [Path(p) for p in args.notebooks] or notebooks()
    missing = [str(p) for p in paths if not p.is_file()]
    if missing:
        parser.error(f"no such notebook: {', '.join(missing)}")
    known = {path: parameter_names(nbformat.read(path, as_version=4)) for path in paths}
    unused = set(parameters) - set().union(*known.values())
    if unused:
        parser.error(f"--set {', '.join(sorted(unused))}: no such parameter in {', '.join(p.name for p in paths)}")
    with shared_kernel() if args.shared_kernel else contextlib.nullcontext() as kernel:
        for path in paths:
            t0 = time.perf_counter()
            print(f"running {path.name} ...", flush=True)
            mine = {name: value for name, value in parameters.items() if name in known[path]}
            run_notebook(path, mine, Path(args.out) / path.name, args.timeout, kernel=kernel)
            print(f"  done in {time.perf_counter() - t0:.0f} s, wrote {Path(args.out) / path.name}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
