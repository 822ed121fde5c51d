"""Matplotlib figures of a plan: solver convergence, joint trajectories and joint velocities.

Figures are built on `matplotlib.figure.Figure` with the Agg canvas, so no pyplot state is created
and no display is needed.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from jaxgrasp.errors import JaxgraspError


def plot_convergence(objective: np.ndarray, grad_norm: np.ndarray, path: str | Path, title: str = "") -> None:
    """Plot the top-level objective and gradient norm per iteration, both on log scales.

    The left panel shows f_i - min_j f_j + eps, eps = 1e-12 * max(1, |min f|), so that the best
    iterate stays on the log axis and the approach to it is visible.

    Args:
        objective: (iters,) top-level objective values f_i.
        grad_norm: (iters,) norms of its gradient.
        path: PNG file to write.
        title: figure title.
    """
    objective = np.asarray(objective, dtype=float)
    grad_norm = np.asarray(grad_norm, dtype=float)
    if objective.ndim != 1 or grad_norm.shape != objective.shape:
        raise JaxgraspError(
            f"objective and grad_norm must be (iters,) of one length, got {objective.shape} and {grad_norm.shape}"
        )
    iters = np.arange(objective.shape[0])
    best = objective.min()
    fig = Figure(figsize=(9, 3.5), layout="constrained")
    ax_f, ax_g = fig.subplots(1, 2)
    ax_f.semilogy(iters, objective - best + 1e-12 * max(1.0, abs(best)), marker=".")
    ax_f.set(xlabel="iteration", ylabel="objective - min")
    ax_g.semilogy(iters, grad_norm, marker=".", color="tab:orange")
    ax_g.set(xlabel="iteration", ylabel="gradient norm")
    for ax in (ax_f, ax_g):
        ax.grid(True, which="both", alpha=0.3)
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    if title:
        fig.suptitle(title)
    _save(fig, path)


def plot_joints(
    trajectory: np.ndarray,
    joint_names: Sequence[str],
    path: str | Path,
    keyframe_steps: Sequence[int] = (),
    q_min: np.ndarray | None = None,
    q_max: np.ndarray | None = None,
) -> None:
    """Plot every joint angle against the step, one panel per joint.

    Args:
        trajectory: (n+1, dof) joint angles [rad] at steps 0..n.
        joint_names: (dof,) panel titles.
        path: PNG file to write.
        keyframe_steps: steps of the keyframes, drawn as vertical grey lines.
        q_min, q_max: (dof,) joint limits [rad], drawn dashed.
    """
    trajectory = np.asarray(trajectory, dtype=float)
    if trajectory.ndim != 2 or trajectory.shape[1] != len(joint_names):
        raise JaxgraspError(
            f"trajectory must be (n+1, dof) with dof = {len(joint_names)} joint names, got {trajectory.shape}"
        )
    dof = trajectory.shape[1]
    steps = np.arange(trajectory.shape[0])
    ncols = min(dof, 3)
    nrows = math.ceil(dof / ncols)
    fig = Figure(figsize=(4 * ncols, 2.4 * nrows), layout="constrained")
    axes = fig.subplots(nrows, ncols, sharex=True, squeeze=False).ravel()
    for j, ax in enumerate(axes[:dof]):
        ax.plot(steps, trajectory[:, j])
        for limits in (q_min, q_max):
            if limits is not None:
                ax.axhline(np.asarray(limits, dtype=float)[j], color="k", linestyle="--", lw=0.8)
        for k in keyframe_steps:
            ax.axvline(k, color="0.5", lw=0.8)
        ax.set_title(joint_names[j], fontsize=9)
        ax.set_ylabel("rad")
    for ax in axes[dof:]:
        ax.set_visible(False)
    # The lowest panel of each column carries the step axis, also above a hidden panel.
    for ax in axes[max(dof - ncols, 0) : dof]:
        ax.set_xlabel("step")
        ax.tick_params(labelbottom=True)
    _save(fig, path)


def plot_velocity_sq(trajectories: Mapping[str, np.ndarray], path: str | Path) -> None:
    """Plot the sum of squared joint velocities per step for several trajectories (paper, Fig. 5).

    With v_k = q_{k+1} - q_k (per step, rad), the curve of each trajectory is sum_j v_{k,j}^2
    against k = 0..n-1, e.g. to compare a plan with fixed grasps against one with optimized grasps.

    Args:
        trajectories: label -> (n+1, dof) joint angles [rad]; n and dof may differ between labels.
        path: PNG file to write.
    """
    if not trajectories:
        raise JaxgraspError("plot_velocity_sq needs at least one trajectory")
    fig = Figure(figsize=(6, 3.5), layout="constrained")
    ax = fig.subplots()
    for label, trajectory in trajectories.items():
        trajectory = np.asarray(trajectory, dtype=float)
        if trajectory.ndim != 2 or trajectory.shape[0] < 2:
            raise JaxgraspError(f"trajectory {label!r} must be (n+1, dof) with n >= 1, got {trajectory.shape}")
        velocity_sq = np.sum(np.diff(trajectory, axis=0) ** 2, axis=1)
        ax.plot(np.arange(velocity_sq.shape[0]), velocity_sq, label=label)
    ax.set(xlabel="step", ylabel="sum of squared joint velocities [rad²/step²]")
    ax.grid(True, alpha=0.3)
    ax.legend()
    _save(fig, path)


def _save(fig: Figure, path: str | Path) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=120)
