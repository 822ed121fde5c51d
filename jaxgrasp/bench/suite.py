"""The benchmark suite: bundled scenes, scene files and seeded random UR5 pick-and-place tasks.

Every random task has one block and `MAX_OBSTACLES` obstacle spheres once padded (`pad_obstacles`), picks
at step 0 and places at step n, so all random tasks of one n share one layout and one compiled solve.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from ..errors import JaxgraspError
from ..scene import Scene, SphereObstacle, load_scene, scene_from_dict

SCENES = Path(__file__).resolve().parent.parent.parent / "assets" / "scenes"
DEFAULT_SPECS = ("ur5_blocked_center", "ur5_pick_place", "random:16")
DEFAULT_STEPS = 32  # random tasks without --steps: the horizon of the bundled UR5 scenes

BLOCK_SIZE = (0.118, 0.023, 0.016)  # the paper's blocks
BLOCK_Z = BLOCK_SIZE[1] / 2  # resting on the table (z = 0) with +y up: a top-down grasp
REACH = (0.35, 0.65)  # m from the base axis: comfortably inside the UR5's ~0.85 m reach
AZIMUTH = np.pi / 2  # blocks lie in front of the base (x > 0), never behind it
MIN_TRAVEL = 0.15  # m between pick and place
MAX_OBSTACLES = 12
BLOCKED_FRACTION = 1 / 3  # tasks with a sphere over the block centre at pick or place
# Over the block centre (as in ur5_blocked_center): the block passes under it, a centre grasp does not.
BLOCKER_HEIGHT, BLOCKER_RADIUS = 0.0635, 0.035
# Padding spheres sit 10 m under the table: no robot or block sphere gets within the collision margin,
# so they add no cost and never set the minimum clearance.
PAD_CENTER, PAD_RADIUS = (0.0, 0.0, -10.0), 1e-3
# The top-level cap of the bundled ur5_pick_place.toml: on 20 random tasks (seed 0, n = 32) the
# default cap of 30 stopped two feasible plans in their linear tail, one of which converges by 50.
MAX_ITERATIONS = 50


def bundled_names() -> list[str]:
    return sorted(p.stem for p in SCENES.glob("*.toml"))


def load_suite(specs: list[str], seed: int, steps: int | None) -> list[Scene]:
    """Scenes for `--scenes` entries: bundled names, `random:N`, or .toml paths (in order)."""
    scenes = []
    for spec in specs:
        if spec.startswith("random:"):
            count = spec.removeprefix("random:")
            if not count.isdigit() or int(count) < 1:
                raise JaxgraspError(f"--scenes {spec!r}: expected random:N with an integer N >= 1")
            scenes += [random_task(seed, i, steps or DEFAULT_STEPS) for i in range(int(count))]
        elif spec in bundled_names():
            scenes.append(load_scene(str(SCENES / f"{spec}.toml")))
        elif spec.endswith(".toml"):
            if not Path(spec).is_file():
                what = "a folder, not a scene file" if Path(spec).is_dir() else "no such scene file"
                raise JaxgraspError(f"--scenes {spec!r}: {what}")
            scenes.append(load_scene(spec))
        else:
            raise JaxgraspError(
                f"--scenes {spec!r}: expected a bundled scene ({', '.join(bundled_names())}), random:N or a "
                "path to a .toml scene file"
            )
    names = [s.name for s in scenes]
    for name in names:
        if names.count(name) > 1:
            raise JaxgraspError(f"--scenes: two scenes are named {name!r}; results are keyed by scene name")
    return scenes


def random_task(seed: int, index: int, steps: int) -> Scene:
    """Random UR5 task `index` of `seed` (the same task for any suite size): move one block across the table.

    Pick and place lie in front of the base at 0.35-0.65 m, block +y up (top-down graspable) with a random
    yaw, at least 0.15 m apart; 0-12 obstacle spheres (r 3-7 cm) keep clear of the block poses and of the
    base column; a third of the tasks get a sphere over the block centre at pick or place instead of one
    random sphere, so that the centre grasp collides and the grasp must move along the block. The task's
    [solver] table caps the top level at `MAX_ITERATIONS`, as ur5_pick_place.toml does.
    """
    for name, value in (("seed", seed), ("index", index)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise JaxgraspError(f"random_task: {name} = {value!r}: expected an integer >= 0")
    rng = np.random.default_rng([seed, index])
    pick, place = _pose_on_table(rng), _pose_on_table(rng)
    while np.linalg.norm(pick[:2] - place[:2]) < MIN_TRAVEL:
        place = _pose_on_table(rng)
    obstacles = []
    if rng.random() < BLOCKED_FRACTION:
        over = pick if rng.random() < 0.5 else place
        obstacles.append(dict(center=[over[0], over[1], BLOCK_Z + BLOCKER_HEIGHT], radius=BLOCKER_RADIUS))
    for _ in range(int(rng.integers(0, MAX_OBSTACLES + 1)) - len(obstacles)):
        obstacles.append(_free_sphere(rng, (pick, place)))
    up = lambda yaw: [np.pi / 2, 0.0, float(yaw)]  # noqa: E731
    return scene_from_dict(
        dict(
            name=f"random_{index:03d}",
            robot="ur5",
            steps=steps,
            table=dict(height=0.0),
            solver=dict(max_iterations=MAX_ITERATIONS),
            blocks=[dict(name="b", size=list(BLOCK_SIZE), position=[*pick[:2], BLOCK_Z], rpy=up(pick[2]))],
            obstacles=[dict(type="sphere", name=f"s{i}", **o) for i, o in enumerate(obstacles)],
            tasks=[
                dict(
                    arm="arm",
                    block="b",
                    pick_step=0,
                    place_step=steps,
                    place_position=[*place[:2], BLOCK_Z],
                    place_rpy=up(place[2]),
                )
            ],
        )
    )


def _pose_on_table(rng) -> np.ndarray:
    """(x, y, yaw) of a block centre in front of the base."""
    radius, azimuth = rng.uniform(*REACH), rng.uniform(-AZIMUTH, AZIMUTH)
    return np.array([radius * np.cos(azimuth), radius * np.sin(azimuth), rng.uniform(-np.pi / 2, np.pi / 2)])


def _free_sphere(rng, poses) -> dict:
    """A sphere in the workspace that leaves the block poses and the base column free."""
    while True:
        radius = rng.uniform(0.03, 0.07)
        distance, azimuth = rng.uniform(0.25, 0.8), rng.uniform(-np.pi, np.pi)
        center = np.array([distance * np.cos(azimuth), distance * np.sin(azimuth), rng.uniform(0.05, 0.6)])
        clear_of_blocks = all(np.linalg.norm(center - np.array([p[0], p[1], BLOCK_Z])) > radius + 0.08 for p in poses)
        if clear_of_blocks and np.linalg.norm(center[:2]) > radius + 0.15:
            return dict(center=center.tolist(), radius=float(radius))


def pad_obstacles(scene: Scene, count: int) -> Scene:
    """`scene` with far-away dummy spheres added up to `count` obstacle spheres (same shapes: one compile)."""
    missing = count - len(scene.obstacle_spheres())
    if missing <= 0:
        return scene
    pads = tuple(SphereObstacle(f"_pad{i}", np.array(PAD_CENTER), PAD_RADIUS) for i in range(missing))
    return dataclasses.replace(scene, obstacles=tuple(scene.obstacles) + pads)
