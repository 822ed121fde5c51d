"""Ahead-of-time compilation, so that results report compile time and solve time apart, and the float32
precision every planner program is traced with."""

from __future__ import annotations

import functools
import time
from collections.abc import Callable

import jax

_EXECUTABLES: dict = {}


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

    `static` are hashable leading arguments (levels, options) baked into the program. Executables are kept
    by (fn, static, shapes), like jit's own cache, so a replan of the same layout reuses one (0 s).
    """
    leaves, treedef = jax.tree.flatten(args)
    key = (fn, static, treedef, tuple((a.shape, a.dtype) for a in leaves))
    if key in _EXECUTABLES:
        return _EXECUTABLES[key], 0.0
    t0 = time.perf_counter()
    _EXECUTABLES[key] = jax.jit(full_precision(functools.partial(fn, *static))).lower(*args).compile()
    return _EXECUTABLES[key], time.perf_counter() - t0
