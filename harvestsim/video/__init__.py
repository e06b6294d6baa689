"""Synthetic labelled picker videos: a headland camera looking along a crop row, articulated pickers
animated from activity timelines, seeded dataset challenges, and pixel-exact ground truth."""

from __future__ import annotations

from .clip import RenderedClip, render_clip, write_labelled_video
from .config import CHALLENGES, LOOKS, RenderConfig
from .renderer import RenderedFrame, iter_frames

__all__ = [
    "CHALLENGES",
    "LOOKS",
    "RenderConfig",
    "RenderedClip",
    "RenderedFrame",
    "iter_frames",
    "render_clip",
    "write_labelled_video",
]
