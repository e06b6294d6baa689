"""Background-subtraction ODM for fixed cameras: MOG2/KNN, shadow removal, morphology, connected components.

Pickers stand still for long stretches while picking, so the model learns slowly (``learning_rate``) and can be
primed with a per-pixel median of frames sampled across the clip (an empty-scene estimate when pickers move).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, replace
from typing import ClassVar

import cv2
import numpy as np

from harvestsim.errors import ConfigError

from .base import Detections


@dataclass(frozen=True)
class BackgroundConfig:
    """Settings of the background-subtraction detector (see ``PRESETS``)."""

    method: str = "mog2"  # "mog2" or "knn"
    history: int = 300
    var_threshold: float = 24.0  # MOG2 varThreshold / KNN dist2Threshold is 400 x this / 16
    learning_rate: float = 0.002  # per-frame model update; -1 = OpenCV's automatic 1/history
    shadow_removal: bool = True
    open_px: int = 3  # opening kernel (removes speckle)
    close_px: int = 9  # closing kernel (joins a person's parts)
    min_area_fraction: float = 0.004  # components smaller than this share of the frame are noise
    min_aspect: float = 0.8  # box height / width below this is not an upright person (e.g. swaying leaves)
    prime_frames: int = 20  # frames sampled for the median background (0 = no priming)
    scale: float = 0.5  # the model runs on frames resized by this factor (speed); masks come back full size

    PRESETS: ClassVar[dict[str, dict]] = {
        "default": {},
        "full-resolution": {"scale": 1.0},
        "fast-adapting": {"learning_rate": 0.01, "prime_frames": 0},
        "knn": {"method": "knn"},
    }

    def __post_init__(self) -> None:
        if self.method not in ("mog2", "knn"):
            raise ConfigError(f"background.method must be 'mog2' or 'knn', got {self.method!r}")
        if self.history < 1:
            raise ConfigError(f"background.history must be >= 1, got {self.history}")
        if self.var_threshold <= 0:
            raise ConfigError(f"background.var_threshold must be > 0, got {self.var_threshold}")
        if not (self.learning_rate == -1 or 0 <= self.learning_rate <= 1):
            raise ConfigError(f"background.learning_rate must be -1 or in [0, 1], got {self.learning_rate}")
        for name in ("open_px", "close_px", "prime_frames"):
            if getattr(self, name) < 0:
                raise ConfigError(f"background.{name} must be >= 0, got {getattr(self, name)}")
        if not 0.1 <= self.scale <= 1:
            raise ConfigError(f"background.scale must be in [0.1, 1], got {self.scale}")
        if not 0 <= self.min_area_fraction < 1:
            raise ConfigError(f"background.min_area_fraction must be in [0, 1), got {self.min_area_fraction}")

    @classmethod
    def preset(cls, name: str) -> BackgroundConfig:
        if name not in cls.PRESETS:
            raise ConfigError(f"unknown background preset {name!r} (allowed: {', '.join(cls.PRESETS)})")
        return cls(**cls.PRESETS[name])

    def replace(self, **changes) -> BackgroundConfig:
        return replace(self, **changes)


class BackgroundDetector:
    """Foreground blobs of a fixed camera's frames as person instances."""

    name = "background"

    def __init__(self, config: BackgroundConfig | None = None) -> None:
        self.config = config or BackgroundConfig()
        c = self.config
        if c.method == "mog2":
            self._model = cv2.createBackgroundSubtractorMOG2(c.history, c.var_threshold, c.shadow_removal)
        else:
            self._model = cv2.createBackgroundSubtractorKNN(c.history, 400.0 * c.var_threshold / 16.0, c.shadow_removal)
        self._open = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (c.open_px, c.open_px)) if c.open_px > 1 else None
        self._close = (
            cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (c.close_px, c.close_px)) if c.close_px > 1 else None
        )
        self._primed = False

    def prime(self, frames: Iterable[np.ndarray]) -> None:
        """Start the model from the per-pixel median of ``frames`` (an estimate of the empty scene)."""
        small = [self._resize(f) for f in frames]
        if not small:
            return
        stack = np.stack(small)
        median = np.median(stack, axis=0).astype(np.uint8)
        self._model.apply(median, learningRate=1.0)
        for _ in range(10):
            self._model.apply(median, learningRate=0.1)
        self._primed = True

    def _resize(self, frame: np.ndarray) -> np.ndarray:
        s = self.config.scale
        if s == 1.0:
            return frame
        h, w = frame.shape[:2]
        return cv2.resize(frame, (max(1, round(w * s)), max(1, round(h * s))), interpolation=cv2.INTER_AREA)

    def foreground(self, frame: np.ndarray) -> np.ndarray:
        """Cleaned foreground mask uint8 0/255 at the model's scale (``config.scale`` of the frame size)."""
        fg = self._model.apply(self._resize(frame), learningRate=self.config.learning_rate)
        if self.config.shadow_removal:
            fg = np.where(fg == 255, 255, 0).astype(np.uint8)  # OpenCV marks shadows 127
        if self._open is not None:
            fg = cv2.morphologyEx(fg, cv2.MORPH_OPEN, self._open)
        if self._close is not None:
            fg = cv2.morphologyEx(fg, cv2.MORPH_CLOSE, self._close)
        return fg

    def detect(self, frame: np.ndarray, frame_index: int) -> Detections:
        fg = self.foreground(frame)
        h, w = frame.shape[:2]
        n, labels, stats, _ = cv2.connectedComponentsWithStats(fg, connectivity=8, ltype=cv2.CV_16U)
        min_area = max(1, int(self.config.min_area_fraction * fg.size))
        keep = [
            i for i in range(1, n)
            if stats[i, cv2.CC_STAT_AREA] >= min_area
            and stats[i, cv2.CC_STAT_HEIGHT] >= self.config.min_aspect * stats[i, cv2.CC_STAT_WIDTH]
        ]
        if not keep:
            return Detections.empty(h, w)
        if labels.shape != (h, w):
            labels = cv2.resize(labels, (w, h), interpolation=cv2.INTER_NEAREST)
        masks = np.stack([labels == i for i in keep])
        sx, sy = w / fg.shape[1], h / fg.shape[0]
        x, y = stats[keep, cv2.CC_STAT_LEFT] * sx, stats[keep, cv2.CC_STAT_TOP] * sy
        bw, bh = stats[keep, cv2.CC_STAT_WIDTH] * sx, stats[keep, cv2.CC_STAT_HEIGHT] * sy
        boxes = np.stack([x, y, x + bw, y + bh], axis=1).astype(np.float32)
        # Score: how solid the blob is inside its box (a person blob is fairly compact).
        scores = stats[keep, cv2.CC_STAT_AREA] * sx * sy / np.maximum(1.0, bw * bh)
        return Detections(masks, boxes, scores.astype(np.float32))
