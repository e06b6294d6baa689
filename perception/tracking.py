"""Multi-picker tracking: IoU + Hungarian assignment on constant-velocity predicted boxes.

Tracks survive ``max_misses`` frames without a detection (short occlusions); new detections start new ids.
``match_to_ground_truth`` pairs tracks with labelled pickers per frame for evaluation.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment

from harvestsim.errors import ConfigError

from .detectors.base import Detections


@dataclass(frozen=True)
class TrackerConfig:
    """``min_iou``: weakest box overlap accepted as the same picker; ``max_misses``: frames a track may go unseen."""

    min_iou: float = 0.2
    max_misses: int = 5
    velocity_smoothing: float = 0.5  # EMA weight of the newest box displacement

    def __post_init__(self) -> None:
        if not 0 < self.min_iou <= 1:
            raise ConfigError(f"tracker.min_iou must be in (0, 1], got {self.min_iou}")
        if self.max_misses < 0:
            raise ConfigError(f"tracker.max_misses must be >= 0, got {self.max_misses}")
        if not 0 <= self.velocity_smoothing <= 1:
            raise ConfigError(f"tracker.velocity_smoothing must be in [0, 1], got {self.velocity_smoothing}")


@dataclass(frozen=True)
class TrackObservation:
    """A track seen in this frame: its id, the detection's index, box and mask."""

    track_id: int
    detection_index: int
    box: np.ndarray
    mask: np.ndarray


@dataclass
class _Track:
    track_id: int
    box: np.ndarray
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(4, np.float32))
    misses: int = 0

    def predicted(self) -> np.ndarray:
        return self.box + self.velocity * (self.misses + 1)


def iou_matrix(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Pairwise IoU of boxes ``a`` (n, 4) and ``b`` (m, 4) in x0, y0, x1, y1 form; NaN boxes give 0."""
    a = np.asarray(a, np.float64).reshape(-1, 4)
    b = np.asarray(b, np.float64).reshape(-1, 4)
    x0 = np.maximum(a[:, None, 0], b[None, :, 0])
    y0 = np.maximum(a[:, None, 1], b[None, :, 1])
    x1 = np.minimum(a[:, None, 2], b[None, :, 2])
    y1 = np.minimum(a[:, None, 3], b[None, :, 3])
    inter = np.clip(x1 - x0, 0, None) * np.clip(y1 - y0, 0, None)
    area_a = (a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1])
    area_b = (b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])
    union = area_a[:, None] + area_b[None, :] - inter
    with np.errstate(invalid="ignore", divide="ignore"):
        iou = np.where(union > 0, inter / union, 0.0)
    return np.nan_to_num(iou, nan=0.0)


def assign(iou: np.ndarray, min_iou: float) -> list[tuple[int, int]]:
    """Hungarian assignment maximising total IoU, keeping pairs with IoU >= ``min_iou``."""
    if iou.size == 0:
        return []
    rows, cols = linear_sum_assignment(-iou)
    return [(int(r), int(c)) for r, c in zip(rows, cols, strict=True) if iou[r, c] >= min_iou]


class IouTracker:
    """Stable picker ids across frames; call ``update`` once per frame in order."""

    def __init__(self, config: TrackerConfig | None = None) -> None:
        self.config = config or TrackerConfig()
        self._tracks: list[_Track] = []
        self._next_id = 0

    def update(self, detections: Detections) -> list[TrackObservation]:
        c = self.config
        predicted = np.array([t.predicted() for t in self._tracks], np.float32).reshape(-1, 4)
        pairs = assign(iou_matrix(predicted, detections.boxes), c.min_iou)
        matched_tracks = {r for r, _ in pairs}
        matched_dets = {d for _, d in pairs}
        observations: list[TrackObservation] = []
        for r, d in pairs:
            track = self._tracks[r]
            new_box = detections.boxes[d].astype(np.float32)
            shift = 0.5 * ((new_box[:2] + new_box[2:]) - (track.box[:2] + track.box[2:])) / (track.misses + 1)
            step = np.concatenate([shift, shift])  # centre motion only: blob size jitter must not drift
            track.velocity = c.velocity_smoothing * step + (1 - c.velocity_smoothing) * track.velocity
            track.box, track.misses = new_box, 0
            observations.append(TrackObservation(track.track_id, d, new_box, detections.masks[d]))
        survivors = []
        for i, track in enumerate(self._tracks):
            if i not in matched_tracks:
                track.misses += 1
            if track.misses <= c.max_misses:
                survivors.append(track)
        self._tracks = survivors
        for d in range(len(detections)):
            if d not in matched_dets:
                track = _Track(self._next_id, detections.boxes[d].astype(np.float32))
                self._next_id += 1
                self._tracks.append(track)
                observations.append(TrackObservation(track.track_id, d, track.box, detections.masks[d]))
        observations.sort(key=lambda o: o.track_id)
        return observations


def match_to_ground_truth(
    track_boxes: np.ndarray, gt_boxes: np.ndarray, min_iou: float = 0.3
) -> list[tuple[int, int]]:
    """Pairs (track row, ground-truth picker row) for one frame; invisible (NaN) pickers never match."""
    return assign(iou_matrix(track_boxes, gt_boxes), min_iou)
