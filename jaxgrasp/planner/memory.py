"""Whether a compiled batch of starts fits its device's memory, checked before it runs.

Every start solved together carries its own Newton systems and sphere-pair Jacobians through the loops (about
0.4 MiB per start, 0.7 MiB with every collision row's Jacobian (`contact_rows = 0`), for the UR5 at n = 32 in
float32 on an H100, flat loop with its default shares, one line-search
trial a round; 5 MiB when every start's systems and rounds are computed at once, 13 MiB with eight trials too), so a
batch of thousands of starts can outgrow an accelerator. Without this check
such a batch ends in an allocator failure deep in the run; with it, one JaxgraspError says how many starts fit.
"""

from __future__ import annotations

import warnings
import weakref
from pathlib import Path

import jax

from ..errors import JaxgraspError, JaxgraspWarning

# Of the device's free memory, the share a batch may plan to use: buffer assignment is an estimate, and the
# allocator fragments.
USABLE_SHARE = 0.9
# Memory maps the exact top-level Hessian's CPU programs need, with the other programs of a session beside them.
MEMORY_MAPS_NEEDED = 262144
# Each executable's sizes, read once: XLA computes them afresh at every `memory_analysis` call, at a cost that
# grows with the program (about 0.5 s for a screened batch's continuation on an H200, benchmarks/RESULTS.md), and
# a replan or a screened batch checks the same executable again before every run.
_SIZES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def warn_of_few_memory_maps(setting: str = "/proc/sys/vm/max_map_count") -> None:
    """Warn (`JaxgraspWarning`) where a CPU compile of the exact top-level Hessian may run out of memory maps.

    XLA's CPU compiler maps one region per compiled kernel; the exact Hessian's program has so many that Linux's
    default limit (65530 maps) ends the compile, or a later one in the same process, with "LLVM ERROR: Unable to
    allocate section memory" (benchmarks/RESULTS.md, dual-arm scenes). Said before the minutes of compiling.
    """
    try:
        limit = int(Path(setting).read_text())
    except (OSError, ValueError):  # not Linux, or no such setting: nothing known to warn of
        return
    if jax.default_backend() == "cpu" and limit < MEMORY_MAPS_NEEDED:
        warnings.warn(
            f"exact_hessian = true compiles a large program and vm.max_map_count is {limit}; if XLA stops with "
            f"'Unable to allocate section memory', raise it: sudo sysctl vm.max_map_count={MEMORY_MAPS_NEEDED}",
            JaxgraspWarning,
            stacklevel=3,
        )


def program_sizes(executable) -> dict[str, int]:
    """Device bytes XLA's buffer assignment gives a compiled program: arguments, outputs, temporaries (the
    loops' carries and every intermediate) and generated code."""
    if executable not in _SIZES:
        stats = executable.memory_analysis()
        _SIZES[executable] = {
            name: int(getattr(stats, f"{name}_size_in_bytes"))
            for name in ("argument", "output", "temp", "generated_code")
        }
    return dict(_SIZES[executable])


def program_bytes(executable) -> int:
    """Device bytes a compiled program needs while it runs: arguments, outputs and temporaries."""
    sizes = program_sizes(executable)
    return sizes["argument"] + sizes["output"] + sizes["temp"]


def free_bytes(device) -> int | None:
    """Bytes the device's allocator can still hand out; None where it keeps no limit (a CPU: the OS pages)."""
    stats = device.memory_stats()
    if not stats or "bytes_limit" not in stats:
        return None
    return int(stats["bytes_limit"] - stats.get("bytes_in_use", 0))


def too_large(need: int, free: int | None, together: int, device_kind: str, fix: str) -> JaxgraspError | None:
    """The error for `together` starts needing `need` bytes where `free` are free (None: no limit), or None.

    `fix` names the remedy; `{fitting}` in it becomes the number of starts that fit at once.
    """
    if free is None or need <= USABLE_SHARE * free:
        return None
    per_start = need / together
    fitting = max(1, int(USABLE_SHARE * free // per_start))
    return JaxgraspError(
        f"{together} starts at once need {need / 2**30:.1f} GiB of device memory ({per_start / 2**20:.1f} MiB "
        f"each), but the {device_kind} has {free / 2**30:.1f} GiB free: {fix.format(fitting=fitting)}"
    )


def check_fits(executable, device, together: int, fix: str) -> None:
    """Raise `too_large`'s error if the compiled batch of `together` starts would not fit on `device`."""
    free = free_bytes(device)
    if free is None:  # before reading the program's sizes: nothing to compare them with
        return
    error = too_large(program_bytes(executable), free, together, device.device_kind, fix)
    if error is not None:
        raise error
