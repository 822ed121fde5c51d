"""Summaries of benchmark lines: a row per (scene, K), best-of-k over prefixes of the starts, totals per K.

A start succeeds when it converged with IK within 1 mm / 1 degree and no penetration. The best objective of a
set of starts is the lowest among its successful ones (None if none succeeded): what a multi-start planner
that keeps its best feasible plan returns. Best-of-k uses the first k starts of a batch (start 0 is the
default guess, the others seeded perturbations), so it shows what k starts would have bought. A screened batch
(`--screen`) solved only the starts it kept, so its first k starts say nothing about a k-start run: it gives
best-of-k for its own K only.
"""

from __future__ import annotations

import csv
import json
import statistics
from pathlib import Path

from ..planner.screening import Screening

PREFIXES = (1, 4, 16, 64, 256)
CSV_COLUMNS = (
    "scene",
    "K",
    "success_rate",
    "best_objective",
    "median_objective",
    "wall_s",
    "screen_round_s",
    "time_per_start_s",
    "compile_s",
    *(f"best_of_{k}" for k in PREFIXES),
)


def _best(lines: list[dict]) -> float | None:
    return min((line["objective"] for line in lines if line["success"]), default=None)


def batch_rows(lines: list[dict]) -> list[dict]:
    """One row per (scene, K), in the order the batches were first written."""
    batches: dict[tuple, list[dict]] = {}
    for line in lines:
        batches.setdefault((line["scene"], line["K"]), []).append(line)
    rows = []
    for (scene, k), group in batches.items():
        group = sorted(group, key=lambda line: line["start"])
        objectives = [line["objective"] for line in group if line["objective"] is not None]
        screen = group[0].get("screen")
        screened = screen is not None and k > Screening.parse(screen).keep  # else every start solved in full
        measured = [p for p in PREFIXES if p == k or (p < k and not screened)]
        rows.append(
            dict(
                scene=scene,
                K=k,
                success_rate=sum(line["success"] for line in group) / k,
                best_objective=_best(group),
                median_objective=statistics.median(objectives) if objectives else None,
                wall_s=group[0]["wall_s"],
                screen_round_s=group[0].get("screen_round_s"),  # lines written before it have none
                time_per_start_s=group[0]["time_per_start_s"],
                compile_s=group[0]["compile_s"],
                **{f"best_of_{p}": _best(group[:p]) if p in measured else None for p in PREFIXES},
                solved_within={p: any(line["success"] for line in group[:p]) for p in measured},
            )
        )
    return rows


def totals(rows: list[dict]) -> dict:
    """Over all scenes: success rate, solved scenes and timings per K; best-of-k from each scene's largest batch
    that measured it."""
    by_k = {}
    for k in sorted({r["K"] for r in rows}):
        group = [r for r in rows if r["K"] == k]
        # The median hides the few scenes (often failing ones, backtracking with costly re-solves) that take
        # most of a suite's time.
        slowest = max(group, key=lambda r: r["wall_s"])
        by_k[k] = dict(
            scenes=len(group),
            success_rate=statistics.mean(r["success_rate"] for r in group),
            scenes_solved=statistics.mean(r["best_objective"] is not None for r in group),
            median_wall_s=statistics.median(r["wall_s"] for r in group),
            max_wall_s=slowest["wall_s"],
            slowest_scene=slowest["scene"],
            median_time_per_start_s=statistics.median(r["time_per_start_s"] for r in group),
            compile_s=sum(r["compile_s"] for r in group),  # scenes of one layout share one compilation
        )
    best_of = {}
    for p in PREFIXES:
        largest = {}
        for r in rows:
            if p in r["solved_within"] and r["K"] > largest.get(r["scene"], {"K": 0})["K"]:
                largest[r["scene"]] = r
        group = list(largest.values())
        if group:
            solved = [r[f"best_of_{p}"] for r in group if r[f"best_of_{p}"] is not None]
            best_of[p] = dict(
                scenes=len(group),
                scenes_solved=len(solved) / len(group),
                median_best_objective=statistics.median(solved) if solved else None,
            )
    return dict(by_K=by_k, best_of_k=best_of)


def write_summary(out: Path, lines: list[dict], settings: dict) -> dict:
    """Write `summary.csv` (a row per scene and K) and `summary.json` (settings, rows, totals); return the latter."""
    rows = batch_rows(lines)
    with (out / "summary.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=CSV_COLUMNS, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)
    summary = dict(settings=settings, batches=rows, totals=totals(rows))
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    return summary


def report(summary: dict) -> str:
    """The totals as two small text tables."""
    by_k, best_of = summary["totals"]["by_K"], summary["totals"]["best_of_k"]
    s = summary["settings"]
    out = [
        f"{s['dtype']} on {s['device_count']} x {s['device_kind']} ({s['platform']}); wall times after compilation",
        f"{'K':>6} {'scenes':>6} {'success':>8} {'solved':>7} {'wall s':>9} {'s/start':>9} {'compile s':>9}  slowest",
        "(success: of all starts; solved: scenes with a successful start; medians over scenes; compile: total)",
    ]
    for k, t in by_k.items():
        out.append(
            f"{k:>6} {t['scenes']:>6} {t['success_rate']:>8.1%} {t['scenes_solved']:>7.1%} "
            f"{t['median_wall_s']:>9.3f} {t['median_time_per_start_s']:>9.4f} {t['compile_s']:>9.1f}  "
            f"{t['slowest_scene']} {t['max_wall_s']:.3f} s"
        )
    out.append("best of the first k starts (each scene's largest batch of k or more; a screened one for its own K):")
    out.append(f"{'k':>6} {'scenes':>6} {'solved':>7} {'median best objective':>22}")
    for k, t in best_of.items():
        best = "-" if t["median_best_objective"] is None else f"{t['median_best_objective']:.6g}"
        out.append(f"{k:>6} {t['scenes']:>6} {t['scenes_solved']:>7.1%} {best:>22}")
    return "\n".join(out)
