"""Planner options: objective weights (traced: retuning never recompiles) and loop caps (static)."""

from __future__ import annotations

import dataclasses
import difflib
import math
import numbers
from collections.abc import Mapping

import jax
import numpy as np

from ..errors import JaxgraspError, SceneError
from ..scene.fields import scene_label, show

# How the motion level solves its block-banded Newton systems (multilevel.BandedHessian's `dense`).
MOTION_SOLVERS = ("banded", "dense")
# Which blocks the motion level's Newton steps factor (multilevel.BandedHessian's `exact_newton`).
MOTION_HESSIANS = ("exact", "gauss_newton")
# How a group of starts solved together runs its Newton loops (planner.solve.solve_group).
BATCH_LOOPS = ("auto", "flat", "nested")
# Upper bounds of the integer options: past them a plan's histories and trial batches outgrow any memory.
MAX_ITERATIONS = 10_000
MAX_LINE_SEARCH_TRIALS = 64
MAX_GATHER_WIDTHS = 4  # a width per branch copy of the costliest pieces: each adds to the compile time
_MOST = {
    "line_search_trials": MAX_LINE_SEARCH_TRIALS,
    "gather_widths": MAX_GATHER_WIDTHS,
    "seed": 2**31 - 1,
    "contact_window": MAX_ITERATIONS,
}
# m per rad: how far an angle of the top level counts in `max_grasp_step` (a 0.1 m lever arm, the scale at which
# the IK term weighs rotation errors)
ANGLE_LENGTH = 0.1


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Weights:
    """Objective weights and tolerances; every field but the two `*_smoothing` is a traced array leaf.

    Units: configurations in rad, lengths in m. Motion terms are time-normalised (see objectives.motion).
    """

    smooth: float = 1.0  # O_smooth, squared joint acceleration integrated over the motion
    slow: float = 1.0  # O_slow, squared joint velocity next to keyframes
    limits: float = 1e4  # joint-limit barriers B+ / B- (per rad^2)
    # rad: width of a C2 onset of the joint-limit barriers (0: the paper's); static like collision_smoothing.
    limits_smoothing: float = dataclasses.field(default=0.0, metadata=dict(static=True))
    collision: float = 1e4  # sphere-pair penetration B-_margin (per m^2, per step)
    collision_margin: float = 0.01  # m: pairs closer than this are penalised
    # m: width of a C2 onset of the collision penalty (0: the paper's B-_margin). Static, unlike the rest: it
    # picks the penalty's form, and a traced choice made the default form cost 15-20% more per plan.
    collision_smoothing: float = dataclasses.field(default=0.0, metadata=dict(static=True))
    ik: float = 1e5  # ||K(q) - T(p)||^2 (per m^2)
    ik_rotation_scale: float = 0.1  # m per unit of ||R - R_t||_F
    grasp: float = 1e5  # in-block penalty O_grasp (per m^2)
    grasp_margin: float = 0.012  # m: keeps the finger pads inside the block side along x
    grasp_margin_y: float = 0.002  # m: the same along y (the grasp depth)
    rest: float = 1e-3  # pulls keyframe configurations to home, resolving IK redundancy (use ~1 for 7-joint arms)
    keyframe_collision: float = 1.0  # factor on the collision weight at keyframes (mid level)
    handover_regularization: float = 1e-4  # keeps handover poses near their initial guess
    tol_motion: float = 1e-7  # gradient-norm tolerances, bottom to top
    tol_pose: float = 1e-7
    tol_grasp: float = 1e-4


@dataclasses.dataclass(frozen=True)
class PlanOptions:
    """Everything a plan can be tuned with. `weights` is traced; the caps and counts are static."""

    weights: Weights = Weights()
    max_iterations: int = 30  # top level (grasp) Newton iterations
    objective_rtol: float = 1e-6  # the top level also stops when a full step gains (or would) less than this, relative
    max_pose_iterations: int = 40
    # rad: the largest joint change of one keyframe's Newton step. From the home pose an unbounded step can
    # jump a wrist joint into its limit (docs/method.md, "Bounded keyframe steps").
    max_pose_step: float = 0.5
    max_motion_iterations: int = 40
    # m: the largest change of a grasp or handover variable in one top-level Newton step, angles counted at
    # ANGLE_LENGTH metres per rad. Far from a minimum a long step makes the line search re-solve the levels
    # below from far away, for each halving.
    max_grasp_step: float = 0.05
    # top level: factor on the step along directions of negative curvature (`DenseHessian.negative_stretch`; 1:
    # saddle-free Newton's). Starts turned ~0.25 rad off walk a concave stretch in short full steps: on 64 float32 UR5
    # starts 4 took 5.00 top-level iterations on average and 8 at most, against 5.44 and 11; but one start each of six
    # random tasks took as many iterations in all, and one of them ended in a worse minimum (benchmarks/RESULTS.md)
    negative_curvature_stretch: float = 1.0
    contact_window: int = 2  # steps around a pick/place/handover where the gripper may touch its block
    secant: bool = False  # top level: add a structured secant correction to the paper's Hessian approximation
    exact_hessian: bool = False  # top level: the exact total Hessian (tensor terms included) instead
    # top level: add the keyframe map's second-order (tensor) term to the paper's Hessian approximation (adjoint
    # method, `DenseHessian.tensor_levels`), which makes it the exact Hessian here (docs/method.md); false: the paper's
    keyframe_curvature: bool = True
    # top level: after a line search that backtracked twice, one more trial where a penalty switched on along the step
    # (`NewtonOptions.hinge_step`); false: plain backtracking
    hinge_step: bool = True
    line_search_trials: int = 1  # top level: step sizes tried at once per line-search round (NewtonOptions)
    motion_solver: str = "banded"  # motion level's Newton systems: "banded" (block scans) or "dense" (one Cholesky)
    # motion level's Newton steps: "gauss_newton" (2 J^T J: cheap steps, but only linear convergence where the
    # penalties stay active at the minimum) or "exact" (the exact Hessian where it is positive definite, else
    # Gauss-Newton's: about half the steps at about 1.8 times the cost each; docs/method.md)
    motion_hessian: str = "gauss_newton"
    # motion level's Gauss-Newton Jacobian and exact blocks: 0 = through every collision residual (jacfwd, forward
    # over reverse); k > 0 = only the residuals above zero, k per step at a time (`planner.contacts`), the same
    # blocks. 64: a 32-step UR5 round's Gauss-Newton terms in 1.7 against 4.8 ms on a CPU; 1024 H100 starts in 0.95
    # of the time with half the memory, and 0.88 again with the exact blocks from the contacts (benchmarks/RESULTS.md)
    contact_rows: int = 64
    # starts solved together: "nested" (vmapped loops, lockstep), "flat" (one loop), or "auto": nested for a group
    # of up to 16 starts, flat for more (planner.solve.group_loop)
    batch_loop: str = "auto"
    system_quorum: float = 0.0  # flat loop: share of unfinished starts that waits before top-level systems run
    # flat loop: top-level systems computed per loop iteration, as a share of the group's starts (the longest-waiting
    # first; multilevel.solve_flat); 1: every waiting start's at once. On an H100, 1024 UR5 starts took 15.3 s with
    # 1, 4.2 s with 1/8 or 1/32: with many starts some start waits in almost every iteration (benchmarks/RESULTS.md)
    system_share: float = 0.125
    # flat loop: the same for each lower level's line-search rounds, as a share of the lanes. There 1024 starts took
    # 4.07 s with 1, 3.77 s with 1/2, 4.66 s with 1/4 (the slowest starts' lower solves wait too long)
    lower_share: float = 0.5
    # flat loop: batch widths each gathered piece is compiled at, from its share's down, each 8 times narrower; an
    # iteration computes a piece at the narrowest that holds the starts needing it (multilevel.solve_flat). On an
    # H100 1024 starts took 2.64 s with 3, 3.80 s with 1 (the last starts' iterations ran at the share's width), for
    # 1.7 times the compile time
    gather_widths: int = 3
    seed: int = 0  # multi-start perturbations

    def __post_init__(self):
        # Built directly (PlanOptions(max_iterations=50)) as well as by from_dict and replace: every static
        # field is checked here. Weights are checked by from_dict and replace only: inside jit they are tracers.
        if not isinstance(self.weights, Weights):
            raise JaxgraspError(f"PlanOptions.weights: expected a Weights, got {type(self.weights).__name__}")
        for field in dataclasses.fields(self):
            if field.name != "weights":
                _checked(field.name, getattr(self, field.name), "PlanOptions", JaxgraspError)

    @classmethod
    def from_dict(cls, values: Mapping[str, object], where: str = "solver") -> PlanOptions:
        """Options from a flat mapping (a scene's `[solver]` table): weight names or the fields above."""
        if not isinstance(values, Mapping):
            raise SceneError(f"{where}: expected a table of options, got {type(values).__name__}")
        return cls()._changed(values, where, SceneError)

    def replace(self, **changes) -> PlanOptions:
        """These options with `changes` (weight names or the fields above), each checked as `from_dict` checks
        a scene's table (a JaxgraspError names the bad one); `weights=` takes a whole `Weights`."""
        return self._changed(changes, "PlanOptions", JaxgraspError)

    def _changed(self, changes: Mapping[str, object], where: str, error: type) -> PlanOptions:
        weights, static = {}, {}
        for key, value in changes.items():
            if key == "weights":
                if not isinstance(value, Weights):
                    raise error(f"{where}.weights: expected a Weights, got {type(value).__name__}")
                static[key] = value
            elif key in _WEIGHT_NAMES:
                weights[key] = _checked(key, value, where, error)
            else:
                static[key] = _checked(key, value, where, error)
        base = static.pop("weights", self.weights)
        return dataclasses.replace(self, weights=dataclasses.replace(base, **weights), **static)


_WEIGHT_NAMES = frozenset(f.name for f in dataclasses.fields(Weights))
_STATIC_NAMES = frozenset(f.name for f in dataclasses.fields(PlanOptions)) - {"weights"}
_CHOICES = {"motion_solver": MOTION_SOLVERS, "motion_hessian": MOTION_HESSIANS, "batch_loop": BATCH_LOOPS}


def _checked(key: str, value, where: str, error: type):
    """`value` of option `key` in its type, or `error` naming `where.key`, the value and what is expected."""

    def refuse(expected: str):
        return error(f"{where}.{key} = {show(value)}: expected {expected}")

    is_number = isinstance(value, numbers.Real) and not isinstance(value, bool)
    if key in _WEIGHT_NAMES:  # tolerances may be inf (never stop on that level's gradient); weights may not
        if not is_number or not value >= 0 or (math.isinf(value) and not key.startswith("tol_")):
            raise refuse("a non-negative number")
        return float(value)
    if key in ("objective_rtol", "system_quorum"):
        top = 1 if key == "system_quorum" else math.inf
        if not is_number or not 0 <= value <= top:
            raise refuse("a number from 0 to 1" if key == "system_quorum" else "a non-negative number")
        return float(value)
    if key in ("system_share", "lower_share"):
        if not is_number or not 0 < value <= 1:
            raise refuse("a number greater than 0, at most 1")
        return float(value)
    if key == "negative_curvature_stretch":
        if not is_number or not 1 <= value < math.inf:
            raise refuse("a finite number of at least 1 (1: saddle-free Newton's step)")
        return float(value)
    if key in ("max_pose_step", "max_grasp_step"):
        if not is_number or not value > 0:
            raise refuse(f"a positive number ({'rad' if key == 'max_pose_step' else 'm'})")
        return float(value)
    if key in _CHOICES:
        allowed = _CHOICES[key]
        if value not in allowed:
            quoted = [f'"{name}"' for name in allowed]
            raise refuse(", ".join(quoted[:-1]) + " or " + quoted[-1])
        return value
    if key in ("secant", "exact_hessian", "keyframe_curvature", "hinge_step"):
        if not isinstance(value, bool):
            raise refuse("true or false")
        return value
    if key in _STATIC_NAMES:
        least = 1 if key in ("line_search_trials", "gather_widths") else 0
        most = _MOST.get(key, MAX_ITERATIONS)
        if not isinstance(value, numbers.Integral) or isinstance(value, bool) or not least <= value <= most:
            raise refuse(f"an integer from {least} to {most}")
        return int(value)
    known = sorted(_WEIGHT_NAMES | _STATIC_NAMES)
    close = difflib.get_close_matches(key, known, n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else f"; known options: {', '.join(known)}"
    raise error(f"{where}.{key}: unknown solver option{hint}")


def check_weights(weights: Weights, where: str = "options.weights") -> None:
    """A JaxgraspError naming the first weight of `weights` that `PlanOptions.from_dict` would refuse.

    For a `Weights(...)` built directly, which is not checked when built since inside jit its fields are
    tracers; a traced field is skipped.
    """
    for field in dataclasses.fields(Weights):
        value = getattr(weights, field.name)
        if isinstance(value, jax.core.Tracer):
            continue
        try:
            entries = np.asarray(value, dtype=float).ravel().tolist()
        except (TypeError, ValueError):
            entries = [value]
        for entry in entries:
            _checked(field.name, entry, where, JaxgraspError)


def solver_options(scene) -> PlanOptions:
    """A scene's `[solver]` table as options (no device defaults: `plan.scene_options`); errors name its file."""
    return PlanOptions.from_dict(scene.solver, f"{scene_label(scene.source)}: solver")
