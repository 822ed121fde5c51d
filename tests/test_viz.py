"""Offscreen rendering and plots of jaxgrasp.viz on a two-link test arm."""

import importlib
import os
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from jaxgrasp.viz import (
    BlockTrack,
    plot_convergence,
    plot_joints,
    plot_velocity_sq,
    render_frames,
    save_gif,
    save_keyframe_strip,
    save_png,
)

# A planar two-link arm following docs/robot_models.md: hinge joints with ranges, visual geoms in
# group 1, collision spheres in group 3, a TCP site, arm metadata and a home keyframe.
ARM_XML = """
<mujoco model="two_link_arm">
  <worldbody>
    <body name="base">
      <geom type="cylinder" size="0.05 0.03" pos="0 0 0.03" group="1" contype="0" conaffinity="0"
            rgba="0.3 0.3 0.3 1"/>
      <body name="link1" pos="0 0 0.08">
        <joint name="joint1" type="hinge" axis="0 0 1" range="-3 3" limited="true"/>
        <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.03" group="1" contype="0"
              conaffinity="0" rgba="0.8 0.5 0.1 1"/>
        <geom type="sphere" pos="0.15 0 0" size="0.06" group="3" contype="0" conaffinity="0"/>
        <body name="link2" pos="0.3 0 0">
          <joint name="joint2" type="hinge" axis="0 0 1" range="-2.5 2.5" limited="true"/>
          <geom type="capsule" fromto="0 0 0 0.25 0 0" size="0.025" group="1" contype="0"
                conaffinity="0" rgba="0.8 0.5 0.1 1"/>
          <geom type="sphere" pos="0.12 0 0" size="0.05" group="3" contype="0" conaffinity="0"/>
          <site name="tcp" pos="0.25 0 0" zaxis="1 0 0"/>
        </body>
      </body>
    </body>
  </worldbody>
  <custom>
    <text name="jaxgrasp:arm:arm" data="joints=joint1 joint2;tcp=tcp;gripper=link2"/>
  </custom>
  <keyframe><key name="home" qpos="0.3 0.5"/></keyframe>
</mujoco>
"""
W, H, T = 64, 48, 3


def _gl_error() -> str | None:
    """Why no offscreen OpenGL context can be made here, or None when one can."""
    backend = os.environ.setdefault("MUJOCO_GL", "egl")
    try:
        module = importlib.import_module(f"mujoco.{backend}")
        module.GLContext(8, 8).free()
    except Exception as err:  # any failure means "cannot render here", reported in the skip reason
        return f"MUJOCO_GL={backend}: {type(err).__name__}: {err}"
    return None


_GL_ERROR = _gl_error()
needs_gl = pytest.mark.skipif(
    _GL_ERROR is not None,
    reason=f"no offscreen OpenGL ({_GL_ERROR}); on Debian run scripts/setup_render.sh as root",
)


@pytest.fixture
def arm_file(tmp_path):
    path = tmp_path / "arm.xml"
    path.write_text(ARM_XML)
    return path


def _block(positions):
    return BlockTrack(
        size=np.array([0.05, 0.05, 0.1]),
        positions=np.asarray(positions, dtype=float),
        quats=np.tile([1.0, 0.0, 0.0, 0.0], (len(positions), 1)),
        rgba=(0.1, 0.4, 0.9, 1.0),
    )


MOVING_BLOCK = [[0.4, 0.2, 0.05], [0.3, 0.3, 0.15], [0.2, 0.4, 0.25]]
SPHERES = np.array([[0.3, -0.25, 0.1, 0.08]])


@needs_gl
def test_render_frames_shapes_and_content(arm_file):
    qpos = np.linspace([0.0, 0.0], [1.0, 1.2], T)
    frames = render_frames(
        arm_file,
        qpos,
        blocks=[_block(MOVING_BLOCK)],
        spheres=SPHERES,
        table_height=0.0,
        width=W,
        height=H,
    )
    assert frames.shape == (T, H, W, 3)
    assert frames.dtype == np.uint8
    assert all(frame.std() > 1.0 for frame in frames)


@needs_gl
def test_moving_block_changes_pixels(arm_file):
    # The arm stands still, so any difference between frames comes from the block's mocap pose.
    qpos = np.tile([0.3, 0.5], (T, 1))
    moving = render_frames(arm_file, qpos, blocks=[_block(MOVING_BLOCK)], width=W, height=H)
    still = render_frames(arm_file, qpos, blocks=[_block([MOVING_BLOCK[0]] * T)], width=W, height=H)
    assert not np.array_equal(moving[0], moving[1])
    assert not np.array_equal(moving[1], moving[2])
    np.testing.assert_array_equal(still[0], still[2])


@needs_gl
def test_xml_string_spheres_and_camera_override(arm_file):
    qpos = np.array([[0.3, 0.5]])
    from_file = render_frames(arm_file, qpos, width=W, height=H)
    from_text = render_frames(ARM_XML, qpos, width=W, height=H)
    np.testing.assert_array_equal(from_file, from_text)
    with_spheres = render_frames(arm_file, qpos, width=W, height=H, show_spheres=True)
    assert not np.array_equal(from_file, with_spheres)
    moved = render_frames(arm_file, qpos, width=W, height=H, camera=dict(azimuth=60.0))
    assert not np.array_equal(from_file, moved)


@needs_gl
def test_save_png_gif_and_strip(arm_file, tmp_path):
    qpos = np.linspace([0.0, 0.0], [1.0, 1.2], T)
    frames = render_frames(arm_file, qpos, blocks=[_block(MOVING_BLOCK)], width=W, height=H)
    save_png(frames[0], tmp_path / "frame.png")
    save_gif(frames, tmp_path / "plan.gif", fps=5)
    save_keyframe_strip(frames, tmp_path / "strip.png", indices=[0, 2], gap=4)
    with Image.open(tmp_path / "frame.png") as image:
        assert image.format == "PNG" and image.size == (W, H)
    with Image.open(tmp_path / "plan.gif") as image:
        assert image.format == "GIF" and image.size == (W, H) and image.n_frames == T
    with Image.open(tmp_path / "strip.png") as image:
        assert image.format == "PNG" and image.size == (2 * W + 4, H)


def _assert_png(path):
    assert path.stat().st_size > 0
    with Image.open(path) as image:
        assert image.format == "PNG" and image.size[0] > 100 and image.size[1] > 100


def test_plots_write_pngs(tmp_path):
    iters = np.arange(20)
    plot_convergence(10.0 * 0.5**iters + 1.0, 2.0 * 0.5**iters, tmp_path / "conv.png", title="t")
    rng = np.random.default_rng(0)
    trajectory = np.cumsum(rng.normal(scale=0.05, size=(31, 4)), axis=0)
    names = [f"joint{j}" for j in range(4)]
    plot_joints(
        trajectory,
        names,
        tmp_path / "joints.png",
        keyframe_steps=(10, 20),
        q_min=-np.ones(4),
        q_max=np.ones(4),
    )
    plot_velocity_sq({"fixed grasp": trajectory, "optimized grasp": 0.5 * trajectory}, tmp_path / "vel.png")
    for name in ("conv.png", "joints.png", "vel.png"):
        _assert_png(tmp_path / name)


@needs_gl
def test_render_command_pictures_a_saved_plan(tmp_path, capsys):
    """`jaxgrasp render` draws a plan.json of a bundled scene planned at n = 12 (the CLI finds the n itself)."""
    from jaxgrasp import PlanningProblem, load_scene
    from jaxgrasp.cli import main
    from jaxgrasp.scene import with_steps

    scene_file = Path(__file__).resolve().parent.parent / "assets" / "scenes" / "ur5_blocked_center.toml"
    # A real plan (n = 12): compiling its solve is most of this test's minute.
    PlanningProblem(with_steps(load_scene(scene_file), 12)).solve().save_json(tmp_path / "plan.json")
    out = tmp_path / "pictures"
    assert main(["render", str(scene_file), str(tmp_path / "plan.json"), "--out", str(out)]) == 0
    names = ("convergence.png", "joints.png", "plan.gif", "keyframes.png")
    assert sorted(p.name for p in out.iterdir()) == sorted(names)
    strip = np.asarray(Image.open(out / "keyframes.png").convert("RGB"))
    assert strip.shape[0] > 100 and strip.std() > 10  # a picture, not a blank frame
    printed = capsys.readouterr().out
    assert all(f"wrote {out / name}" in printed for name in names)
