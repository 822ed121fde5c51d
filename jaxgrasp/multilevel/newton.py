"""Newton's method with a backtracking (Armijo) line search, as one `lax.while_loop`.

The loop is generic: it is given the value of the (reduced) objective, which may re-solve lower levels and
so carries their warm start `aux`, and a Newton system that returns the gradient and a descent direction.
"""

from __future__ import annotations

import dataclasses
import enum
from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp


class Status(enum.IntEnum):
    """Why a level's Newton loop stopped."""

    CONVERGED = 0
    MAX_STEPS = 1
    LOWER_NOT_CONVERGED = 2
    LINE_SEARCH_FAILED = 3
    NONFINITE = 4


@dataclasses.dataclass(frozen=True)
class NewtonOptions:
    """Static loop settings of one level (changing them recompiles; tolerances are traced arguments).

    - `max_steps`: Newton iterations at most (also the length of the recorded history).
    - `max_backtracks`: step halvings per line search before giving up.
    - `armijo`: sufficient-decrease constant c1 in f(x + t d) <= f(x) + c1 t g.d.
    - `objective_rtol`: also stop (converged) once a full step lowers f by less than objective_rtol (1 + |f|), or
      the model says the next one would (`stops`).
      Zero for levels whose stationarity the levels above rely on (the paper requires g = 0 there); a top
      level may use it, since its approximate Hessian converges only linearly.
    - `line_search_trials`: step sizes the line search evaluates at once (vmapped), m consecutive halvings
      per round, taking the longest one accepted. Every trial starts from the same warm start, so the step is
      the one backtracking in turn would take; what changes is the number of rounds run one after another.
      Under `vmap` over starts each round runs its lower-level solves as long as the slowest start's, so
      fewer rounds cut that lockstep; on a CPU core the extra trials only add work (keep 1 there).
    - `hinge_step`: after a line search that backtracked at least twice, try one more step: the minimiser along d
      of f(x) + t g.d + K max(0, t - t0)^2 fitted to the two shortest rejected trials (`hinge_step`), taken if
      it is lower than the accepted one. Where a squared-hinge penalty switches on along d (a bound the Newton
      model does not see yet), backtracking alone lands short of it and the next iterations creep up to it;
      this step lands on it. Where the rise is smooth the fit is the quadratic model's minimiser (t0 = 0).
    """

    max_steps: int = 50
    max_backtracks: int = 30
    armijo: float = 1e-4
    objective_rtol: float = 0.0
    line_search_trials: int = 1
    hinge_step: bool = False


class History(NamedTuple):
    """Per-iteration record (entry 0 is the initial guess; unused entries are NaN / 0)."""

    objective: jax.Array  # (max_steps + 1,)
    grad_norm: jax.Array  # (max_steps + 1,)
    step_size: jax.Array  # (max_steps + 1,)
    lower_iterations: jax.Array  # (max_steps + 1,) int: Newton steps spent in the levels below, every trial


class NewtonStats(NamedTuple):
    status: jax.Array  # int Status
    iterations: jax.Array  # int
    grad_norm: jax.Array
    objective: jax.Array
    lower_iterations: jax.Array  # int: total over all lower solves of this loop
    lower_ok: jax.Array  # bool: the lower levels converged at the returned point
    history: History


class LowerReport(NamedTuple):
    """What a value evaluation reports about the levels it re-solved."""

    ok: jax.Array  # bool: every lower level converged
    iterations: jax.Array  # int


ValueFn = Callable[[Any, Any], tuple[jax.Array, Any, LowerReport]]
SystemFn = Callable[[Any, Any], tuple[Any, Any]]


def _dot(a, b):
    return sum(jnp.vdot(x, y) for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b), strict=True))


def _norm(a):
    return jnp.sqrt(_dot(a, a))


def stops(options: NewtonOptions, tol, it, g, d, f, last_gain, full_step):
    """Whether a Newton loop is done at iterate `it` (objective `f`, gradient `g`, next direction `d`): its gradient
    norm is within `tol`, or, with `objective_rtol`, a full step gains less than objective_rtol (1 + |f|): the
    last one did (`last_gain`, where `full_step`), or the next one would by the model. The model's gain along d
    is at most -g.d for any step up to the full one (its Hessian is positive definite), so that test stops one
    iteration sooner than the realised gain, without the step (a line search and the levels below re-solved)
    and the Newton system after it."""
    done = _norm(g) <= tol
    if options.objective_rtol > 0:  # static option
        small = options.objective_rtol * (1 + jnp.abs(f))
        done = done | ((it > 0) & full_step & (last_gain <= small)) | (-_dot(g, d) <= small)
    return done


def hinge_step(slope, rejected):
    """The minimiser along d of the model f + slope t + K max(0, t - t0)^2 through the two shortest rejected
    trials `rejected = (t1, e1, t2, e2)` (t1 < t2, e = f(t) - f - slope t their rise over the linear model), and
    whether the fit is usable (NaN inputs, or a rise that does not grow with t, give False)."""
    t1, e1, t2, e2 = rejected
    q1, q2 = jnp.sqrt(jnp.maximum(e1, 0.0)), jnp.sqrt(jnp.maximum(e2, 0.0))
    usable = jnp.isfinite(q1) & jnp.isfinite(q2) & (q1 > 0) & (q2 > q1) & (t2 > t1) & (slope < 0)
    rate = jnp.where(usable, (q2 - q1) / jnp.where(usable, t2 - t1, 1.0), 1.0)  # sqrt(K)
    return t1 - q1 / rate - slope / (2 * rate**2), usable


def no_rejections(dtype):
    """`hinge_step`'s input before any trial is rejected (unusable)."""
    nan = jnp.asarray(jnp.nan, dtype)
    return nan, nan, nan, nan


def pushed_rejection(rejected, t, f_t, f0, slope, now):
    """`rejected` after the trial (t, f_t) when `now`: it becomes the shortest, its rise over the linear model
    f0 + slope t kept (inf where f_t is not finite)."""
    e_t = jnp.where(jnp.isfinite(f_t), f_t - f0 - slope * t, jnp.inf)
    return jax.tree.map(lambda a, b: jnp.where(now, a, b), (t, e_t, rejected[0], rejected[1]), rejected)


def newton_minimize(
    value_fn: ValueFn,
    system_fn: SystemFn,
    x0: Any,
    aux0: Any,
    tol: jax.Array,
    options: NewtonOptions,
    memory0: Any = None,
    step_limit: jax.Array | None = None,
    predicts_aux: bool = False,
) -> tuple[Any, Any, NewtonStats]:
    """Minimise `value_fn(x, aux)[0]` from `x0`.

    `value_fn(x, aux_warm) -> (f, aux, report)` evaluates the objective (re-solving lower levels from the
    warm start `aux_warm`); `system_fn(x, aux) -> (g, d)` gives the gradient and a descent direction.
    With `memory0` (e.g. a secant correction's state), `system_fn(x, aux, memory) -> (g, d, memory)` instead,
    and the memory of each accepted iterate is passed to the next.
    With `predicts_aux`, `system_fn` also returns, last, the first-order change d_aux of `aux` along d, and a
    trial x + t d is evaluated from the warm start aux + t d_aux instead of aux (a predictor for the levels below).
    Stops when ||g|| <= tol, or after `step_limit` iterations (traced, at most `options.max_steps`, which sizes the
    history: one program serves every cap). A start stopped by a `step_limit` below `max_steps` ends without the
    Newton system at its last iterate: its gradient is NaN and its status MAX_STEPS (a caller that continues it
    computes the system there). Returns the minimiser, its `aux`, and statistics with the history.

    Each function has a single call site: iteration 0 is a zero step (d = 0 is accepted against f = +inf),
    which evaluates the initial point. Nested levels are traced (and compiled) once instead of twice.
    """
    dtype = jnp.result_type(*jax.tree.leaves(x0))
    size = options.max_steps + 1
    nan = jnp.full((size,), jnp.nan, dtype)
    zeros = jax.tree.map(jnp.zeros_like, x0)

    class State(NamedTuple):
        x: Any
        aux: Any
        f: jax.Array
        g: Any
        d: Any
        it: jax.Array  # index of the last evaluated iterate (-1 before the first)
        status: jax.Array  # -1 while running
        lower_ok: jax.Array
        lower_iterations: jax.Array
        history: History
        memory: Any
        d_aux: Any  # the warm start's change along d

    state = State(
        x0,
        aux0,
        jnp.asarray(jnp.inf, dtype),
        zeros,
        zeros,
        jnp.int32(-1),
        jnp.int32(-1),
        jnp.bool_(True),
        jnp.int32(0),
        History(nan, nan, nan, jnp.zeros(size, jnp.int32)),
        () if memory0 is None else memory0,
        jax.tree.map(jnp.zeros_like, aux0) if predicts_aux else (),
    )

    limit = options.max_steps if step_limit is None else jnp.minimum(step_limit, options.max_steps)

    def running(s: State):
        return (s.status < 0) & (s.it < limit)

    trials = options.line_search_trials
    hinge = options.hinge_step

    def line_search(s: State):
        slope = _dot(s.g, s.d)
        # Near the optimum the decrease c1 t g.d falls below rounding noise in f; tolerate that noise
        # so that a converging Newton step is not rejected.
        noise = 64 * jnp.finfo(dtype).eps * (1 + jnp.abs(jnp.where(jnp.isfinite(s.f), s.f, 0.0)))

        def refinement(c):  # the hinge step to try after an accepted one, and whether to try it
            t, _, accepted, *_, rejected, refined = c
            t_h, usable = hinge_step(slope, rejected)
            return t_h, hinge & accepted & ~refined & usable & (t_h > t) & (t_h < rejected[0])

        def cond(c):
            _, k, accepted, *_ = c
            # `running(s)` always holds when the loop runs unbatched. Under `vmap` the outer loop runs the
            # body for every start until all are done, and a done start must not keep re-solving the levels
            # below in its line search: that work is thrown away, and the batch would wait for it.
            return ((~accepted & (k < options.max_backtracks)) | refinement(c)[1]) & running(s)

        def trial(t):
            x_t = jax.tree.map(lambda x, d: x + t * d, s.x, s.d)
            warm = jax.tree.map(lambda a, da: a + t * da, s.aux, s.d_aux) if predicts_aux else s.aux
            f_t, aux_t, report = value_fn(x_t, warm)
            ok = jnp.isfinite(f_t) & (f_t <= s.f + options.armijo * t * slope + noise)
            return ok, x_t, f_t, (aux_t, report.ok), report.iterations

        def body(c):
            # Before a step is accepted, a backtracking round; after, the one hinge-step trial (`refinement`).
            # Both evaluate the same trial function: the levels below are traced once.
            t, k, accepted, x_a, f_a, aux_a, iters, rejected, refined = c
            refining = accepted
            t_h = refinement(c)[0]
            ts = jnp.where(refining, t_h, t * 0.5 ** jnp.arange(trials, dtype=dtype))
            if trials == 1:  # static
                ok, x_t, f_t, aux_t, spent = jax.tree.map(lambda a: a[None], trial(ts[0]))
            else:  # when refining, every lane tries the same step, so the steps are those of trials == 1
                ok, x_t, f_t, aux_t, spent = jax.vmap(trial)(ts)
            oks = ok & (k + jnp.arange(trials) < options.max_backtracks)
            found = jnp.any(oks)
            pick = jnp.where(refining, 0, jnp.where(found, jnp.argmax(oks), trials - 1))  # the longest accepted
            take = lambda tree: jax.tree.map(lambda a: a[pick], tree)  # noqa: E731
            if hinge:  # static
                for i in range(trials):  # the trials longer than the picked one were rejected, longest first
                    rejected = pushed_rejection(rejected, ts[i], f_t[i], s.f, slope, ~refining & ((i < pick) | ~found))
            x_t, f_t, aux_t, ok_t = take((x_t, f_t, aux_t, ok))
            spent = iters + jnp.sum(spent, dtype=jnp.int32)
            replace = jnp.where(refining, ok_t & (f_t < f_a), True)
            keep = lambda new, old: jax.tree.map(lambda a, b: jnp.where(replace, a, b), new, old)  # noqa: E731
            t_next = jnp.where(refining, t_h, jnp.where(found, ts[pick], 0.5 * ts[-1]))
            return (
                keep(t_next, t),
                jnp.where(refining, k, k + trials),
                refining | found,
                keep(x_t, x_a),
                keep(f_t, f_a),
                keep(aux_t, aux_a),
                spent,
                rejected,
                refined | refining,
            )

        init = (
            jnp.ones((), dtype),
            jnp.int32(0),
            jnp.bool_(False),
            s.x,
            s.f,
            (s.aux, s.lower_ok),
            jnp.int32(0),
            no_rejections(dtype),
            jnp.bool_(False),
        )
        t, _, accepted, x_t, f_t, (aux_t, ok_t), iters, *_ = jax.lax.while_loop(cond, body, init)
        return t, accepted, x_t, f_t, aux_t, ok_t, iters

    def system(s: State, x_t, aux_t):
        out = system_fn(x_t, aux_t) if memory0 is None else system_fn(x_t, aux_t, s.memory)
        return out[0], out[1], () if memory0 is None else out[2], out[-1] if predicts_aux else s.d_aux

    def no_system(s: State, x_t, aux_t):  # the gradient is not known: NaN
        return jax.tree.map(lambda a: jnp.full_like(a, jnp.nan), x_t), zeros, s.memory, s.d_aux

    def body(s: State):
        t, accepted, x_t, f_t, aux_t, ok_t, iters = line_search(s)
        it = s.it + 1
        # At a caller's cap (`step_limit` below `max_steps`: a screening round, continued by the caller, which
        # computes the system there anyway) the last iterate's system would serve only the stopping test.
        if step_limit is None:  # static
            at_cap = jnp.bool_(False)
            g_t, d_t, memory_t, d_aux_t = system(s, x_t, aux_t)
        else:
            at_cap = (it >= limit) & (limit < options.max_steps)
            g_t, d_t, memory_t, d_aux_t = jax.lax.cond(at_cap, no_system, system, s, x_t, aux_t)
        gnorm = _norm(g_t)
        failed = jnp.where(it == 0, Status.NONFINITE, Status.LINE_SEARCH_FAILED)
        done = stops(options, tol, it, g_t, d_t, f_t, s.f - f_t, t == 1)
        finite = jnp.isfinite(gnorm) | at_cap
        status = jnp.where(
            ~accepted,
            failed,
            jnp.where(~finite, Status.NONFINITE, jnp.where(done & ~at_cap, Status.CONVERGED, -1)),
        ).astype(jnp.int32)
        keep = lambda new, old: jax.tree.map(lambda a, b: jnp.where(accepted, a, b), new, old)  # noqa: E731
        h = s.history
        history = History(
            h.objective.at[it].set(jnp.where(accepted, f_t, s.f)),
            h.grad_norm.at[it].set(jnp.where(accepted, gnorm, _norm(s.g))),
            h.step_size.at[it].set(jnp.where(accepted & (it > 0), t, 0.0)),
            h.lower_iterations.at[it].set(iters),
        )
        return State(
            keep(x_t, s.x),
            keep(aux_t, s.aux),
            jnp.where(accepted, f_t, s.f),
            keep(g_t, s.g),
            keep(d_t, s.d),
            it,
            status,
            jnp.where(accepted, ok_t, s.lower_ok),
            s.lower_iterations + iters,
            history,
            keep(memory_t, s.memory),
            keep(d_aux_t, s.d_aux),
        )

    s = jax.lax.while_loop(running, body, state)
    status = jnp.where(s.status < 0, Status.MAX_STEPS, s.status)
    status = jnp.where((status == Status.CONVERGED) & ~s.lower_ok, Status.LOWER_NOT_CONVERGED, status)
    stats = NewtonStats(
        status.astype(jnp.int32), jnp.maximum(s.it, 0), _norm(s.g), s.f, s.lower_iterations, s.lower_ok, s.history
    )
    return s.x, s.aux, stats
