"""Screened multi-start bookkeeping: which starts go on, and how their two rounds join (no solves here: the
planner tests check a screened solve against the uninterrupted one)."""

import time

import numpy as np
import pytest

from jaxgrasp.multilevel import History
from jaxgrasp.planner.options import PlanOptions
from jaxgrasp.planner.result import STATUS_NAMES
from jaxgrasp.planner.screening import SCREENED_OUT, Screening, kept_starts, merge, motion_capped, solve_screened
from jaxgrasp.planner.solve import SolveOutput


def _output(k: int, cap: int, objective, iterations, status) -> SolveOutput:
    steps = np.arange(cap + 1, dtype=float)
    used = steps[None, :] <= np.asarray(iterations)[:, None]
    history = History(
        objective=np.where(used, np.asarray(objective)[:, None] + cap - steps, np.nan),
        grad_norm=np.where(used, 1.0, np.nan),
        step_size=np.where(used, 1.0, np.nan),
        lower_iterations=np.where(used, 3, 0).astype(np.int32),
    )
    return SolveOutput(
        x_top=np.arange(k, dtype=float)[:, None] * np.ones((k, 3)),
        x_pose=np.zeros((k, 6)),
        trajectory=np.zeros((k, 5, 6)),
        objective=np.asarray(objective, dtype=float),
        status=np.asarray(status, dtype=np.int32),
        iterations=np.asarray(iterations, dtype=np.int32),
        grad_norm=np.ones(k),
        lower_ok=np.ones(k, bool),
        history=history,
        costs=dict(total=np.asarray(objective, dtype=float)),
        ik_position_error=np.zeros((k, 2)),
        ik_angle_error=np.zeros((k, 2)),
        clearance=np.ones((k, 5)),
    )


def test_screening_keeps_the_first_start_beside_the_best_others_unless_it_keeps_one():
    # The first start is the default guess: a screened batch keeping two or more must end no worse than it alone.
    assert kept_starts(np.array([np.nan, 5.0, np.nan]), 2).tolist() == [0, 1]  # NaN last, ties by index
    objective = np.array([5.0, 1.0, np.nan, 2.0, 0.5, np.inf])
    assert kept_starts(objective, 1).tolist() == [4]
    assert kept_starts(objective, 2).tolist() == [0, 4]
    assert kept_starts(objective, 3).tolist() == [0, 1, 4]
    assert kept_starts(objective, 6).tolist() == [0, 1, 2, 3, 4, 5]
    assert kept_starts(np.array([0.1, 3.0, 2.0]), 2).tolist() == [0, 2]  # the first is also the best: no double
    assert kept_starts(np.array([np.nan, 3.0, 2.0]), 2).tolist() == [1, 2]  # not where it failed already


def test_kept_starts_join_both_rounds_the_others_are_screened_out():
    screened = _output(4, 2, objective=[4.0, 1.0, 3.0, 2.0], iterations=[2, 2, 1, 2], status=[1, 1, 0, 1])
    continued = _output(2, 5, objective=[0.5, 0.25], iterations=[3, 5], status=[0, 1])
    kept = np.array([1, 3])
    out = merge(screened, continued, kept)
    assert out.status.tolist() == [SCREENED_OUT, 0, SCREENED_OUT, 1] and STATUS_NAMES[SCREENED_OUT] == "screened_out"
    assert out.iterations.tolist() == [2, 2 + 3, 1, 2 + 5]
    assert out.objective.tolist() == [4.0, 0.5, 3.0, 0.25] and out.costs["total"].tolist() == [4.0, 0.5, 3.0, 0.25]
    assert out.x_top[:, 0].tolist() == [0.0, 0.0, 2.0, 1.0]  # the continued starts' own results
    # One history per start: the screening's entries, then the continuation's after its re-evaluated entry 0.
    assert out.history.objective.shape == (4, 2 + 5 + 1)
    np.testing.assert_array_equal(out.history.objective[1, :6], [3.0, 2.0, 1.0, 4.5, 3.5, 2.5])
    assert np.isnan(out.history.objective[1, 6:]).all()
    np.testing.assert_array_equal(out.history.objective[2, :2], [5.0, 4.0])
    assert np.isnan(out.history.objective[2, 2:]).all() and out.history.lower_iterations[2, 2:].tolist() == [0] * 6
    assert out.history.lower_iterations[3].tolist() == [3] * 8


def test_a_screened_solve_reports_its_screening_round_apart():
    # Fake rounds that take known times: the round's time is its own, within the solve's, and both programs are
    # prepared (compiled) before the clock starts.
    screened = _output(4, 2, objective=[4.0, 1.0, 3.0, 2.0], iterations=[2, 2, 1, 2], status=[1, 1, 0, 1])
    continued = _output(2, 5, objective=[0.5, 0.25], iterations=[3, 5], status=[0, 1])
    prepared, runs = [], []

    def prepare(cap, starts, motion_cap):
        prepared.append((cap, starts[0].shape[0], starts[4], motion_cap))
        seconds, output = (0.05, screened) if cap is not None else (0.1, continued)

        def run(starts):
            runs.append((cap, starts[0].shape[0], starts[4], starts[0][:, 0].tolist()))
            time.sleep(seconds)
            return output

        return run, 2.0 if cap is not None else 3.0

    starts = (np.zeros((4, 3)), np.zeros((4, 6)), np.zeros((4, 5, 6)), np.zeros((4, 5, 6)), False)
    result = solve_screened(prepare, starts, Screening(2, 2, motion_iterations=12))
    # The round with its trajectory cap; the continuation (kept starts, warm) with the options' own.
    assert prepared == [(2, 4, False, 12), (None, 2, False, None)]
    assert runs == [(2, 4, False, [0.0] * 4), (None, 2, True, [0.0, 1.0])]  # warm from the kept starts' grasps
    assert result.compile_s == 5.0 and 0.05 <= result.round_s and result.round_s + 0.1 <= result.solve_s
    assert result.output.objective.tolist() == [0.5, 0.25, 3.0, 2.0]  # kept: start 0 (the default) and the best, 1


class _DeviceArray:
    """A stand-in for a device array that records when the host copies it (as `jax.device_get` does)."""

    def __init__(self, name, value, events):
        self.name, self.value, self.events = name, value, events

    def copy_to_host_async(self):
        self.events.append(self.name)

    def __array__(self, dtype=None, copy=None):
        return self.value


def test_between_the_rounds_the_host_fetches_only_the_ranked_outputs():
    # The rest of the round's outputs are copied while the continuation runs: no host round trip for them.
    events = []
    screened = _output(4, 2, objective=[4.0, 1.0, 3.0, 2.0], iterations=[2, 2, 1, 2], status=[1, 1, 0, 1])
    on_device = screened._replace(
        **{name: _DeviceArray(name, getattr(screened, name), events) for name in ("status", "clearance", "x_top")}
    )
    continued = _output(2, 5, objective=[0.5, 0.25], iterations=[3, 5], status=[0, 1])

    def prepare(cap, starts, motion_cap):
        if cap is not None:
            return (lambda starts: on_device), 0.0
        return (lambda starts: events.append("continuation") or continued), 0.0

    starts = (np.zeros((4, 3)), np.zeros((4, 6)), np.zeros((4, 5, 6)), np.zeros((4, 5, 6)), False)
    result = solve_screened(prepare, starts, Screening(0, 2))
    assert events[:2] == ["x_top", "continuation"]  # x_top starts the kept ones; the others wait
    assert sorted(events[2:]) == ["clearance", "status"]
    assert result.output.status.tolist() == [0, 1, SCREENED_OUT, SCREENED_OUT]


@pytest.mark.parametrize(
    "text, message",
    [
        ("3", "--screen '3': expected ITERATIONS:KEEP"),
        ("a:2", "--screen 'a:2': expected ITERATIONS:KEEP"),
        ("0:1:2:3", "--screen '0:1:2:3': expected ITERATIONS:KEEP or ITERATIONS:KEEP:MOTION"),
        ("-1:2", "--screen '-1:2': expected ITERATIONS:KEEP or ITERATIONS:KEEP:MOTION, integers >= 0"),
        ("3:0", "--screen '3:0': screening keep = 0: expected an integer >= 1"),
        ("0:2:0", "--screen '0:2:0': screening motion_iterations = 0: expected an integer >= 1"),
    ],
)
def test_bad_screening_is_one_clear_error(text, message):
    with pytest.raises(ValueError, match="^" + message.replace("(", r"\(")):
        Screening.parse(text)
    with pytest.raises(ValueError, match="screening iterations = -1: expected an integer >= 0"):
        Screening(-1, 2)


def test_screening_round_trips_through_its_text():
    assert Screening.parse("3:2") == Screening(3, 2) and str(Screening(3, 2)) == "3:2"
    assert Screening.parse("0:2") == Screening(0, 2)  # ranked at the start guesses
    assert Screening.parse("0:1:12") == Screening(0, 1, 12) and str(Screening(0, 1, 12)) == "0:1:12"


def test_a_rounds_trajectory_cap_lowers_the_options_own_only():
    options = PlanOptions(max_motion_iterations=40)
    assert motion_capped(options, None) is options
    assert motion_capped(options, 12) == options.replace(max_motion_iterations=12)
    assert motion_capped(options, 100) == options  # never above the options' own cap
