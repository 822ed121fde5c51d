"""The results file: JSON Lines, one line per (scene, start), appended and synced batch by batch.

A batch is one scene solved with K starts under one setting (steps, dtype, seed, iteration cap, platform,
solver settings, screening).
It is complete when the file holds its K lines, starts 0..K-1; a run killed while writing leaves at most one
incomplete batch (or a cut last line), which `complete_lines` drops so that a resumed run solves it again.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

from ..errors import JaxgraspError

SETTINGS = (
    "steps",
    "dtype",
    "seed",
    "max_iterations",
    "platform",
    "line_search_trials",
    "motion_solver",
    "motion_hessian",
    "batch_loop",
    "negative_curvature_stretch",
    "screen",
)


def batch_key(line: dict) -> tuple:
    """What identifies a line's batch: scene, K and the settings that change results."""
    return (line["scene"], line["K"], *(line.get(s) for s in SETTINGS))  # .get: lines from before a setting existed


def complete_lines(path: Path) -> tuple[list[dict], bool]:
    """The lines of complete batches in `path`, in file order, and whether anything else was dropped."""
    if not path.exists():
        return [], False
    lines, dropped = [], False
    with path.open() as f:
        for number, text in enumerate(f, 1):
            try:
                line = json.loads(text)
            except json.JSONDecodeError:  # a line cut short by a kill
                dropped = True
                continue
            if (
                not isinstance(line, dict)
                or "scene" not in line
                or not all(isinstance(line.get(key), int) for key in ("K", "start"))
            ):
                # Someone else's file: resuming would rewrite it without this line.
                raise JaxgraspError(
                    f"{path}: line {number} is not a result of jaxgrasp bench (no scene, or no integer K and start); "
                    "choose another --out, or move the file away"
                )
            lines.append(line)
    starts: dict[tuple, list[int]] = {}
    for line in lines:
        starts.setdefault(batch_key(line), []).append(line["start"])
    complete = {key for key, s in starts.items() if sorted(s) == list(range(key[1]))}
    kept = [line for line in lines if batch_key(line) in complete]
    return kept, dropped or len(kept) < len(lines)


def append_batch(path: Path, lines: list[dict]) -> None:
    """Append one batch's lines and make them durable (flush + fsync) before the caller goes on."""
    with path.open("a") as f:
        f.write("".join(json.dumps(line, allow_nan=False) + "\n" for line in lines))
        f.flush()
        os.fsync(f.fileno())


def rewrite(path: Path, lines: list[dict]) -> None:
    """Replace the file by `lines` atomically (a kill leaves the old file or the new one)."""
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("w") as f:
        f.write("".join(json.dumps(line, allow_nan=False) + "\n" for line in lines))
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def number(x) -> float | None:
    """A float for JSON, None where it is not finite (NaN objective, +inf clearance with no active pair)."""
    x = float(x)
    return x if math.isfinite(x) else None
