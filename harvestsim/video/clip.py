"""Whole clips: render into memory (``render_clip``) or stream straight into a labelled-video directory
(``write_labelled_video``), with labels taken from the driving timeline and the drawn masks."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from harvestsim.activity import ActivitySegment
from harvestsim.dataset import LabelledVideoWriter, PickerLabels

from .config import RenderConfig
from .renderer import ClipRenderer, iter_frames


@dataclass(frozen=True)
class RenderedClip:
    """A clip in memory: frames before encoding, masks, labels and (optionally) the picker-free background."""

    frames: np.ndarray  # (n, H, W, 3) uint8 BGR
    masks: np.ndarray  # (n, n_pickers, H, W) bool
    pickers: tuple[PickerLabels, ...]
    backgrounds: np.ndarray | None  # (n, H, W, 3) uint8, same clip rendered without pickers


def _n_frames(timelines: Sequence[Sequence[ActivitySegment]], n_frames: int | None) -> int:
    if n_frames is not None:
        return int(n_frames)
    ends = [seg.end for segs in timelines for seg in segs]
    if not ends:
        raise ValueError("n_frames is needed when the timelines are empty")
    return max(ends)


def _picker_labels(timelines, boxes: np.ndarray, n: int, track_ids: Sequence[int] | None) -> tuple[PickerLabels, ...]:
    out = []
    for k, segments in enumerate(timelines):
        clipped = tuple(
            ActivitySegment(s.start, min(s.end, n), s.activity) for s in sorted(segments, key=lambda s: s.start)
            if s.start < n
        )
        out.append(PickerLabels(int(track_ids[k]) if track_ids else k, clipped, boxes[:, k].copy()))
    return tuple(out)


def render_clip(
    timelines: Sequence[Sequence[ActivitySegment]],
    config: RenderConfig | None = None,
    seed: int = 0,
    *,
    n_frames: int | None = None,
    distances: Sequence[np.ndarray] | None = None,
    with_background: bool = False,
) -> RenderedClip:
    """Render a (short) clip into memory; ``timelines`` holds one segment list per picker."""
    config = config or RenderConfig()
    n = _n_frames(timelines, n_frames)
    frames = np.empty((n, config.height, config.width, 3), np.uint8)
    masks = np.zeros((n, len(timelines), config.height, config.width), bool)
    boxes = np.full((n, len(timelines), 4), np.nan, np.float32)
    for i, rendered in enumerate(iter_frames(timelines, config, seed, n, distances)):
        frames[i] = rendered.image
        boxes[i] = rendered.boxes
        for k, ((y0, x0), crop) in enumerate(rendered.crops):
            masks[i, k, y0 : y0 + crop.shape[0], x0 : x0 + crop.shape[1]] = crop
    backgrounds = None
    if with_background:
        backgrounds = np.stack(
            [r.image for r in iter_frames(timelines, config, seed, n, distances, draw_pickers=False)]
        )
    return RenderedClip(frames, masks, _picker_labels(timelines, boxes, n, None), backgrounds)


def empty_scene_plate(config: RenderConfig, seed: int, n_frames: int, samples: int = 5, spacing: int = 2) -> np.ndarray:
    """The clip's camera view without pickers: per-pixel median of its first ``samples`` frames (every ``spacing``-th)
    drawn empty, like a short recording of the row before work starts (same lighting, shake, noise and wind)."""
    renderer = ClipRenderer(config, [], max(1, n_frames), seed, draw_pickers=False)
    indices = range(0, max(1, min(n_frames, samples * spacing)), max(1, spacing))
    return np.median(np.stack([renderer.render(i).image for i in indices]), axis=0).astype(np.uint8)


def write_labelled_video(
    out_dir: str | Path,
    timelines: Sequence[Sequence[ActivitySegment]],
    config: RenderConfig | None = None,
    seed: int = 0,
    *,
    n_frames: int | None = None,
    distances: Sequence[np.ndarray] | None = None,
    track_ids: Sequence[int] | None = None,
    video_file: str = "video.mp4",
    meta: dict | None = None,
    progress: bool = False,
    background_plate: bool = True,
) -> Path:
    """Render and stream a clip into a labelled-video directory (video, masks.npz, labels.json and, with
    ``background_plate``, the empty-scene ``background.png`` from ``empty_scene_plate``)."""
    config = config or RenderConfig()
    n = _n_frames(timelines, n_frames)
    boxes = np.full((n, len(timelines), 4), np.nan, np.float32)
    info = {
        "generator": "harvestsim.video", "look": config.look, "seed": int(seed), "render_config": asdict(config)
    }
    info.update(meta or {})
    with LabelledVideoWriter(out_dir, width=config.width, height=config.height, fps=config.fps,
                             n_pickers=len(timelines), video_file=video_file) as writer:
        frames = iter_frames(timelines, config, seed, n, distances)
        for i, rendered in enumerate(tqdm(frames, total=n, disable=not progress, desc=Path(out_dir).name,
                                          unit="frame", leave=False)):
            writer.add(rendered.image, rendered.crops)
            boxes[i] = rendered.boxes
        plate = empty_scene_plate(config, seed, n) if background_plate else None
        return writer.finish(_picker_labels(timelines, boxes, n, track_ids), source="synthetic", meta=info,
                             background=plate)

