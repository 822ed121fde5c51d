"""A batch of starts solved by one flat loop, each start at its own place in its own nested solve.

Under `vmap`, `MultilevelProblem.solve` runs its nested loops in lockstep: every loop of every level runs as
long as its slowest start, and those maxima multiply across the levels. `solve_flat` runs one
`lax.while_loop` over the whole batch instead. Each lane (a start's top-level line-search trial) holds the
Newton state of the lower level it is solving; every iteration of the loop gives each lane one line-search
round and Newton system of that level, lets each start whose trials are all solved take its top-level
line-search decision, and computes the top-level Newton systems of the starts that accepted a step. Each
piece (a level's rounds; the top systems, sensitivities through the levels below: the costly part) is computed
only in iterations where some lane or start needs it, in a branch taken at batch level, and (`system_share`,
`lower_share`) for a gathered share of the starts or lanes that need it, the longest-waiting first, in a batch
of the narrowest of `widths` batch widths that holds them (once most starts are done, a narrow one). A start's
iterates are those `MultilevelProblem.solve` takes from its guess; what changes is that no start waits for
another's inner loops, so the batch takes as many loop iterations as its slowest start needs in all, not the
product of per-loop maxima.

Stacks it solves: every level between the bottom and the top has `uses_lower=False`, so a top-level trial point
is evaluated by solving the levels below one after the other, top down; those levels use the Newton system of
their Hessian strategy (no exact or secant variant there).
"""

from __future__ import annotations

import functools
import math
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from .levels import MultilevelProblem, Solution
from .newton import (
    History,
    NewtonOptions,
    NewtonStats,
    Status,
    _dot,
    _norm,
    hinge_step,
    no_rejections,
    pushed_rejection,
    stops,
)

_SEARCH, _SYSTEM, _DONE = 0, 1, 2  # a start's phase


class _LevelLoop(NamedTuple):
    """One lower level's Newton loop in one lane (the state `newton_minimize` carries, plus its line search)."""

    x: Any
    f: jax.Array
    g: Any
    d: Any
    t: jax.Array  # the next line-search round's longest step
    backtracks: jax.Array  # trials spent in this line search
    it: jax.Array  # index of the last evaluated iterate (-1 before the first)
    status: jax.Array  # -1 while running


class _Lane(NamedTuple):
    """A top-level trial point and the lower levels being solved for it (bottom first)."""

    loops: tuple[_LevelLoop, ...]
    current: jax.Array  # the level being solved; -1 once all are done
    x_top: Any
    f_top: jax.Array  # the top objective at the solved lowers (valid once current == -1)
    waited: jax.Array  # loop iterations it has waited for a round of its level (the longest-waiting go first)


class _Start(NamedTuple):
    """The top level's Newton loop of one start."""

    x: Any
    lowers: tuple
    d_lowers: tuple  # the lowers' first-order change along d: the trials' warm starts move along it
    f: jax.Array
    g: Any
    d: Any
    memory: Any
    it: jax.Array
    status: jax.Array
    lower_ok: jax.Array
    lower_iterations: jax.Array
    history: History
    phase: jax.Array
    t: jax.Array  # the current line-search round's longest step
    backtracks: jax.Array
    step: jax.Array  # the accepted step size, until its Newton system is computed
    spent: jax.Array  # lower-level iterations of the current line search
    rejected: tuple  # the two shortest rejected trials of the line search (`newton.hinge_step`)
    refining: jax.Array  # the lanes evaluate the hinge step; the accepted point waits in `candidate`
    candidate: tuple  # (x, lowers, f, lower_ok, step) accepted before the hinge step
    waited: jax.Array  # loop iterations spent waiting for its Newton system (the longest-waiting go first)


def _scoped(name: str):
    """Runs a piece of the loop under a named scope, so that a profile attributes its kernels to it."""

    def wrap(fn):
        @functools.wraps(fn)
        def scoped(*args, **kwargs):
            with jax.named_scope(f"flat_{name}"):
                return fn(*args, **kwargs)

        return scoped

    return wrap


# Each narrower width of a gathered piece is this many times narrower than the one above.
_WIDTH_RATIO = 8


def _widths(widest: int, count: int) -> tuple[int, ...]:
    """`count` batch widths from `widest` down, each `_WIDTH_RATIO` times narrower (at least 1), without repeats."""
    return tuple(dict.fromkeys(max(1, -(-widest // _WIDTH_RATIO**i)) for i in range(count)))


def _gathered(need, waited, widths, compute, current):
    """`current` (a pytree, leading axis: rows) with the rows that `need` a piece recomputed, and the mask of
    the recomputed rows.

    `compute(rows)` gives the new values of those rows (a batch of `len(rows)`). At most `widths[0]` rows are
    recomputed, the longest-`waited` first, in a batch of the narrowest of `widths` (descending) that holds them
    all: a branch per width, taken at batch level, so that an iteration where few rows need the piece costs a
    narrow batch, and one where none do costs nothing.
    """
    num_rows = need.shape[0]
    count = jnp.sum(need)

    def at_width(w):
        def run():
            rows = jnp.arange(num_rows) if w == num_rows else jax.lax.top_k(jnp.where(need, waited, -1), w)[1]
            picked = jnp.zeros_like(need).at[rows].set(need[rows])
            new = jax.tree.map(lambda full, part: full.at[rows].set(part), current, compute(rows))
            return _where_rows(picked, new, current), picked

        return run

    ascending = widths[::-1]
    wider = jnp.sum(count > jnp.asarray(ascending))  # widths too narrow for every needing row
    index = jnp.where(count == 0, 0, 1 + jnp.minimum(wider, len(widths) - 1))
    return jax.lax.switch(index, [lambda: (current, jnp.zeros_like(need))] + [at_width(w) for w in ascending])


def _where(cond, new, old):
    return jax.tree.map(lambda a, b: jnp.where(cond, a, b), new, old)


def _where_rows(cond, new, old):
    """Per leading index i: new[i] where cond[i], else old[i]."""
    return jax.tree.map(lambda a, b: jnp.where(cond.reshape(cond.shape + (1,) * (a.ndim - cond.ndim)), a, b), new, old)


def _noise(f, dtype):
    # As in `newton_minimize`: tolerate rounding noise in f near the optimum.
    return 64 * jnp.finfo(dtype).eps * (1 + jnp.abs(jnp.where(jnp.isfinite(f), f, 0.0)))


def _pick_trial(oks, ts, trials):
    """The longest accepted of `trials` consecutive halvings, else the shortest, and the next round's step."""
    ok = jnp.any(oks)
    pick = jnp.where(ok, jnp.argmax(oks), trials - 1)
    return ok, pick, jnp.where(ok, ts[pick], 0.5 * ts[-1])


def _fresh_loop(x0, dtype) -> _LevelLoop:
    zeros = jax.tree.map(jnp.zeros_like, x0)
    one, minus = jnp.ones((), dtype), jnp.int32(-1)
    return _LevelLoop(x0, jnp.asarray(jnp.inf, dtype), zeros, zeros, one, jnp.int32(0), minus, minus)


def _level_round(level, value, system, tol, loop: _LevelLoop, dtype) -> _LevelLoop:
    """One line-search round of a lower level's Newton loop and, if a step is accepted, its next Newton system.

    The same decisions as one round of `newton_minimize`'s line search followed by its iteration's end.
    """
    opts: NewtonOptions = level.options
    trials = opts.line_search_trials
    slope = _dot(loop.g, loop.d)
    ts = loop.t * 0.5 ** jnp.arange(trials, dtype=dtype)

    def trial(t):
        x_t = jax.tree.map(lambda x, d: x + t * d, loop.x, loop.d)
        f_t = value(x_t)
        ok = jnp.isfinite(f_t) & (f_t <= loop.f + opts.armijo * t * slope + _noise(loop.f, dtype))
        return ok, x_t, f_t

    oks, x_ts, f_ts = jax.vmap(trial)(ts)
    oks = oks & (loop.backtracks + jnp.arange(trials) < opts.max_backtracks)
    accepted, pick, t_next = _pick_trial(oks, ts, trials)
    x_t, f_t = jax.tree.map(lambda a: a[pick], x_ts), f_ts[pick]
    g_t, d_t = system(x_t)
    backtracks = loop.backtracks + trials
    exhausted = ~accepted & (backtracks >= opts.max_backtracks)
    it = loop.it + 1
    gnorm = _norm(g_t)
    done = stops(opts, tol, it, g_t, d_t, f_t, loop.f - f_t, t_next == 1)
    stepped = jnp.where(~jnp.isfinite(gnorm), Status.NONFINITE, jnp.where(done, Status.CONVERGED, -1))
    stepped = jnp.where((stepped < 0) & (it >= opts.max_steps), Status.MAX_STEPS, stepped)
    failed = jnp.where(it == 0, Status.NONFINITE, Status.LINE_SEARCH_FAILED)
    status = jnp.where(accepted, stepped, jnp.where(exhausted, failed, -1)).astype(jnp.int32)
    return _LevelLoop(
        _where(accepted, x_t, loop.x),
        jnp.where(accepted, f_t, loop.f),
        _where(accepted, g_t, loop.g),
        _where(accepted, d_t, loop.d),
        jnp.where(accepted, jnp.ones((), dtype), t_next),
        jnp.where(accepted, 0, backtracks),
        jnp.where(accepted | exhausted, it, loop.it),
        status,
    )


def solve_flat(
    problem: MultilevelProblem,
    x_top0,
    lowers_warm,
    params,
    tols,
    system_quorum: float = 0.0,
    top_steps=None,
    system_share: float = 1.0,
    lower_share: float = 1.0,
    widths: int = 1,
) -> Solution:
    """Solve `problem` from a batch of top-level guesses `x_top0` (leading axis: starts) with per-start lower
    warm starts `lowers_warm` (bottom first, same leading axis); `params` and `tols` are shared.

    `system_quorum` (static): the top-level Newton systems are computed once at least this fraction of the
    unfinished starts waits for one, or no lane has lower-level work left; 0 computes them as soon as any start
    needs one. Waiting starts stall, so it trades their loop iterations for fewer costly system rounds; the
    iterates are the same. `system_share` (static, in (0, 1]): a round computes the systems of at most
    ceil(system_share * starts) waiting starts, the longest-waiting first, so that it costs that many starts' systems
    rather than every start's (a branch computes a whole batch: with many starts some start waits in almost every
    iteration, and the systems, the costly part, ran for all of them each time). The iterates are the same again;
    the others wait. `lower_share` (static, in (0, 1]) does the same for each lower level's rounds: at most
    ceil(lower_share * lanes) lanes solving that level take a round per iteration. `widths` (static, at least 1):
    each of these pieces is compiled at that many batch widths, from its share's down, each 8 times narrower, and an
    iteration computes a piece at the narrowest width that holds every start or lane needing it: once most starts
    are done, the last ones' iterations cost a narrow batch rather than the share's. `top_steps` (traced; None: the
    top level's `max_steps`) caps the top-level iterations, as in `MultilevelProblem.solve` (a start stopped by a cap
    below `max_steps` ends without its last Newton system, its gradient NaN).

    Returns a `Solution` with a leading start axis, equal (to rounding) to `jax.vmap(problem.solve)`.
    """
    levels = problem.levels
    top_k = len(levels) - 1
    for k in range(1, top_k):
        if levels[k].uses_lower:
            raise ValueError(
                f"solve_flat: level {k} ({levels[k].name or 'unnamed'}) reads the levels below it (uses_lower=True);"
                " the flat loop solves only stacks whose levels between bottom and top have uses_lower=False"
            )
    for k in range(top_k):
        if getattr(levels[k].hessian, "exact", False) or getattr(levels[k].hessian, "secant", False):
            raise ValueError(f"solve_flat: level {k} uses an exact or secant Hessian; only the top level may")
        if levels[k].options.hinge_step:
            raise ValueError(f"solve_flat: level {k} takes hinge steps; only the top level may")
    top = levels[top_k]
    opts = top.options
    limit = opts.max_steps if top_steps is None else jnp.minimum(top_steps, opts.max_steps)
    trials = opts.line_search_trials
    dtype = jnp.result_type(*jax.tree.leaves(x_top0))
    num_starts = jax.tree.leaves(x_top0)[0].shape[0]
    for name, share in (("system_share", system_share), ("lower_share", lower_share)):
        if not 0 < share <= 1:
            raise ValueError(f"solve_flat: {name} = {share}: expected a number in (0, 1]")
    if not (isinstance(widths, int) and widths >= 1):
        raise ValueError(f"solve_flat: widths = {widths!r}: expected a whole number of at least 1")
    num_lanes = num_starts * trials
    system_widths = _widths(min(num_starts, math.ceil(system_share * num_starts)), widths)
    lane_widths = _widths(min(num_lanes, math.ceil(lower_share * num_lanes)), widths)
    value_widths = _widths(num_lanes, widths)
    _, top_system, memory_template, predicts = problem.newton_functions(
        top_k, jax.tree.map(lambda a: a[0], x_top0), (), params, tols
    )

    # -- lanes: the lower levels of one top-level trial ---------------------------------------------------
    def launch(x_top, lowers) -> _Lane:
        loops = tuple(_fresh_loop(x, dtype) for x in lowers)
        return _Lane(loops, jnp.int32(top_k - 1), x_top, jnp.asarray(jnp.inf, dtype), jnp.int32(0))

    def level_round(k: int, loops: tuple[_LevelLoop, ...], x_top) -> _LevelLoop:  # one lane
        uppers = (*(loop.x for loop in loops[k + 1 :]), x_top)
        warm_lowers = tuple(loop.x for loop in loops[:k])  # untouched while level k runs

        def value(x):
            return levels[k].objective(x, warm_lowers, uppers, params)

        def system(x):
            return levels[k].hessian.newton_system(levels[k].objective, None, x, warm_lowers, uppers, params)

        with jax.named_scope(f"flat_round_{levels[k].name or k}"):  # a profile attributes the kernels to it
            return _level_round(levels[k], value, system, tols[k], loops[k], dtype)

    def rows_of(tree):  # (starts, trials, ...) -> (lanes, ...)
        return jax.tree.map(lambda a: a.reshape(num_lanes, *a.shape[2:]), tree)

    def lanes_of(tree):  # (lanes, ...) -> (starts, trials, ...)
        return jax.tree.map(lambda a: a.reshape(num_starts, trials, *a.shape[1:]), tree)

    def lanes_round(lanes: _Lane) -> _Lane:  # every lane, leading axes (starts, trials)
        loops = list(lanes.loops)
        took_round = jnp.zeros_like(lanes.current, dtype=bool)
        for k in range(top_k - 1, -1, -1):
            # A level's round is computed only in iterations where some lane is solving it, for the longest-waiting
            # lanes solving it (at most `lower_share` of them).
            active = lanes.current == k

            def rounds(rows, k=k):
                part = jax.tree.map(lambda a: a[rows], rows_of((tuple(loops), lanes.x_top)))
                return jax.vmap(functools.partial(level_round, k))(*part)

            stepped, picked = _gathered(
                active.reshape(num_lanes), lanes.waited.reshape(num_lanes), lane_widths, rounds, rows_of(loops[k])
            )
            loops[k], picked = lanes_of(stepped), lanes_of(picked)
            took_round = took_round | picked
        status = jnp.stack([loop.status for loop in loops], axis=-1)
        status_now = jnp.take_along_axis(status, jnp.maximum(lanes.current, 0)[..., None], axis=-1)[..., 0]
        current = jnp.where((lanes.current >= 0) & (status_now >= 0), lanes.current - 1, lanes.current)
        solved = (lanes.current == 0) & (current < 0)
        lowers = tuple(loop.x for loop in loops)
        # Every lane solved this iteration gets its top objective (the widest width holds them all).
        values = _scoped("top_value")(lambda x, low: top.objective(x, low, (), params))
        values_of = lambda rows: jax.vmap(values)(*jax.tree.map(lambda a: a[rows], rows_of((lanes.x_top, lowers))))  # noqa: E731
        no_wait = jnp.zeros(num_lanes, jnp.int32)
        f_top, _ = _gathered(solved.reshape(num_lanes), no_wait, value_widths, values_of, rows_of(lanes.f_top))
        waited = jnp.where(took_round | (current < 0), 0, lanes.waited + 1)
        return _Lane(tuple(loops), current, lanes.x_top, lanes_of(f_top), waited)

    def lane_report(lane: _Lane):
        ok = jnp.all(jnp.stack([loop.status == Status.CONVERGED for loop in lane.loops]))
        iterations = sum(jnp.maximum(loop.it, 0) for loop in lane.loops)
        return ok, iterations.astype(jnp.int32)

    def trial_steps(s: _Start):  # while refining, every lane tries the hinge step, as in `newton_minimize`
        return jnp.where(s.refining, s.t, s.t * 0.5 ** jnp.arange(trials, dtype=dtype))

    @_scoped("lanes_launch")
    def launch_round(s: _Start):
        ts = trial_steps(s)
        along = lambda t, a, da: jax.tree.map(lambda x, d: x + t * d, a, da)  # noqa: E731
        x_ts = jax.vmap(lambda t: along(t, s.x, s.d))(ts)
        return jax.vmap(launch)(x_ts, jax.vmap(lambda t: along(t, s.lowers, s.d_lowers))(ts))

    # -- the top level's line-search decision, once a start's trials are solved -----------------------------
    @_scoped("top_decision")
    def decide(s: _Start, lanes: _Lane) -> _Start:
        ts = trial_steps(s)
        slope = _dot(s.g, s.d)
        ok_low, spent = jax.vmap(lane_report)(lanes)
        armijo = jnp.isfinite(lanes.f_top) & (lanes.f_top <= s.f + opts.armijo * ts * slope + _noise(s.f, dtype))
        oks = armijo & (s.backtracks + jnp.arange(trials) < opts.max_backtracks)
        accepted, pick, t_next = _pick_trial(oks, ts, trials)
        take = lambda tree: jax.tree.map(lambda a: a[pick], tree)  # noqa: E731
        backtracks = s.backtracks + trials
        spent_all = s.spent + jnp.sum(spent, dtype=jnp.int32)
        trial_lowers = tuple(loop.x for loop in lanes.loops)
        rejected = s.rejected
        if opts.hinge_step:  # static; as in `newton_minimize`, the trials longer than the picked one, longest first
            for i in range(trials):
                rejected = pushed_rejection(rejected, ts[i], lanes.f_top[i], s.f, slope, (i < pick) | ~accepted)
        picked = (take(lanes.x_top), take(trial_lowers), lanes.f_top[pick], ok_low[pick], ts[pick])
        t_h, usable = hinge_step(slope, rejected)
        refine = opts.hinge_step & accepted & usable & (t_h > ts[pick]) & (t_h < rejected[0])
        # After the hinge step's round: the lower of it and the point accepted before it.
        better = armijo[0] & (lanes.f_top[0] < s.candidate[2])
        hinge_pick = (lanes.x_top[0], jax.tree.map(lambda a: a[0], trial_lowers), lanes.f_top[0], ok_low[0], ts[0])
        refined = _where(better, hinge_pick, s.candidate)
        picked = _where(s.refining, refined, picked)
        accepted = accepted | s.refining
        refine = refine & ~s.refining
        exhausted = ~accepted & (backtracks >= opts.max_backtracks)
        # A failed line search ends the loop as in `newton_minimize`: the iterate stays, the record says why.
        it = s.it + 1
        failed = jnp.where(it == 0, Status.NONFINITE, Status.LINE_SEARCH_FAILED).astype(jnp.int32)
        h = s.history
        failed_history = History(
            h.objective.at[it].set(s.f),
            h.grad_norm.at[it].set(_norm(s.g)),
            h.step_size.at[it].set(0.0),
            h.lower_iterations.at[it].set(spent_all),
        )
        on_fail = s._replace(
            it=it, status=failed, history=failed_history, lower_iterations=s.lower_iterations + spent_all, phase=_DONE
        )
        x_acc, lowers_acc, f_acc, ok_acc, step_acc = picked
        on_accept = s._replace(
            x=x_acc, lowers=lowers_acc, f=f_acc, lower_ok=ok_acc, step=step_acc, spent=spent_all, phase=_SYSTEM
        )
        on_refine = s._replace(t=t_h, spent=spent_all, rejected=rejected, refining=True, candidate=picked)
        on_retry = s._replace(t=t_next, backtracks=backtracks, spent=spent_all, rejected=rejected)
        return _where(refine, on_refine, _where(accepted, on_accept, _where(exhausted, on_fail, on_retry)))

    # -- the top level's Newton system at an accepted point ------------------------------------------------
    @_scoped("top_iteration_end")
    def finish_iteration(s: _Start, g_t, d_t, memory_t, d_lowers, at_cap) -> _Start:
        gnorm = _norm(g_t)
        it = s.it + 1
        previous = s.history.objective[jnp.maximum(s.it, 0)]  # the history holds the previous iterate's objective
        done = stops(opts, tols[top_k], it, g_t, d_t, s.f, previous - s.f, s.step == 1)
        status = jnp.where(~jnp.isfinite(gnorm), Status.NONFINITE, jnp.where(done, Status.CONVERGED, -1))
        status = jnp.where(at_cap, -1, status)
        status = status.astype(jnp.int32)
        h = s.history
        history = History(
            h.objective.at[it].set(s.f),
            h.grad_norm.at[it].set(gnorm),
            h.step_size.at[it].set(jnp.where(it > 0, s.step, 0.0)),
            h.lower_iterations.at[it].set(s.spent),
        )
        running = (status < 0) & (it < limit)
        return s._replace(
            g=g_t,
            d=d_t,
            d_lowers=d_lowers,
            memory=memory_t,
            it=it,
            status=status,
            lower_iterations=s.lower_iterations + s.spent,
            history=history,
            phase=jnp.where(running, _SEARCH, _DONE),
            t=jnp.ones((), dtype),
            backtracks=jnp.int32(0),
            spent=jnp.int32(0),
            rejected=no_rejections(dtype),
            refining=jnp.bool_(False),
            waited=jnp.int32(0),
        )

    @_scoped("top_system")
    def systems(s: _Start):
        out = top_system(s.x, s.lowers) if memory_template is None else top_system(s.x, s.lowers, s.memory)
        memory = s.memory if memory_template is None else out[2]
        # As in `newton_minimize`: the next trials start their lower solves from the prediction along d.
        return out[0], out[1], memory, out[-1] if predicts else s.d_lowers

    # -- the loop ----------------------------------------------------------------------------------------
    class State(NamedTuple):
        starts: _Start
        lanes: _Lane  # leading axes (starts, trials)

    size = opts.max_steps + 1
    nan = jnp.full((size,), jnp.nan, dtype)

    def initial_start(x0, lowers):
        zeros = jax.tree.map(jnp.zeros_like, x0)
        memory = () if memory_template is None else top.hessian.initial_memory(x0)
        return _Start(
            x0,
            lowers,
            jax.tree.map(jnp.zeros_like, lowers),
            jnp.asarray(jnp.inf, dtype),
            zeros,
            zeros,
            memory,
            jnp.int32(-1),
            jnp.int32(-1),
            jnp.bool_(True),
            jnp.int32(0),
            History(nan, nan, nan, jnp.zeros(size, jnp.int32)),
            jnp.int32(_SEARCH),
            jnp.ones((), dtype),
            jnp.int32(0),
            jnp.zeros((), dtype),
            jnp.int32(0),
            no_rejections(dtype),
            jnp.bool_(False),
            (x0, lowers, jnp.asarray(jnp.inf, dtype), jnp.bool_(True), jnp.zeros((), dtype)),
            jnp.int32(0),
        )

    starts0 = jax.vmap(initial_start)(x_top0, tuple(lowers_warm))
    state = State(starts0, jax.vmap(launch_round)(starts0))

    def body(state: State) -> State:
        starts = state.starts
        lanes = lanes_round(state.lanes)
        solved = (starts.phase == _SEARCH) & jnp.all(lanes.current < 0, axis=1)
        starts = _where_rows(solved, jax.vmap(decide)(starts, lanes), starts)
        waiting = starts.phase == _SYSTEM
        # As in `newton_minimize`: at a caller's cap a start ends without its system (gradient NaN).
        capped = jnp.zeros_like(waiting)
        if top_steps is not None:  # static
            capped = waiting & (starts.it + 1 >= limit) & (limit < opts.max_steps)
        waiting = waiting & ~capped
        busy = jnp.any((starts.phase == _SEARCH)[:, None] & (lanes.current >= 0))
        quorum = jnp.sum(waiting) >= system_quorum * jnp.sum(starts.phase != _DONE)
        run = jnp.any(waiting) & (quorum | ~busy)
        # The top-level systems run only in iterations that need them, for the longest-waiting starts.
        kept = (starts.g, starts.d, starts.memory, starts.d_lowers)
        systems_of = lambda rows: jax.vmap(systems)(jax.tree.map(lambda a: a[rows], starts))  # noqa: E731
        (g, d, memory, d_lowers), finished = _gathered(waiting & run, starts.waited, system_widths, systems_of, kept)
        if top_steps is not None:
            g = _where_rows(capped, jax.tree.map(lambda a: jnp.full_like(a, jnp.nan), g), g)
            d = _where_rows(capped, jax.tree.map(jnp.zeros_like, d), d)
            finished = finished | capped
        ended = jax.vmap(finish_iteration)(starts, g, d, memory, d_lowers, capped)
        starts = _where_rows(finished, ended, starts)
        starts = starts._replace(waited=jnp.where(starts.phase == _SYSTEM, starts.waited + 1, 0))
        relaunch = (solved | finished) & (starts.phase == _SEARCH)
        lanes = _where_rows(relaunch, jax.vmap(launch_round)(starts), lanes)
        return State(starts, lanes)

    final = jax.lax.while_loop(lambda st: jnp.any(st.starts.phase != _DONE), body, state).starts
    status = jnp.where(final.status < 0, Status.MAX_STEPS, final.status)
    status = jnp.where((status == Status.CONVERGED) & ~final.lower_ok, Status.LOWER_NOT_CONVERGED, status)
    stats = NewtonStats(
        status.astype(jnp.int32),
        jnp.maximum(final.it, 0),
        jax.vmap(_norm)(final.g),
        final.f,
        final.lower_iterations,
        final.lower_ok,
        final.history,
    )
    return Solution((*final.lowers, final.x), stats, final.lower_ok)
