"""Covering a box with spheres, so that box obstacles join the sphere-based collision model."""

import numpy as np

from jaxgrasp.errors import SceneError
from jaxgrasp.scene.rotations import matrix_from_quat

# Beyond this many spheres per box the collision terms would cost more than the rest of a plan together (and a
# tiny max_radius would take the covering itself forever): such a box is refused, not covered.
MAX_BOX_SPHERES = 10_000


def box_covering_spheres(
    center: np.ndarray,
    size: np.ndarray,
    quat: np.ndarray,
    max_radius: float | None = None,
    max_spheres: int = MAX_BOX_SPHERES,
) -> np.ndarray:
    """Equal spheres covering a box: every point of the box lies inside at least one sphere.

    The box (half edges h = size / 2) is split into a grid of n_x * n_y * n_z equal cells with
    half edges c_i = h_i / n_i. A sphere of radius |c| at a cell's centre contains the whole cell,
    since the cell's farthest points are its corners at distance |c|; the cells fill the box, so
    the spheres cover it. Starting from one cell, the axis with the largest c_i is split until
    |c| <= max_radius, so thin axes stay unsplit and the spheres are few. The default
    max_radius = sqrt(3) min(h) gives near-cubic cells as large as the box's smallest edge (tight,
    but a large thin slab then needs many spheres: a larger max_radius trades excess volume for
    fewer spheres).

    Args:
        center: (3,) box centre in the world.
        size: (3,) full edge lengths along the box's x, y, z, all > 0.
        quat: (4,) box orientation (w, x, y, z).
        max_radius: the largest sphere radius allowed, > 0.
        max_spheres: SceneError if the covering needs more spheres than this.

    Returns:
        (K, 4) rows [cx, cy, cz, r] in the world, all with the same r <= max_radius (up to
        rounding).
    """
    half = 0.5 * np.asarray(size, dtype=np.float64)
    if max_radius is None:
        max_radius = float(np.sqrt(3.0) * half.min())
    if not max_radius > 0:
        raise SceneError(f"box covering: max_radius = {max_radius!r}: expected a positive number")
    counts = np.ones(3, dtype=int)
    # The tolerance keeps rounding from splitting a cube whose |c| equals the default bound.
    while np.linalg.norm(half / counts) > max_radius * (1 + 1e-9):
        counts[np.argmax(half / counts)] += 1
        if np.prod(counts) > max_spheres:
            raise SceneError(
                f"covering a box of size {np.round(2 * half, 4).tolist()} m with spheres of radius at most "
                f"{max_radius:.3g} m needs more than {max_spheres} spheres; set a larger max_radius (m)"
            )
    cell = half / counts
    axes = [-half[i] + cell[i] * (2 * np.arange(counts[i]) + 1) for i in range(3)]
    offsets = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    centers = np.asarray(center, dtype=np.float64) + offsets @ matrix_from_quat(quat).T
    radii = np.full((len(centers), 1), np.linalg.norm(cell))
    return np.concatenate([centers, radii], axis=1)
