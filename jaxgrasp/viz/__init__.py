"""Pictures of plans: offscreen MuJoCo renders and matplotlib plots."""

from .plots import plot_convergence as plot_convergence
from .plots import plot_joints as plot_joints
from .plots import plot_velocity_sq as plot_velocity_sq
from .render import BlockTrack as BlockTrack
from .render import render_frames as render_frames
from .render import save_gif as save_gif
from .render import save_keyframe_strip as save_keyframe_strip
from .render import save_png as save_png
