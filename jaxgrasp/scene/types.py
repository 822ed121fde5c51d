"""The scene data model: frozen dataclasses of read-only float64 numpy arrays.

Quaternions are (w, x, y, z) and normalised on construction. Equality is identity (`eq=False`),
since elementwise array comparison has no single truth value.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from jaxgrasp.errors import SceneError
from jaxgrasp.scene.obstacles import box_covering_spheres
from jaxgrasp.scene.rotations import normalize_quat


def _frozen(value, shape: tuple[int, ...], what: str) -> np.ndarray:
    """A read-only float64 copy of `value` (so the caller's array may change freely), of `shape`."""
    array = np.array(value, dtype=np.float64)
    if array.shape != shape:
        raise SceneError(f"{what}: expected shape {shape}, got {array.shape}")
    array.setflags(write=False)
    return array


def _set(obj, name: str, value) -> None:
    object.__setattr__(obj, name, value)  # the one way to normalise fields of a frozen dataclass


@dataclasses.dataclass(frozen=True, eq=False)
class Block:
    """A rectangular block; its frame sits at the centre with axes along the edges."""

    name: str
    size: np.ndarray  # (3,) full edge lengths (m) along the block's x, y, z
    position: np.ndarray  # (3,) centre in the world
    quat: np.ndarray  # (4,) orientation of the block frame in the world

    def __post_init__(self):
        _set(self, "size", _frozen(self.size, (3,), f"block {self.name!r} size"))
        _set(self, "position", _frozen(self.position, (3,), f"block {self.name!r} position"))
        _set(self, "quat", _frozen(normalize_quat(self.quat), (4,), f"block {self.name!r} quat"))


@dataclasses.dataclass(frozen=True, eq=False)
class SphereObstacle:
    """A static sphere."""

    name: str
    center: np.ndarray  # (3,)
    radius: float

    def __post_init__(self):
        _set(self, "center", _frozen(self.center, (3,), f"obstacle {self.name!r} center"))
        _set(self, "radius", float(self.radius))

    def spheres(self) -> np.ndarray:
        """(1, 4) row [cx, cy, cz, r]."""
        return np.append(self.center, self.radius)[None]


@dataclasses.dataclass(frozen=True, eq=False)
class BoxObstacle:
    """A static box, seen by the collision model through a covering by spheres."""

    name: str
    center: np.ndarray  # (3,)
    size: np.ndarray  # (3,) full edge lengths along the box's x, y, z
    quat: np.ndarray  # (4,)
    max_radius: float | None = None  # largest covering sphere; None: see box_covering_spheres

    def __post_init__(self):
        _set(self, "center", _frozen(self.center, (3,), f"obstacle {self.name!r} center"))
        _set(self, "size", _frozen(self.size, (3,), f"obstacle {self.name!r} size"))
        _set(self, "quat", _frozen(normalize_quat(self.quat), (4,), f"obstacle {self.name!r} quat"))

    def spheres(self, max_radius: float | None = None) -> np.ndarray:
        """(K, 4) rows [cx, cy, cz, r] covering the box (see `box_covering_spheres`)."""
        radius = self.max_radius if max_radius is None else max_radius
        return box_covering_spheres(self.center, self.size, self.quat, radius)


@dataclasses.dataclass(frozen=True, eq=False)
class Table:
    """The horizontal plane z = height; robots and carried blocks stay above it."""

    height: float

    def __post_init__(self):
        _set(self, "height", float(self.height))


@dataclasses.dataclass(frozen=True, eq=False)
class Handover:
    """At `step` the block passes to `arm`; both arms grip it at that step."""

    step: int
    arm: str


@dataclasses.dataclass(frozen=True, eq=False)
class Task:
    """Move a block: `arm` picks it at `pick_step`, handovers pass it on, the last holder places."""

    arm: str
    block: str
    pick_step: int
    place_step: int
    place_position: np.ndarray  # (3,) block centre when placed
    place_quat: np.ndarray  # (4,) block orientation when placed
    handovers: tuple[Handover, ...] = ()
    grasp_guess: np.ndarray | None = None  # (3,) initial grasp (x, y, theta) in the block frame

    def __post_init__(self):
        what = f"task of block {self.block!r}"
        _set(self, "place_position", _frozen(self.place_position, (3,), f"{what} place_position"))
        _set(self, "place_quat", _frozen(normalize_quat(self.place_quat), (4,), f"{what} place_quat"))
        _set(self, "handovers", tuple(self.handovers))
        if self.grasp_guess is not None:
            _set(self, "grasp_guess", _frozen(self.grasp_guess, (3,), f"{what} grasp_guess"))

    @property
    def placing_arm(self) -> str:
        """The arm that holds the block last and places it."""
        return self.handovers[-1].arm if self.handovers else self.arm

    def holding_intervals(self) -> tuple[tuple[str, int, int], ...]:
        """(arm, first step, last step) of each arm holding the block in turn, both inclusive."""
        arms = (self.arm, *(h.arm for h in self.handovers))
        steps = (self.pick_step, *(h.step for h in self.handovers), self.place_step)
        return tuple(zip(arms, steps[:-1], steps[1:], strict=True))


@dataclasses.dataclass(frozen=True, eq=False)
class Scene:
    """A planning problem: robot, n = `steps` (configurations 0..n), geometry and timed tasks.

    `robot` is a built-in robot name or the absolute path of an MJCF (.xml) or URDF (.urdf) file.
    `solver` holds planner options, passed through unchecked (a copy of the caller's mapping).
    """

    name: str
    source: Path | None
    robot: str
    steps: int
    table: Table | None
    blocks: tuple[Block, ...]
    obstacles: tuple[SphereObstacle | BoxObstacle, ...]
    tasks: tuple[Task, ...]
    solver: dict[str, int | float | bool | str] = dataclasses.field(default_factory=dict)

    def __post_init__(self):
        _set(self, "blocks", tuple(self.blocks))
        _set(self, "obstacles", tuple(self.obstacles))
        _set(self, "tasks", tuple(self.tasks))
        _set(self, "solver", dict(self.solver))

    def obstacle_spheres(self) -> np.ndarray:
        """(K, 4) rows [cx, cy, cz, r] of all obstacles (boxes covered); (0, 4) if none."""
        return np.concatenate([np.zeros((0, 4))] + [o.spheres() for o in self.obstacles])

    def block(self, name: str) -> Block:
        """The block called `name`."""
        for block in self.blocks:
            if block.name == name:
                return block
        known = ", ".join(b.name for b in self.blocks)
        raise SceneError(f"scene {self.name!r}: no block named {name!r}; blocks: {known}")

    def tasks_of_block(self, name: str) -> tuple[int, ...]:
        """Indices into `tasks` of the tasks moving block `name`, in order of pick steps."""
        indices = [i for i, task in enumerate(self.tasks) if task.block == name]
        return tuple(sorted(indices, key=lambda i: self.tasks[i].pick_step))
