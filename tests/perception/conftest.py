"""Tiny labelled videos for the perception tests, written with the real dataset writer."""

from pathlib import Path

import cv2
import numpy as np
import pytest

from harvestsim.activity import Activity, ActivitySegment
from harvestsim.dataset import LabelledVideoWriter, PickerLabels


def _texture(h: int, w: int, rng: np.random.Generator, lo: int, hi: int) -> np.ndarray:
    small = rng.uniform(lo, hi, (max(2, h // 4), max(2, w // 4), 3)).astype(np.float32)
    return cv2.resize(small, (w, h), interpolation=cv2.INTER_CUBIC).clip(0, 255).astype(np.uint8)


def write_toy_video(out: Path, n_frames: int = 16, width: int = 160, height: int = 120, seed: int = 0) -> Path:
    """Picker 0 picks in place (its arm patch bobs vertically); picker 1 walks to the right (NP)."""
    rng = np.random.default_rng(seed)
    background = _texture(height, width, rng, 60, 120)
    bodies = [_texture(60, 24, rng, 150, 255) for _ in range(2)]
    boxes = np.full((2, n_frames, 4), np.nan, np.float32)
    with LabelledVideoWriter(out, width=width, height=height, fps=10.0, n_pickers=2) as writer:
        for t in range(n_frames):
            frame = background.copy()
            crops = []
            for p in range(2):
                x0 = 30 if p == 0 else 90 + 2 * t
                y0 = 40 + (round(3 * np.sin(t * 1.3)) if p == 0 else 0)
                x0 = min(x0, width - 24)
                frame[y0 : y0 + 60, x0 : x0 + 24] = bodies[p]
                boxes[p, t] = (x0, y0, x0 + 24, y0 + 60)
                crops.append(((y0, x0), np.ones((60, 24), bool)))
            writer.add(frame, crops)
        segs = [
            (ActivitySegment(0, n_frames, Activity.PICKING),),
            (ActivitySegment(0, n_frames, Activity.WALKING),),
        ]
        # the empty scene ships as background.png, as a fixed field camera's videos do
        return writer.finish(tuple(PickerLabels(i, segs[i], boxes[i]) for i in range(2)), background=background)


@pytest.fixture
def toy_video(tmp_path: Path) -> Path:
    return write_toy_video(tmp_path / "toy")


@pytest.fixture
def make_toy_video():
    """The toy-video writer itself, for tests that need several videos."""
    return write_toy_video
