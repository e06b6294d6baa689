"""How well an ODM finds the labelled pickers: box recall and precision at an IoU threshold (and at a tight one,
where a box must also fit the picker's height), per video and pooled, plus the share of the frame covered by
detections and the detector's own frame rate."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .pipeline import PipelineConfig
from .tracking import match_to_ground_truth

TIGHT_IOU = 0.6  # a box twice as tall as the picker (IoU 0.5 at most) counts at IoU 0.3, not here


@dataclass(frozen=True)
class DetectionQuality:
    """Counts over one or more videos; visible = labelled picker boxes that are not NaN."""

    visible: int
    found: int  # visible pickers matched by a detection at IoU >= min_iou (one-to-one)
    detections: int
    matched: int  # detections matched to a visible picker
    foreground: float  # mean share of the frame covered by detection masks (NaN without frames)
    frames: int
    seconds: float  # detector time (priming included)
    found_tight: int = 0  # visible pickers matched one-to-one at IoU >= TIGHT_IOU (a box that fits her)

    @property
    def recall(self) -> float:
        return self.found / self.visible if self.visible else float("nan")

    @property
    def precision(self) -> float:
        return self.matched / self.detections if self.detections else float("nan")

    @property
    def recall_tight(self) -> float:
        return self.found_tight / self.visible if self.visible else float("nan")

    @property
    def precision_tight(self) -> float:
        return self.found_tight / self.detections if self.detections else float("nan")

    @property
    def fps(self) -> float:
        return self.frames / self.seconds if self.seconds > 0 else float("nan")

    def __add__(self, other: DetectionQuality) -> DetectionQuality:
        n = self.frames + other.frames
        fg = (self.foreground * self.frames + other.foreground * other.frames) / n if n else float("nan")
        return DetectionQuality(self.visible + other.visible, self.found + other.found,
                                self.detections + other.detections, self.matched + other.matched, fg, n,
                                self.seconds + other.seconds, self.found_tight + other.found_tight)


def frame_box_matches(video, t: int, dets, min_iou: float = 0.3) -> tuple[int, int, int]:
    """(visible labelled pickers, pickers matched one-to-one at IoU >= ``min_iou``, detections) in frame ``t``."""
    gt = np.array([p.boxes[t] for p in video.labels.pickers], np.float32).reshape(-1, 4)
    pairs = match_to_ground_truth(dets.boxes, gt, min_iou) if len(dets) else []
    return int(np.isfinite(gt).all(axis=1).sum()), len(pairs), len(dets)


def detection_quality(video, config: PipelineConfig | None = None, frames: list[np.ndarray] | None = None,
                      min_iou: float = 0.3) -> DetectionQuality:
    """Run ``config``'s detector (primed as the pipeline primes it) over ``video`` and count box matches."""
    cfg = config or PipelineConfig()
    frames = frames if frames is not None else list(video.frames())
    t0 = time.perf_counter()
    detector = cfg.detector.build(video)
    detector.prepare(video, frames)
    seconds = time.perf_counter() - t0
    visible = found = detections = matched = tight = 0
    fg_share: list[float] = []
    for t, frame in enumerate(frames):
        t0 = time.perf_counter()
        dets = detector.detect(frame, t)
        seconds += time.perf_counter() - t0
        v, f, n = frame_box_matches(video, t, dets, min_iou)
        visible, found, matched, detections = visible + v, found + f, matched + f, detections + n
        tight += frame_box_matches(video, t, dets, TIGHT_IOU)[1]
        fg_share.append(float(dets.masks.any(axis=0).mean()) if len(dets) else 0.0)
    fg = float(np.mean(fg_share)) if fg_share else float("nan")
    return DetectionQuality(visible, found, detections, matched, fg, len(frames), seconds, tight)
