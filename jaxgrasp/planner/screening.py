"""Screened multi-start: every start gets a few top-level iterations, only the best go on to the full cap.

Solving K starts in full costs K solves on a CPU core, whichever way they are batched. Most of a plan's
top-level iterations refine a grasp whose basin is already clear after a few of them, so screening spends
`iterations` on every start and the rest of the budget on the `keep` starts with the lowest objective there
(with `keep` >= 2, the first start, the default guess, always among them).
The top level is a Newton method without memory (its Hessian approximation is rebuilt at every iterate), so a
kept start continued from its grasp, keyframes and trajectory takes the same steps it would have taken
uninterrupted. What screening can lose is a start that is behind after `iterations` but would have won.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..errors import JaxgraspError
from ..multilevel import History
from .options import PlanOptions
from .solve import SolveOutput, group_loop

# The status of a start dropped after screening (beside multilevel.Status's codes, result.STATUS_NAMES).
SCREENED_OUT = 5


@dataclasses.dataclass(frozen=True)
class Screening:
    """`iterations` top-level iterations for every start, then the full cap for `keep` of them: the best, and with
    `keep` >= 2 the first start (the default guess) among them (`kept_starts`).

    `iterations = 0` ranks the starts by their objective at the start guess, with the levels below solved for
    it: the cheapest screen. A start's first lower-level solve and first top-level iteration, from home and
    straight lines, are over half its solve; this round spends the first of them only (a round stopped by its cap
    computes no top-level Newton system at its last iterate: the kept starts' continuations do). Where that round
    has a program of its own, the program is an evaluation at the guesses, without the top-level loop
    (`at_guesses`).
    """

    iterations: int
    keep: int
    # The round's cap on each trajectory's Newton iterations (None: the options' `max_motion_iterations`). A
    # batch on an accelerator runs its loop until its slowest start is done, and the slowest few trajectories of
    # a round take several times the median's iterations: of 1024 UR5 starts the median took 6, the 99th
    # percentile 33 (benchmarks/RESULTS.md, session 46). A capped trajectory is ranked where its cap left it;
    # the kept starts' continuations solve theirs to the tolerance. With `iterations` > 0 the capped
    # trajectories also feed the round's top-level steps.
    motion_iterations: int | None = None

    def __post_init__(self):
        capped = () if self.motion_iterations is None else (("motion_iterations", 1),)
        for name, least in (("iterations", 0), ("keep", 1), *capped):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < least:
                raise JaxgraspError(f"screening {name} = {value!r}: expected an integer >= {least}")

    @classmethod
    def parse(cls, text: str) -> Screening:
        """From "ITERATIONS:KEEP" or "ITERATIONS:KEEP:MOTION" (the CLI's `--screen 3:2`, `--screen 0:1:12`)."""
        parts = text.split(":")
        if len(parts) not in (2, 3) or not all(p.strip().isdigit() for p in parts):
            raise JaxgraspError(
                f"--screen {text!r}: expected ITERATIONS:KEEP or ITERATIONS:KEEP:MOTION, integers >= 0 "
                "(e.g. 3:2, 0:2 or 0:1:12)"
            )
        try:
            return cls(*(int(p) for p in parts))
        except JaxgraspError as err:
            raise JaxgraspError(f"--screen {text!r}: {err}") from None

    def __str__(self) -> str:
        motion = "" if self.motion_iterations is None else f":{self.motion_iterations}"
        return f"{self.iterations}:{self.keep}{motion}"


# (x_top0, x_pose0, x_motion0, offsets, warm): the start arrays of a batch (leading axis K) and the shared flag
# that says whether x_pose0 and x_motion0 are solved lower levels to continue from (or a cold start's guesses).
Starts = tuple
# prepare(cap, starts, motion_cap): a function that solves start arrays of `starts`' shapes with the top level
# capped at `cap` iterations (None: the options' own cap; traced) and each trajectory at `motion_cap` (None: the
# options' own; static, see `motion_capped`) and returns the output (device arrays it need not wait for, or numpy);
# and the seconds compiling it took.
Prepare = Callable[[int | None, Starts, int | None], tuple[Callable[[Starts], SolveOutput], float]]


class ScreenedSolve(NamedTuple):
    output: SolveOutput  # every start's: the kept ones continued, the others as screening left them
    compile_s: float
    solve_s: float  # both rounds and the selection between them
    round_s: float  # the screening round alone, to its `RANKED` outputs on the host (within solve_s)


def solve_screened(prepare: Prepare, starts: Starts, screen: Screening) -> ScreenedSolve:
    """Both rounds of a screened multi-start.

    Both rounds are compiled before the clock starts: the second round's shapes do not depend on the
    first round's values (the cap is a traced argument, so rounds of the same shape share one program). Between
    the rounds the host fetches only what picks and starts the kept ones (`RANKED`); the rest of the round's
    outputs it copies while the continuation runs. The round's own time is reported apart, to show how a batch's
    time splits between the K starts' round and the kept starts' continuation (benchmarks/RESULTS.md, GPU).
    """
    first_round, compile_s = prepare(screen.iterations, starts, screen.motion_iterations)
    placeholder = (*(a[: screen.keep] for a in starts[:4]), False)
    continuation, more = prepare(None, placeholder, None)
    t0 = time.perf_counter()
    screened = first_round(starts)
    ranked = screened._replace(**jax.device_get({name: getattr(screened, name) for name in RANKED}))
    round_s = time.perf_counter() - t0
    kept, warm = continuation_starts(ranked, screen.keep)
    continued = continuation(warm)
    output = merge(jax.device_get(ranked), jax.device_get(continued), kept)  # the ranked ones fetched already
    return ScreenedSolve(output, compile_s + more, time.perf_counter() - t0, round_s)


# The round's outputs that pick the kept starts and start their continuation.
RANKED = ("objective", "x_top", "x_pose", "trajectory")


def continuation_starts(screened: SolveOutput, keep: int) -> tuple[np.ndarray, Starts]:
    """The kept starts (`kept_starts`) and their start arrays, warm from where the screening round left them
    (reads only the `RANKED` outputs)."""
    kept = kept_starts(np.asarray(screened.objective), keep)
    trajectory = np.asarray(screened.trajectory)[kept]
    x_top, x_pose = np.asarray(screened.x_top)[kept], np.asarray(screened.x_pose)[kept]
    return kept, (x_top, x_pose, trajectory, np.zeros_like(trajectory), True)


def motion_capped(options: PlanOptions, motion_cap: int | None) -> PlanOptions:
    """`options` with each trajectory's Newton iterations capped at `motion_cap` (None: unchanged). The cap is
    static, unlike the top level's: a traced one would thread through every level's loop for a round's sake, and
    on an accelerator the round (K starts) compiles a program of its own shape anyway. On a CPU, where both rounds
    otherwise run the one-start program, a capped round costs a compile of its own."""
    if motion_cap is None:
        return options
    return options.replace(max_motion_iterations=min(motion_cap, options.max_motion_iterations))


# The most Newton steps per trajectory at which a round of starts vmapped together is evaluated (`at_guesses`).
LOCKSTEP_MOTION_STEPS = 8


def at_guesses(cap: int | None, own_program: bool, options: PlanOptions, group: int) -> bool:
    """Whether a round capped at `cap` top-level iterations runs as an evaluation at the start guesses
    (`solve.solve_group`'s `at_guesses`: the levels below solved for each guess, no top-level loop) rather than as
    the full solve with its traced cap. Both give the same outputs.

    Only where `cap` is 0 and the round compiles a program of its own anyway (`own_program`): where it shares the
    kept starts' one-start program (a CPU's), one of its own would cost a compile. Starts vmapped together are
    evaluated in lockstep, every trajectory's Newton steps for the whole group until the slowest is done, as the
    nested loop runs them; the flat loop instead narrows its batch as starts finish. On an H100 (1024 starts) the
    round took 0.086 s evaluated against 0.106 s flat with trajectories capped at 8 steps (the round's `options`),
    and 0.262 against 0.149 s uncapped (40). So a `group` of several starts that would run the flat loop
    (`solve.group_loop`) is evaluated only with at most `LOCKSTEP_MOTION_STEPS` (benchmarks/RESULTS.md, session 49)."""
    flat_group = group > 1 and group_loop(options.batch_loop, group) == "flat"
    short = options.max_motion_iterations <= LOCKSTEP_MOTION_STEPS
    return cap == 0 and own_program and (not flat_group or short)


def top_steps(options: PlanOptions, cap: int | None) -> jax.Array:
    """The traced top-level iteration cap of a solve: `cap`, or the options' own (None). The solver itself stops
    at the options' cap, which sizes its history, whichever is smaller."""
    return jnp.int32(options.max_iterations if cap is None else cap)


def kept_starts(objective: np.ndarray, keep: int) -> np.ndarray:
    """Indices of the `keep` starts that go on, in order: with `keep` >= 2 the first start (a batch's default
    guess) unless its objective is not finite, and the others with the lowest objective (non-finite last; ties by
    index); with `keep` = 1 the lowest of all.

    Why the first start: screening ranks starts by where they are, not where they will end, and the default guess
    (the centre grasp from home) is the one designed to end well; with it kept, a screened batch ends no worse
    than that start solved alone (a start that is not finite after screening would have failed alone).
    """
    score = np.where(np.isfinite(objective), objective, np.inf)
    if keep == 1 or keep >= score.size or not np.isfinite(score[0]):
        return np.sort(np.argsort(score, kind="stable")[:keep])
    others = 1 + np.argsort(score[1:], kind="stable")[: keep - 1]
    return np.sort(np.concatenate([[0], others]))


def merge(screened: SolveOutput, continued: SolveOutput, kept: np.ndarray) -> SolveOutput:
    """Every start's outcome (numpy): the kept starts' continued solves, iterations and histories joined to
    their screening ones; the others as screening left them, with status `SCREENED_OUT`."""
    out = {name: np.array(value) for name, value in screened._asdict().items() if name not in ("history", "costs")}
    costs = {name: np.array(value) for name, value in screened.costs.items()}
    for name in out:
        if name not in ("status", "iterations"):
            out[name][kept] = getattr(continued, name)
    for name in costs:
        costs[name][kept] = continued.costs[name]
    out["status"][:] = SCREENED_OUT
    out["status"][kept] = continued.status
    out["iterations"][kept] += continued.iterations
    history = _joined_history(screened, continued, kept)
    return SolveOutput(**out, history=history, costs=costs)


def _joined_history(screened: SolveOutput, continued: SolveOutput, kept: np.ndarray) -> History:
    # Entry 0 of a continued history re-evaluates the screening's last iterate: it is dropped, except for its
    # gradient norm, which the screening round leaves NaN there (no Newton system at its cap). The screening
    # round's history has the full solve's length; only its first `iterations + 1` entries were written.
    k = screened.history.objective.shape[0]
    first = int(np.max(screened.iterations)) + 1
    length = first + continued.history.objective.shape[1] - 1
    joined = []
    for name, a, b in zip(History._fields, screened.history, continued.history, strict=True):
        a, b = np.asarray(a), np.asarray(b)
        fill = 0 if np.issubdtype(a.dtype, np.integer) else np.nan
        rows = np.full((k, length), fill, dtype=a.dtype)
        rows[:, :first] = a[:, :first]
        for j, i in enumerate(kept):
            used = int(screened.iterations[i]) + 1
            rows[i, used:] = fill
            rows[i, used : used + b.shape[1] - 1] = b[j, 1:]
            if name == "grad_norm":
                rows[i, used - 1] = b[j, 0]
        joined.append(rows)
    return History(*joined)
