"""Rotation conversions in numpy float64.

Quaternions are (w, x, y, z); rpy is URDF's fixed-axis roll-pitch-yaw,
R = R_z(yaw) R_y(pitch) R_x(roll).
Every function accepts leading batch axes.
"""

import numpy as np


def normalize_quat(quat: np.ndarray) -> np.ndarray:
    """Unit quaternion(s) of the same rotation; `quat` (..., 4) must have nonzero norm."""
    quat = np.asarray(quat, dtype=np.float64)
    norm = np.linalg.norm(quat, axis=-1, keepdims=True)
    if np.any(norm < 1e-12):
        raise ValueError("a zero quaternion is no rotation")
    return quat / norm


def quat_from_rpy(rpy: np.ndarray) -> np.ndarray:
    """Quaternion (..., 4) of roll-pitch-yaw `rpy` (..., 3): q = q_z(yaw) q_y(pitch) q_x(roll)."""
    half = 0.5 * np.asarray(rpy, dtype=np.float64)
    cr, cp, cy = np.moveaxis(np.cos(half), -1, 0)
    sr, sp, sy = np.moveaxis(np.sin(half), -1, 0)
    return np.stack(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ],
        axis=-1,
    )


def matrix_from_quat(quat: np.ndarray) -> np.ndarray:
    """Rotation matrix (..., 3, 3) of quaternion(s) `quat` (..., 4), normalised first."""
    w, x, y, z = np.moveaxis(normalize_quat(quat), -1, 0)
    rows = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ]
    return np.stack([np.stack(row, axis=-1) for row in rows], axis=-2)


def quat_from_matrix(matrix: np.ndarray) -> np.ndarray:
    """Unit quaternion (..., 4) with w >= 0 of rotation matrix (..., 3, 3) (Shepperd's method).

    Each candidate vector c_k below equals 4 q_k q, where t_k = 4 q_k^2; normalising the candidate
    with the largest t_k avoids dividing by a small component.
    """
    m = np.asarray(matrix, dtype=np.float64)
    m00, m01, m02 = m[..., 0, 0], m[..., 0, 1], m[..., 0, 2]
    m10, m11, m12 = m[..., 1, 0], m[..., 1, 1], m[..., 1, 2]
    m20, m21, m22 = m[..., 2, 0], m[..., 2, 1], m[..., 2, 2]
    t = np.stack(
        [
            1 + m00 + m11 + m22,
            1 + m00 - m11 - m22,
            1 - m00 + m11 - m22,
            1 - m00 - m11 + m22,
        ],
        axis=-1,
    )
    candidates = np.stack(
        [
            np.stack([t[..., 0], m21 - m12, m02 - m20, m10 - m01], axis=-1),
            np.stack([m21 - m12, t[..., 1], m01 + m10, m02 + m20], axis=-1),
            np.stack([m02 - m20, m01 + m10, t[..., 2], m12 + m21], axis=-1),
            np.stack([m10 - m01, m02 + m20, m12 + m21, t[..., 3]], axis=-1),
        ],
        axis=-2,
    )
    best = np.argmax(t, axis=-1)[..., None, None]
    quat = normalize_quat(np.take_along_axis(candidates, best, axis=-2)[..., 0, :])
    return np.where(quat[..., :1] < 0, -quat, quat)
