"""A PNG to look at what the detector segments: for sampled frames, the crop around the labelled pickers as
video | ground-truth masks | predicted masks side by side (one colour per instance)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

from harvestsim.atomic import atomic_write_png
from harvestsim.dataset import load_video

GT_COLOURS = ((0, 0, 255), (255, 0, 0), (0, 160, 255), (160, 0, 160))
PRED_COLOURS = ((0, 255, 255), (255, 0, 255), (0, 255, 0), (255, 255, 0))


def _overlay(frame: np.ndarray, masks: np.ndarray, colours: Sequence[tuple[int, int, int]]) -> np.ndarray:
    out = frame.copy()
    for i, m in enumerate(masks):
        out[m] = (0.45 * out[m] + 0.55 * np.array(colours[i % len(colours)])).astype(np.uint8)
    return out


def _crop_box(masks: np.ndarray, h: int, w: int, margin: int = 20) -> tuple[int, int, int, int]:
    """Rows / columns around every labelled picker (the whole frame when nobody is labelled)."""
    if len(masks) == 0 or not masks.any():
        return 0, h, 0, w
    ys, xs = np.where(masks.any(axis=0))
    return max(0, ys.min() - margin), min(h, ys.max() + margin), max(0, xs.min() - margin), min(w, xs.max() + margin)


def _caption(tile: np.ndarray, text: str) -> np.ndarray:
    for colour, thickness in (((0, 0, 0), 3), ((255, 255, 255), 1)):
        cv2.putText(tile, text, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, colour, thickness, cv2.LINE_AA)
    return tile


def mask_comparison_sheet(detector, video_dirs: Sequence[Path], out_png: Path, frames_per_video: int = 2,
                          max_videos: int = 4, row_height: int = 200) -> Path:
    """Write ``out_png``: one row per video (up to ``max_videos``), ``frames_per_video`` evenly spaced frames each
    as video | ground truth | ``detector``'s masks, scaled to ``row_height`` px."""
    rows = []
    for d in list(video_dirs)[:max_videos]:
        video = load_video(d)
        frames = list(video.frames())
        row = []
        for t in np.linspace(0, len(frames) - 1, frames_per_video + 2)[1:-1].round().astype(int):
            frame, gt = frames[t], video.masks(int(t))
            pred = detector.detect(frame, int(t))
            y0, y1, x0, x1 = _crop_box(gt, *frame.shape[:2])
            tiles = [frame, _overlay(frame, gt, GT_COLOURS), _overlay(frame, pred.masks, PRED_COLOURS)]
            names = [f"{Path(d).name} frame {t}", f"labels: {len(gt)}", f"{detector.name}: {len(pred)}"]
            size = (max(1, round((x1 - x0) * row_height / (y1 - y0))), row_height)
            row += [_caption(cv2.resize(tile[y0:y1, x0:x1], size, interpolation=cv2.INTER_NEAREST), name)
                    for tile, name in zip(tiles, names, strict=True)]
            row.append(np.full((row_height, 6, 3), 255, np.uint8))  # gap between frames
        rows.append(np.hstack(row[:-1]))
    if not rows:
        raise ValueError("mask_comparison_sheet needs at least one video")
    width = max(r.shape[1] for r in rows)
    sheet = np.vstack([np.pad(r, ((0, 2), (0, width - r.shape[1]), (0, 0))) for r in rows])
    return atomic_write_png(Path(out_png), sheet)
