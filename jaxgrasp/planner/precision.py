"""Gradient tolerances a solve can reach in its floating-point precision (float32 needs looser ones)."""

from __future__ import annotations

import dataclasses

import numpy as np

from .options import Weights

SAFETY = 8.0  # tolerance / estimated rounding floor
Q_SCALE = np.pi  # rad: the size of the joint values whose rounding sets the floor


def reachable_tolerances(weights: Weights, num_steps: int, dtype) -> Weights:
    """`weights` with the motion and pose tolerances raised to what `dtype` can reach (float64: unchanged).

    Rounding q to precision eps moves a level's gradient by about eps |q| ||H||, with ||H|| its largest
    curvature: for the motion max(32 n^3 w_smooth, 2 w_collision, 2 w_limits) (smoothness is 2 n^3 L^T L and
    ||L^T L|| < 16), for the keyframes max(2 w_ik, 2 w_limits, 2 w_collision w_keyframe_collision). A tolerance
    under that floor is never met: every lower solve runs to its cap and reports not converged. Each becomes
    max(its default, 8 eps pi ||H||): in float32 at n = 8 that is 0.06 (motion) and 0.6 (pose), against
    measured floors of 3.6e-3 and 2.9e-2; in float64 the defaults (1e-7) stand.
    """
    eps = float(np.finfo(dtype).eps)
    w = weights
    motion = max(32 * num_steps**3 * w.smooth, 2 * w.collision, 2 * w.limits)
    pose = max(2 * w.ik, 2 * w.limits, 2 * w.collision * w.keyframe_collision)
    floor = lambda curvature: SAFETY * eps * Q_SCALE * curvature  # noqa: E731
    return dataclasses.replace(w, tol_motion=max(w.tol_motion, floor(motion)), tol_pose=max(w.tol_pose, floor(pose)))
