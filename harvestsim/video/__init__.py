"""Synthetic labelled picker videos: a headland camera looking along a crop row, articulated pickers
animated from activity timelines, seeded dataset challenges, and pixel-exact ground truth."""

from __future__ import annotations

from .clip import RenderedClip, empty_scene_plate, render_clip, write_labelled_video
from .config import CHALLENGES, LOOKS, RenderConfig
from .renderer import RenderedFrame, iter_frames

__all__ = [
    "CHALLENGES",
    "LOOKS",
    "RenderConfig",
    "RenderedClip",
    "RenderedFrame",
    "empty_scene_plate",
    "iter_frames",
    "render_clip",
    "write_labelled_video",
]
