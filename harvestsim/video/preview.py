"""Contact sheets: decoded frames of written videos with their ground truth (masks, boxes, labels) drawn on,
so a person can check a generated (or imported) dataset at a glance."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

from harvestsim.activity import ACTIVITY_BY_CODE
from harvestsim.atomic import atomic_write_png
from harvestsim.dataset import LabelledVideo, load_video

PICKER_COLOURS = [(0, 200, 255), (255, 80, 200), (80, 255, 80), (255, 200, 0), (0, 80, 255), (200, 200, 200)]


def annotate_frame(video: LabelledVideo, frame: np.ndarray, index: int) -> np.ndarray:
    """One frame with each picker's mask tinted, box outlined and ``id P/NP sub-activity`` written."""
    out = frame.copy()
    masks = video.masks(index) if video.has_masks else None
    n = video.labels.n_frames
    for k, picker in enumerate(video.labels.pickers):
        colour = PICKER_COLOURS[k % len(PICKER_COLOURS)]
        if masks is not None and masks[k].any():
            tint = out[masks[k]].astype(np.float32) * 0.75 + np.array(colour, np.float32) * 0.25
            out[masks[k]] = tint.astype(np.uint8)
            contours, _ = cv2.findContours(masks[k].astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
            cv2.drawContours(out, contours, -1, colour, 1)
        box = picker.boxes[index]
        if np.isnan(box).any():
            continue
        x0, y0, x1, y1 = (round(float(v)) for v in box)
        cv2.rectangle(out, (x0, y0), (max(x0, x1 - 1), max(y0, y1 - 1)), colour, 1)
        code = int(picker.activity_codes(n)[index])
        text = f"{picker.track_id} " + (
            "?" if code < 0 else f"{ACTIVITY_BY_CODE[code].activity_class.short} {ACTIVITY_BY_CODE[code].value}"
        )
        cv2.putText(out, text, (x0, max(10, y0 - 3)), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 3, cv2.LINE_AA)
        cv2.putText(out, text, (x0, max(10, y0 - 3)), cv2.FONT_HERSHEY_SIMPLEX, 0.4, colour, 1, cv2.LINE_AA)
    return out


def contact_sheet(
    directories: Sequence[str | Path],
    out_png: str | Path,
    *,
    frames_per_video: int = 4,
    tile_width: int = 400,
) -> Path:
    """Write a PNG grid: one row per video, ``frames_per_video`` evenly spaced annotated frames."""
    rows = []
    for directory in directories:
        video = load_video(directory)
        n = len(video)
        picks = sorted(set(np.linspace(0, n - 1, frames_per_video).round().astype(int).tolist()))
        frames = {i: f for i, f in enumerate(video.frames()) if i in picks}
        tiles = []
        for i in picks:
            tile = annotate_frame(video, frames[i], i)
            scale = tile_width / tile.shape[1]
            tile = cv2.resize(tile, (tile_width, round(tile.shape[0] * scale)), interpolation=cv2.INTER_AREA)
            caption = f"{Path(directory).name}  frame {i}/{n}"
            cv2.putText(tile, caption, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 3, cv2.LINE_AA)
            cv2.putText(tile, caption, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1, cv2.LINE_AA)
            tiles.append(tile)
        while len(tiles) < frames_per_video:
            tiles.append(np.zeros_like(tiles[0]))
        rows.append(np.concatenate(tiles, axis=1))
    if not rows:
        raise ValueError("contact_sheet needs at least one video directory")
    width = max(r.shape[1] for r in rows)
    rows = [np.pad(r, ((0, 0), (0, width - r.shape[1]), (0, 0))) for r in rows]
    sheet = np.concatenate(rows, axis=0)
    out_png = Path(out_png)
    return atomic_write_png(out_png, sheet)
