"""`PlanResult`: what a plan returns, in numpy and plain Python, with JSON output."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from ..errors import PlanFileError

STATUS_NAMES = {
    0: "converged",
    1: "max_iterations",
    2: "lower_level_not_converged",
    3: "line_search_failed",
    4: "nonfinite",
    5: "screened_out",  # a start dropped by a screened multi-start (planner.screening)
}
IK_POSITION_TOLERANCE_MM = 1.0
IK_ANGLE_TOLERANCE_DEG = 1.0
PENETRATION_TOLERANCE_M = 1e-4


@dataclasses.dataclass
class PlanResult:
    """A plan: grasps, keyframes, trajectory, convergence history and diagnostics.

    `status` is one of converged, max_iterations, lower_level_not_converged, line_search_failed, nonfinite,
    or infeasible (the solver stopped but an IK residual exceeds 1 mm / 1 degree or spheres penetrate).
    """

    scene: str
    robot: str
    status: str
    solver_status: str
    grasps: list[dict]  # task, block, arm, x, y, theta, inside (the grasp point lies on the block side)
    handovers: list[dict]  # task, step, position, quat
    keyframes: list[dict]  # arm, step, kind, task, q
    joint_names: list[str]
    arm_joints: dict[str, list[int]]  # arm name -> its columns of `trajectory`
    trajectory: np.ndarray  # (n + 1, dof)
    objective: float
    iterations: int
    history: dict[str, np.ndarray]  # objective, grad_norm, step_size, inner_iterations per top iteration
    costs: dict[str, float]
    ik_position_error_mm: np.ndarray  # (keyframes,)
    ik_angle_error_deg: np.ndarray
    clearance: np.ndarray  # (n + 1,) smallest sphere clearance per step, m
    solve_time_s: float  # the solve alone, compilation excluded
    compile_time_s: float  # ahead-of-time compilation for this call (0 when reused from an earlier one)
    starts: dict  # objectives, statuses (screened_out: dropped by a screened solve), best
    x_top: np.ndarray = dataclasses.field(repr=False)
    x_pose: np.ndarray = dataclasses.field(repr=False)

    @property
    def min_clearance(self) -> float:
        return float(np.min(self.clearance))

    @property
    def feasible(self) -> bool:
        return feasible(self.ik_position_error_mm, self.ik_angle_error_deg, self.min_clearance)

    def to_dict(self) -> dict:
        out = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            out[f.name] = _plain(value)
        out["min_clearance"] = self.min_clearance
        out["feasible"] = self.feasible
        out["arm_trajectories"] = {
            arm: dict(joints=[self.joint_names[j] for j in cols], q=_plain(self.trajectory[:, cols]))
            for arm, cols in self.arm_joints.items()
        }
        return out

    def save_json(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(self.to_dict(), indent=1))

    @classmethod
    def load_json(cls, path: str | Path) -> PlanResult:
        """A plan written by `save_json` (`jaxgrasp plan`'s plan.json); PlanFileError if the file is not one."""
        if not isinstance(path, str | Path):
            raise PlanFileError(f"path: expected the path of a plan.json, got {type(path).__name__}")
        path = Path(path)
        try:
            data = json.loads(path.read_text())
        except OSError as err:
            raise PlanFileError(f"{path}: cannot read it ({err.strerror})") from None
        except (json.JSONDecodeError, UnicodeDecodeError) as err:
            raise PlanFileError(f"{path}: not JSON ({err}); expected a plan.json written by `jaxgrasp plan`") from None
        names = [f.name for f in dataclasses.fields(cls)]
        missing = [name for name in names if not isinstance(data, dict) or name not in data]
        if missing:
            raise PlanFileError(
                f"{path}: no field {missing[0]!r}; expected a plan.json written by `jaxgrasp plan` (or save_json)"
            )
        values = {name: data[name] for name in names}

        def array(value, where):
            try:  # JSON has no NaN: save_json wrote non-finite numbers as null, which float arrays read as NaN
                return np.array(value, dtype=float)
            except (TypeError, ValueError):
                raise PlanFileError(f"{path}: field {where!r} is not a numeric array") from None

        for name in ("trajectory", "ik_position_error_mm", "ik_angle_error_deg", "clearance", "x_top", "x_pose"):
            values[name] = array(values[name], name)
        try:  # the nested records: a missing key or a wrong type is a malformed file, not a crash
            values["history"] = {key: array(v, f"history.{key}") for key, v in dict(values["history"]).items()}
            for i, keyframe in enumerate(values["keyframes"]):
                keyframe["q"] = array(keyframe["q"], f"keyframes[{i}].q")
            for i, handover in enumerate(values["handovers"]):
                for key in ("position", "quat"):
                    handover[key] = array(handover[key], f"handovers[{i}].{key}")
            starts = values["starts"]
            values["starts"] = dict(starts, objectives=array(starts["objectives"], "starts.objectives"))
        except (KeyError, TypeError, ValueError) as err:
            raise PlanFileError(
                f"{path}: malformed history, keyframes, handovers or starts ({type(err).__name__}: {err}); "
                "expected a plan.json written by `jaxgrasp plan`"
            ) from None
        _check_consistent(path, values)
        return cls(**values)


HISTORY_FIELDS = ("objective", "grad_norm", "step_size", "inner_iterations")


def _check_consistent(path: Path, values: dict) -> None:
    """PlanFileError unless a plan's arrays fit one another (what the pictures read: history, trajectory, joints,
    keyframe steps), so that a hand-edited or truncated file is refused before anything is written."""

    def refuse(what: str):
        raise PlanFileError(f"{path}: {what}; expected a plan.json written by `jaxgrasp plan`")

    lengths = set()
    for key in HISTORY_FIELDS:
        if key not in values["history"] or values["history"][key].ndim != 1:
            refuse(f"history.{key} is missing or not a list of numbers")
        lengths.add(values["history"][key].shape[0])
    if len(lengths) != 1 or 0 in lengths:
        refuse(f"history fields {', '.join(HISTORY_FIELDS)} must be non-empty lists of one length")
    trajectory, names = values["trajectory"], values["joint_names"]
    if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
        refuse("joint_names is not a non-empty list of joint names")
    if trajectory.ndim != 2 or trajectory.shape[0] < 2 or trajectory.shape[1] != len(names):
        refuse(f"trajectory has shape {trajectory.shape}, not (n + 1, {len(names)}) for the {len(names)} joint names")
    dof = trajectory.shape[1]
    columns = values["arm_joints"]
    if not isinstance(columns, dict) or not all(
        isinstance(c, list) and all(isinstance(j, int) and 0 <= j < dof for j in c) for c in columns.values()
    ):
        refuse(f"arm_joints is not a table of each arm's trajectory columns (0..{dof - 1})")
    if not isinstance(values["grasps"], list) or not all(isinstance(g, dict) for g in values["grasps"]):
        refuse("grasps is not a list of grasp records")
    for name in ("objective", "solve_time_s", "compile_time_s"):
        if values[name] is not None and (isinstance(values[name], bool) or not isinstance(values[name], int | float)):
            refuse(f"{name} = {values[name]!r} is not a number")
    for i, keyframe in enumerate(values["keyframes"]):
        step = keyframe.get("step") if isinstance(keyframe, dict) else None
        if isinstance(step, bool) or not isinstance(step, int) or not 0 <= step < trajectory.shape[0]:
            refuse(f"keyframes[{i}].step = {step!r} is not a step of the {trajectory.shape[0]}-row trajectory")


def feasible(ik_mm, ik_deg, min_clearance) -> bool:
    return bool(
        np.max(ik_mm, initial=0) <= IK_POSITION_TOLERANCE_MM
        and np.max(ik_deg, initial=0) <= IK_ANGLE_TOLERANCE_DEG
        and min_clearance >= -PENETRATION_TOLERANCE_M
    )


def _plain(value):
    if isinstance(value, np.ndarray):
        return np.where(np.isfinite(value), value, None).tolist() if value.dtype.kind == "f" else value.tolist()
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value
