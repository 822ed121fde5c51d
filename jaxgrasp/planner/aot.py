"""Ahead-of-time compilation, so that results report compile time and solve time apart, and the float32
precision and compiler options every planner program is built with."""

from __future__ import annotations

import functools
import time
from collections.abc import Callable

import jax

_EXECUTABLES: dict = {}

# XLA:CPU's older loop and reduction emitters ("fusion emitters" off) for the solves: on the UR5 plan they cut the
# 16-start batch from 4.8 to 3.0 s, one start from 0.42 to 0.39 s and each compile by 15 to 20%, to the same
# objective (benchmarks/RESULTS.md, session 47). Other backends refuse the option ("No such compile option"), as
# does XLA:CPU in a jaxlib without it.
CPU_COMPILER_OPTIONS = {"xla_cpu_use_fusion_emitters": False}


def full_precision(fn: Callable) -> Callable:
    """`fn` traced with full-precision float32 products.

    GPUs otherwise multiply float32 in TF32 (10-bit mantissa), which breaks the Newton systems (an H200 run
    in float32 stopped nonfinite at the first iteration) and puts millimetre errors into the kinematics.
    """

    @functools.wraps(fn)
    def traced(*args, **kwargs):
        with jax.default_matmul_precision("highest"):
            return fn(*args, **kwargs)

    return traced


def compiled(fn: Callable, static: tuple, args: tuple):
    """`fn(*static, *args)` compiled for these argument shapes and dtypes, and the seconds compiling took.

    `static` are hashable leading arguments (levels, options) baked into the program, which a CPU builds with
    `CPU_COMPILER_OPTIONS`. Executables are kept by (fn, static, shapes), like jit's own cache, so a replan of the same
    layout reuses one (0 s).
    """
    leaves, treedef = jax.tree.flatten(args)
    key = (fn, static, treedef, tuple((a.shape, a.dtype) for a in leaves))
    if key in _EXECUTABLES:
        return _EXECUTABLES[key], 0.0
    t0 = time.perf_counter()
    lowered = jax.jit(full_precision(functools.partial(fn, *static))).lower(*args)
    _EXECUTABLES[key] = _compile(lowered, _platform(leaves))
    return _EXECUTABLES[key], time.perf_counter() - t0


def _platform(leaves: list) -> str:
    """Where a program of these arguments runs: their devices' platform (the default backend's for host arrays)."""
    for leaf in leaves:
        if isinstance(leaf, jax.Array):
            return next(iter(leaf.devices())).platform
    return jax.default_backend()


def _compile(lowered, platform: str):
    if platform != "cpu":
        return lowered.compile()
    try:
        return lowered.compile(compiler_options=CPU_COMPILER_OPTIONS)
    except jax.errors.JaxRuntimeError as err:  # refused before any compiling: the cost of asking is nothing
        if "No such compile option" not in str(err):
            raise
        return lowered.compile()
