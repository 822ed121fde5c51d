"""Offscreen pictures of a plan with MuJoCo's OpenGL renderer.

The robot MJCF is loaded as a `mujoco.MjSpec`; a table, obstacle spheres, one mocap body per moving
block, a light and a sky are added to it, and every frame is rendered from one fixed free camera
that frames the robot's motion, the blocks and the obstacles.
"""

from __future__ import annotations

import dataclasses
import importlib
import os
from collections.abc import Sequence
from pathlib import Path

import mujoco
import numpy as np
from PIL import Image

from jaxgrasp.errors import JaxgraspError

TABLE_RGBA = (0.80, 0.64, 0.45, 1.0)  # light wood
OBSTACLE_RGBA = (0.90, 0.10, 0.10, 0.35)
COLLISION_SPHERE_ALPHA = 0.3
COLLISION_GROUP = 3  # docs/robot_models.md: collision spheres live in geom group 3
_EXTRA_GROUP = 2  # visible by default, apart from the robot's visual (1) and collision (3) geoms
_GL_MODULES = {"egl": "mujoco.egl", "osmesa": "mujoco.osmesa", "glfw": "mujoco.glfw"}
_CAMERA_KEYS = ("lookat", "distance", "azimuth", "elevation")


@dataclasses.dataclass(frozen=True)
class BlockTrack:
    """A box that moves over the frames, e.g. carried by a gripper.

    Attributes:
        size: (3,) full edge lengths [m].
        positions: (T, 3) centre in the world frame [m], one row per frame.
        quats: (T, 4) orientation in the world frame, wxyz, one row per frame.
        rgba: (4,) colour.
    """

    size: np.ndarray
    positions: np.ndarray
    quats: np.ndarray
    rgba: tuple[float, float, float, float] = (0.15, 0.40, 0.85, 1.0)

    def __post_init__(self):
        size = np.asarray(self.size, dtype=float)
        positions = np.asarray(self.positions, dtype=float)
        quats = np.asarray(self.quats, dtype=float)
        if size.shape != (3,) or np.any(size <= 0):
            raise JaxgraspError(f"BlockTrack.size must be 3 positive lengths, got {self.size!r}")
        if positions.ndim != 2 or positions.shape[1] != 3:
            raise JaxgraspError(f"BlockTrack.positions must be (T, 3), got {positions.shape}")
        if quats.shape != (positions.shape[0], 4):
            raise JaxgraspError(f"BlockTrack.quats must be (T, 4) = {(positions.shape[0], 4)}, got {quats.shape}")
        object.__setattr__(self, "size", size)
        object.__setattr__(self, "positions", positions)
        object.__setattr__(self, "quats", quats)


def render_frames(
    robot_xml: str | Path,
    qpos: np.ndarray,
    *,
    blocks: Sequence[BlockTrack] = (),
    spheres: np.ndarray | None = None,
    table_height: float | None = None,
    width: int = 640,
    height: int = 480,
    camera: dict | None = None,
    show_spheres: bool = False,
) -> np.ndarray:
    """Render one picture per configuration of a plan.

    Args:
        robot_xml: path of the robot MJCF file, or the MJCF text itself (a string starting with
            "<").
        qpos: (T, nq) robot configurations, one per frame.
        blocks: boxes with a pose per frame (their positions must have T rows).
        spheres: (K, 4) obstacle spheres as rows (x, y, z, radius), drawn translucent red; None
            for none.
        table_height: height [m] of the table top; None draws no table.
        width, height: image size in pixels.
        camera: overrides of the free camera, any of `lookat` (3,), `distance` [m], `azimuth` and
            `elevation` [deg]; the defaults frame the robot's bodies over all frames, the blocks and
            the spheres.
        show_spheres: also draw the robot's collision spheres (geom group 3), translucent.

    Returns:
        (T, height, width, 3) uint8 RGB images.

    The OpenGL backend follows MUJOCO_GL; when it is unset it is set to "egl" (headless rendering).
    """
    spec = _load_spec(robot_xml)
    robot = spec.compile()
    qpos = np.asarray(qpos, dtype=float)
    if qpos.ndim != 2 or qpos.shape[1] != robot.nq or qpos.shape[0] == 0:
        raise JaxgraspError(f"qpos must be (T, nq) with T >= 1 and nq = {robot.nq}, got {qpos.shape}")
    num_frames = qpos.shape[0]
    for i, block in enumerate(blocks):
        if block.positions.shape[0] != num_frames:
            raise JaxgraspError(f"blocks[{i}] has {block.positions.shape[0]} poses but qpos has {num_frames} frames")
    spheres = np.zeros((0, 4)) if spheres is None else np.asarray(spheres, dtype=float)
    if spheres.ndim != 2 or spheres.shape[1] != 4:
        raise JaxgraspError(f"spheres must be (K, 4) rows of (x, y, z, radius), got {spheres.shape}")

    points = np.concatenate(
        [_robot_points(robot, qpos)]
        + [b.positions + s * 0.5 * b.size.max() for b in blocks for s in (-1.0, 1.0)]
        + [spheres[:, :3] + s * spheres[:, 3:] for s in (-1.0, 1.0)]
    )
    lo, hi = points.min(axis=0), points.max(axis=0)
    _add_scene(spec, blocks, spheres, table_height, lo, hi, width, height)
    model = spec.compile()
    data = mujoco.MjData(model)

    option = mujoco.MjvOption()
    option.geomgroup[COLLISION_GROUP] = int(show_spheres)
    if show_spheres:
        model.geom_rgba[model.geom_group == COLLISION_GROUP, 3] = COLLISION_SPHERE_ALPHA
    cam = _free_camera(model, lo, hi, camera)
    mocap_ids = [
        model.body_mocapid[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"viz_block_{i}")]
        for i in range(len(blocks))
    ]

    frames = np.zeros((num_frames, height, width, 3), dtype=np.uint8)
    viewport = mujoco.MjrRect(0, 0, width, height)
    gl = _gl_context(width, height)
    context = None
    try:
        gl.make_current()
        context = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, context)
        scene = mujoco.MjvScene(model, maxgeom=max(1000, 2 * model.ngeom))
        for t in range(num_frames):
            data.qpos[:] = qpos[t]
            for block, mocap_id in zip(blocks, mocap_ids, strict=True):
                data.mocap_pos[mocap_id] = block.positions[t]
                data.mocap_quat[mocap_id] = block.quats[t]
            mujoco.mj_forward(model, data)
            mujoco.mjv_updateScene(model, data, option, None, cam, mujoco.mjtCatBit.mjCAT_ALL, scene)
            mujoco.mjr_render(viewport, scene, context)
            mujoco.mjr_readPixels(frames[t], None, viewport, context)
    finally:
        # The GL resources of the MjrContext must be freed while its OpenGL context is current.
        if context is not None:
            context.free()
        gl.free()
    # OpenGL reads rows bottom-up.
    return np.ascontiguousarray(frames[:, ::-1])


def save_png(image: np.ndarray, path: str | Path) -> None:
    """Write one (H, W, 3) uint8 image as a PNG file (parent folders are created)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(np.asarray(image, dtype=np.uint8)).save(path)


def save_gif(frames: np.ndarray, path: str | Path, fps: float = 10) -> None:
    """Write (T, H, W, 3) uint8 frames as a looping animated GIF at `fps` frames per second."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    images = [Image.fromarray(np.asarray(f, dtype=np.uint8)) for f in frames]
    images[0].save(path, save_all=True, append_images=images[1:], duration=round(1000 / fps), loop=0)


def save_keyframe_strip(frames: np.ndarray, path: str | Path, indices: Sequence[int], gap: int = 4) -> None:
    """Write the frames at `indices` side by side, separated by `gap` white columns, as one PNG.

    Args:
        frames: (T, H, W, 3) uint8 images.
        indices: frames to show, left to right (e.g. the keyframes: pick, place, ...).
        gap: width in pixels of the white separator.

    The strip is (H, len(indices) * W + (len(indices) - 1) * gap, 3).
    """
    if len(indices) == 0:
        raise JaxgraspError("save_keyframe_strip needs at least one frame index")
    frames = np.asarray(frames, dtype=np.uint8)
    separator = np.full((frames.shape[1], gap, 3), 255, dtype=np.uint8)
    parts = [frames[indices[0]]]
    for i in indices[1:]:
        parts += [separator, frames[i]]
    save_png(np.concatenate(parts, axis=1), path)


def _load_spec(robot_xml: str | Path) -> mujoco.MjSpec:
    if isinstance(robot_xml, str) and robot_xml.lstrip().startswith("<"):
        return mujoco.MjSpec.from_string(robot_xml)
    path = Path(robot_xml)
    if not path.is_file():
        raise JaxgraspError(f"robot MJCF file {str(path)!r} does not exist")
    return mujoco.MjSpec.from_file(str(path))


def _robot_points(model: mujoco.MjModel, qpos: np.ndarray) -> np.ndarray:
    """(M, 3) body origins and sites over all frames, and at the home keyframe when there is one."""
    data = mujoco.MjData(model)
    configs = list(qpos)
    home = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "home")
    if home >= 0:
        configs.append(model.key_qpos[home])
    points = []
    for q in configs:
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        points += [data.xpos.copy(), data.site_xpos.copy()]
    return np.concatenate(points)


def _add_scene(
    spec: mujoco.MjSpec,
    blocks: Sequence[BlockTrack],
    spheres: np.ndarray,
    table_height: float | None,
    lo: np.ndarray,
    hi: np.ndarray,
    width: int,
    height: int,
) -> None:
    """Add the table, obstacles, block mocap bodies, a light and a sky around the box [lo, hi]."""
    world = spec.worldbody
    no_contact = dict(contype=0, conaffinity=0, group=_EXTRA_GROUP)
    if table_height is not None:
        centre, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
        thickness = 0.04
        world.add_geom(
            name="viz_table",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            pos=[centre[0], centre[1], table_height - 0.5 * thickness],
            size=[half[0] + 0.3, half[1] + 0.3, 0.5 * thickness],
            rgba=TABLE_RGBA,
            **no_contact,
        )
    for k, (x, y, z, r) in enumerate(spheres):
        world.add_geom(
            name=f"viz_obstacle_{k}",
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            pos=[x, y, z],
            size=[r, 0, 0],
            rgba=OBSTACLE_RGBA,
            **no_contact,
        )
    for i, block in enumerate(blocks):
        body = world.add_body(name=f"viz_block_{i}", mocap=True, pos=block.positions[0], quat=block.quats[0])
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=0.5 * block.size, rgba=block.rgba, **no_contact)
    reach = float(np.linalg.norm(hi - lo)) + 1.0
    world.add_light(
        name="viz_sun",
        type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
        pos=[0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), hi[2] + reach],
        dir=[0.0, 0.0, -1.0],
        diffuse=[0.6, 0.6, 0.6],
        castshadow=True,
    )
    if not any(t.type == mujoco.mjtTexture.mjTEXTURE_SKYBOX for t in spec.textures):
        spec.add_texture(
            name="viz_sky",
            type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
            builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
            rgb1=[0.92, 0.94, 0.97],
            rgb2=[0.55, 0.62, 0.72],
            width=64,
            height=64,
        )
    # The offscreen framebuffer bounds the image size.
    spec.visual.global_.offwidth = max(spec.visual.global_.offwidth, width)
    spec.visual.global_.offheight = max(spec.visual.global_.offheight, height)


def _free_camera(model: mujoco.MjModel, lo: np.ndarray, hi: np.ndarray, overrides: dict | None) -> mujoco.MjvCamera:
    """A free camera that sees the whole box [lo, hi] (3,) each, with `overrides` applied."""
    overrides = dict(overrides or {})
    unknown = set(overrides) - set(_CAMERA_KEYS)
    if unknown:
        raise JaxgraspError(f"unknown camera keys {sorted(unknown)}; allowed: {_CAMERA_KEYS}")
    radius = max(0.5 * float(np.linalg.norm(hi - lo)), 0.2)
    # At this distance the bounding sphere fits the vertical field of view (the horizontal one is
    # wider).
    half_fovy = np.deg2rad(model.vis.global_.fovy) / 2
    settings = dict(
        lookat=0.5 * (lo + hi),
        distance=1.05 * radius / np.sin(half_fovy),
        azimuth=150.0,  # in front (+x) of the robot and a little to its side
        elevation=-25.0,
    )
    settings.update(overrides)
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = np.asarray(settings["lookat"], dtype=float)
    cam.distance = float(settings["distance"])
    cam.azimuth = float(settings["azimuth"])
    cam.elevation = float(settings["elevation"])
    return cam


def _gl_context(width: int, height: int):
    """An offscreen OpenGL context of the backend MUJOCO_GL names ("egl" when unset)."""
    # mujoco.Renderer keeps the backend chosen when mujoco was first imported, perhaps before
    # MUJOCO_GL was set; creating the context here honours the variable at call time. EGL needs no
    # display.
    backend = os.environ.setdefault("MUJOCO_GL", "egl").lower()
    if backend not in _GL_MODULES:
        raise JaxgraspError(f"MUJOCO_GL={backend!r} cannot render; use one of {sorted(_GL_MODULES)}")
    try:
        return importlib.import_module(_GL_MODULES[backend]).GLContext(width, height)
    except (ImportError, OSError, RuntimeError) as err:
        raise RuntimeError(
            f"cannot create an offscreen OpenGL context with MUJOCO_GL={backend}: {err}. "
            "On Debian/Ubuntu, scripts/setup_render.sh (as root) installs the EGL libraries."
        ) from err
