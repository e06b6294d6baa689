"""Background-subtraction ODM for a fixed headland camera: a reference image of the empty scene, per-frame
photometric normalisation and shake alignment, shadow removal, morphology and connected components.

The reference comes from the video's empty-scene plate (``background.png``) when it has one, else from a
per-pixel median of frames sampled across the clip. Pickers stand still for long stretches while picking, so the
default ``plate`` model only updates pixels it currently sees as background (selective running average): a still
picker never fades into the background. ``mog2`` / ``knn`` (OpenCV's mixture models, fed the same normalised
frames) remain as alternatives; they absorb still pickers after about ``0.1 / learning_rate`` frames.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace
from typing import ClassVar

import cv2
import numpy as np

from harvestsim.errors import ConfigError

from .base import Detections

METHODS = ("plate", "mog2", "knn")


@dataclass(frozen=True)
class BackgroundConfig:
    """Settings of the background-subtraction detector (see ``PRESETS``)."""

    method: str = "plate"  # "plate" (reference difference, selective update), "mog2" or "knn"
    threshold: float = 12.0  # plate: grey levels (largest channel) a pixel must differ from the reference by
    # plate: a pixel must differ from every reference pixel this close (residual shake, sway); in video pixels, so
    # the model's reach is this x its scale (at least 1): 1 px at 640x480, 2 px at 320x240 and 160x120
    tolerance_px: int = 2
    history: int = 300  # mog2/knn
    var_threshold: float = 24.0  # mog2 varThreshold / knn dist2Threshold is 400 x this / 16
    learning_rate: float = 0.01  # plate: per-frame update of background pixels; mog2/knn: model update (-1 = auto)
    normalise: bool = True  # per-channel gain matching the reference's brightness (lighting drift, flicker)
    align_px: int = 4  # largest camera shake (model pixels) undone by phase correlation; 0 = no alignment
    shadow_removal: bool = False  # plate: cast-shadow test; mog2/knn: drop pixels OpenCV marks as shadow
    shadow_ratio: tuple[float, float] = (0.5, 0.9)  # plate: brightness ratio to the reference of a cast shadow
    open_px: int = 3  # opening kernel (removes speckle)
    close_px: int = 5  # closing kernel (joins a person's parts split by thin occluders)
    min_area_fraction: float = 0.0004  # components smaller than this share of the frame are noise
    max_area_fraction: float = 0.5  # components larger than this share are a global change, not a person
    min_aspect: float = 0.8  # box height / width below this is not an upright person
    min_part_fraction: float = 0.00005  # smaller components are dropped before grouping
    join_gap: float = 0.35  # join parts stacked within this share of the group's height (0 = no grouping)
    split_aspect: float = 0.4  # try splitting blobs wider than this x their height (0 = never split)
    split_valley: float = 0.35  # split where a column holds less than this share of the fuller side's peak
    split_dip: float = 0.04  # or where the top edge sinks this share of the height between two heads (0 = off)
    split_own_rows: bool = True  # each side of a split spans its own body's rows (False: every row of its
    # columns, the default until 2026-12-18, which gave a far picker her neighbour's shadow tip)
    prime_frames: int = 20  # frames sampled for the median reference when the video has no plate (0 = none)
    use_plate: bool = True  # prime from the video's background.png when present
    # the model runs on frames shrunk to at most ``working_height`` rows (never enlarged), so the morphology kernels
    # (model pixels) do not swallow a far picker on a small video: 640x480 runs at half size, 320x240 and 160x120 at
    # their own; masks come back full size. 0: resize by ``scale`` instead (1.0 = full resolution)
    working_height: int = 240
    scale: float = 0.5

    PRESETS: ClassVar[dict[str, dict]] = {
        "default": {},
        "full-resolution": {"working_height": 0, "scale": 1.0, "align_px": 8, "open_px": 5, "close_px": 13},
        "mog2": {"method": "mog2", "learning_rate": 0.001},
        "knn": {"method": "knn", "learning_rate": 0.001},
        "shadows": {"shadow_removal": True},
        # the default until 2026-12-17: misses more far and post-occluded pickers (library box recall 0.849 against
        # 0.885 for today's default at equal precision; docs/perception.md, "Misses are a lever of their own")
        "strict": {"threshold": 16.0, "join_gap": 0.15, "split_own_rows": False},
        "split-columns": {"split_own_rows": False},  # the default until 2026-12-18
        "legacy": {  # the detector before the plate / normalisation work, kept for comparison
            "method": "mog2", "shadow_removal": True, "learning_rate": 0.002, "normalise": False, "align_px": 0,
            "use_plate": False, "close_px": 9, "min_area_fraction": 0.004, "max_area_fraction": 1.0,
            "join_gap": 0.0, "split_aspect": 0.0,
        },
    }

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ConfigError(f"background.method must be one of {', '.join(METHODS)}, got {self.method!r}")
        if self.history < 1:
            raise ConfigError(f"background.history must be >= 1, got {self.history}")
        for name in ("var_threshold", "threshold"):
            if getattr(self, name) <= 0:
                raise ConfigError(f"background.{name} must be > 0, got {getattr(self, name)}")
        if not (self.learning_rate == -1 or 0 <= self.learning_rate <= 1):
            raise ConfigError(f"background.learning_rate must be -1 or in [0, 1], got {self.learning_rate}")
        if self.method == "plate" and self.learning_rate == -1:
            raise ConfigError("background.learning_rate must be in [0, 1] for method 'plate', got -1")
        for name in ("open_px", "close_px", "prime_frames", "tolerance_px", "align_px"):
            if getattr(self, name) < 0:
                raise ConfigError(f"background.{name} must be >= 0, got {getattr(self, name)}")
        if not 0.1 <= self.scale <= 1:
            raise ConfigError(f"background.scale must be in [0.1, 1], got {self.scale}")
        if self.working_height != 0 and not 32 <= self.working_height <= 4320:
            raise ConfigError(f"background.working_height must be 0 (use scale) or in [32, 4320] rows, "
                              f"got {self.working_height}")
        if not 0 <= self.min_area_fraction < self.max_area_fraction <= 1:
            raise ConfigError(f"background.min_area_fraction/max_area_fraction must satisfy 0 <= min < max <= 1, "
                              f"got {self.min_area_fraction}, {self.max_area_fraction}")
        low, high = self.shadow_ratio
        if not 0 < low < high < 1:
            raise ConfigError(f"background.shadow_ratio must satisfy 0 < low < high < 1, got {self.shadow_ratio}")

    @classmethod
    def preset(cls, name: str) -> BackgroundConfig:
        if name not in cls.PRESETS:
            raise ConfigError(f"unknown background preset {name!r} (allowed: {', '.join(cls.PRESETS)})")
        return cls(**cls.PRESETS[name])

    def replace(self, **changes) -> BackgroundConfig:
        return replace(self, **changes)


def _ellipse(size: int) -> np.ndarray | None:
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size)) if size > 1 else None


def _channel_max(img: np.ndarray) -> np.ndarray:
    b, g, r = cv2.split(img)
    return cv2.max(cv2.max(b, g), r)


def _channel_min(img: np.ndarray) -> np.ndarray:
    b, g, r = cv2.split(img)
    return cv2.min(cv2.min(b, g), r)


class BackgroundDetector:
    """Foreground blobs of a fixed camera's frames as person instances."""

    name = "background"

    def __init__(self, config: BackgroundConfig | None = None) -> None:
        self.config = c = config or BackgroundConfig()
        self._model = None
        if c.method == "mog2":
            self._model = cv2.createBackgroundSubtractorMOG2(c.history, c.var_threshold, c.shadow_removal)
        elif c.method == "knn":
            self._model = cv2.createBackgroundSubtractorKNN(c.history, 400.0 * c.var_threshold / 16.0, c.shadow_removal)
        self._open, self._close = _ellipse(c.open_px), _ellipse(c.close_px)
        self._tolerance: np.ndarray | None = None  # set per frame size (``_resize``): tolerance_px x model scale
        self._tolerance_scale: float | None = None
        self._guard = _ellipse(2 * c.close_px + 1)  # no update next to foreground (a person's fringe)
        self._ref: np.ndarray | None = None  # float32 reference at model scale
        self._ref_gray: np.ndarray | None = None
        self._window: np.ndarray | None = None
        self.primed_from: str | None = None  # "plate", "median" or None

    @classmethod
    def create(cls, config: BackgroundConfig, video=None) -> BackgroundDetector:
        """The registry's factory (the video is used later, by :meth:`prepare`)."""
        return cls(config)

    # -- priming -------------------------------------------------------------------------------------------
    def prepare(self, video, frames: Sequence[np.ndarray] | None = None) -> None:
        """Start from the video's empty-scene plate (``background.png``) when it has one and the config allows
        it, else from the median of ``prime_frames`` frames sampled across the clip."""
        c, n = self.config, video.labels.n_frames
        plate = video.background() if c.use_plate else None
        if plate is not None:
            self.prime_plate(plate)
        elif c.prime_frames > 0 and n > 0:
            idx = set(np.linspace(0, n - 1, min(n, c.prime_frames)).round().astype(int).tolist())
            source = frames if frames is not None else video.frames()
            self.prime(f for i, f in enumerate(source) if i in idx)

    def prime(self, frames: Iterable[np.ndarray]) -> None:
        """Start from the per-pixel median of ``frames`` (an empty-scene estimate when pickers move)."""
        small = [self._resize(f) for f in frames]
        if small:
            self._set_reference(np.median(np.stack(small), axis=0).astype(np.uint8), "median")

    def prime_plate(self, plate: np.ndarray) -> None:
        """Start from an image of the empty scene (the video's ``background.png``)."""
        self._set_reference(self._resize(np.asarray(plate, np.uint8)), "plate")

    @property
    def primed(self) -> bool:
        return self._ref is not None

    def _set_reference(self, small: np.ndarray, source: str) -> None:
        self._ref = small.astype(np.float32)
        self._ref_gray = cv2.cvtColor(small, cv2.COLOR_BGR2GRAY).astype(np.float32)
        self._window = cv2.createHanningWindow(self._ref_gray.shape[::-1], cv2.CV_32F)
        if self._model is not None:
            self._model.apply(small, learningRate=1.0)
            for _ in range(10):
                self._model.apply(small, learningRate=0.1)
        self.primed_from = source

    # -- per frame -----------------------------------------------------------------------------------------
    def model_scale(self, frame_height: int) -> float:
        """The factor frames of this height are resized by before modelling (``working_height`` / height, at
        most 1; ``scale`` when ``working_height`` is 0)."""
        c = self.config
        return min(1.0, c.working_height / max(1, frame_height)) if c.working_height else c.scale

    def _resize(self, frame: np.ndarray) -> np.ndarray:
        h, w = frame.shape[:2]
        s = self.model_scale(h)
        if s != self._tolerance_scale:  # once per video: its frames share one size
            self._set_tolerance(s)
        if s == 1.0:
            return frame
        return cv2.resize(frame, (max(1, round(w * s)), max(1, round(h * s))), interpolation=cv2.INTER_AREA)

    def _set_tolerance(self, scale: float) -> None:
        """The sway-tolerance kernel for frames modelled at ``scale``: ``tolerance_px`` video pixels, at least one
        model pixel (none when ``tolerance_px`` is 0)."""
        px = self.config.tolerance_px
        self._tolerance = _ellipse(2 * max(1, round(px * scale)) + 1) if px else None
        self._tolerance_scale = scale

    def _aligned(self, small: np.ndarray) -> np.ndarray:
        """``small`` shifted onto the reference by phase correlation (camera shake), as float32."""
        img = small.astype(np.float32)
        if not self.config.align_px or self._ref_gray is None:
            return img
        gray = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
        (dx, dy), _ = cv2.phaseCorrelate(self._ref_gray, gray, self._window)
        if max(abs(dx), abs(dy)) > self.config.align_px or max(abs(dx), abs(dy)) < 0.25:
            return img
        m = np.float32([[1, 0, -dx], [0, 1, -dy]])
        return cv2.warpAffine(img, m, img.shape[1::-1], flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)

    def _normalised(self, img: np.ndarray) -> np.ndarray:
        """``img`` with each channel's gain set so its median ratio to the reference is 1 (global lighting)."""
        if not self.config.normalise or self._ref is None:
            return img
        sub, ref = img[::4, ::4].reshape(-1, 3), self._ref[::4, ::4].reshape(-1, 3)
        ok = (sub > 12).all(axis=1) & (sub < 245).all(axis=1) & (ref > 12).all(axis=1) & (ref < 245).all(axis=1)
        if ok.sum() < 50:
            return img
        gain = np.median(ref[ok] / sub[ok], axis=0).astype(np.float32)
        return img * gain

    def foreground(self, frame: np.ndarray) -> np.ndarray:
        """Cleaned foreground mask uint8 0/255 at the model's scale (``model_scale`` of the frame size)."""
        c = self.config
        small = self._resize(frame)
        if self._ref is None:  # never primed: the first frame is the reference
            self._set_reference(small, "first-frame")
        img = self._normalised(self._aligned(small))
        if self._model is not None:
            fg = self._model.apply(np.clip(img, 0, 255).astype(np.uint8), learningRate=c.learning_rate)
            if c.shadow_removal:
                fg = np.where(fg == 255, 255, 0).astype(np.uint8)  # OpenCV marks shadows 127
        else:
            fg = self._plate_foreground(img)
        if self._open is not None:
            fg = cv2.morphologyEx(fg, cv2.MORPH_OPEN, self._open)
        if self._close is not None:
            fg = cv2.morphologyEx(fg, cv2.MORPH_CLOSE, self._close)
        if self._model is None and c.learning_rate > 0:
            keep = cv2.bitwise_not(cv2.dilate(fg, self._guard))
            cv2.accumulateWeighted(img, self._ref, c.learning_rate, mask=keep)
            self._ref_gray = cv2.cvtColor(self._ref, cv2.COLOR_BGR2GRAY)
        return fg

    def _plate_foreground(self, img: np.ndarray) -> np.ndarray:
        c, ref = self.config, self._ref
        assert ref is not None
        if self._tolerance is not None:
            low, high = cv2.erode(ref, self._tolerance), cv2.dilate(ref, self._tolerance)
            diff = cv2.max(cv2.subtract(low, img), cv2.subtract(img, high))
        else:
            diff = cv2.absdiff(img, ref)
        fg = _channel_max(diff) > c.threshold
        if c.shadow_removal:
            ratio = cv2.divide(img, cv2.max(ref, 1.0))
            r_min, r_max = _channel_min(ratio), _channel_max(ratio)
            lo, hi = c.shadow_ratio
            fg &= ~((r_min >= lo) & (r_max <= hi) & (r_max - r_min < 0.1))
        return fg.view(np.uint8) * np.uint8(255)

    def detect(self, frame: np.ndarray, frame_index: int) -> Detections:
        c = self.config
        fg = self.foreground(frame)
        h, w = frame.shape[:2]
        n, labels, stats, _ = cv2.connectedComponentsWithStats(fg, connectivity=8, ltype=cv2.CV_16U)
        parts = [i for i in range(1, n) if stats[i, cv2.CC_STAT_AREA] >= max(1, c.min_part_fraction * fg.size)]
        groups = _group_parts(parts, stats, c.join_gap) if c.join_gap > 0 else [([i], _box(stats, i)) for i in parts]
        people: list[tuple[list[int], np.ndarray]] = []
        for ids, box in groups:
            people += _split_side_by_side(labels, ids, box, c.split_aspect, c.split_valley, c.split_dip, depth=2,
                                          own_rows_gap=c.join_gap if c.split_own_rows else None)
        min_area, max_area = max(1.0, c.min_area_fraction * fg.size), c.max_area_fraction * fg.size
        sx, sy = w / fg.shape[1], h / fg.shape[0]
        masks, boxes, scores = [], [], []
        for ids, (x0, y0, x1, y1) in people:
            crop = np.isin(labels[y0:y1, x0:x1], ids)
            area = int(np.count_nonzero(crop))
            if not min_area <= area <= max_area or (y1 - y0) < c.min_aspect * (x1 - x0):
                continue
            fx0, fy0, fx1, fy1 = round(x0 * sx), round(y0 * sy), min(w, round(x1 * sx)), min(h, round(y1 * sy))
            full = np.zeros((h, w), bool)
            full[fy0:fy1, fx0:fx1] = cv2.resize(crop.view(np.uint8), (fx1 - fx0, fy1 - fy0),
                                                interpolation=cv2.INTER_NEAREST).view(bool)
            masks.append(full)
            boxes.append((fx0, fy0, fx1, fy1))
            scores.append(area / max(1.0, (x1 - x0) * (y1 - y0)))  # solidity: a person blob is fairly compact
        if not masks:
            return Detections.empty(h, w)
        return Detections(np.stack(masks), np.array(boxes, np.float32), np.array(scores, np.float32))


def _box(stats: np.ndarray, i: int) -> np.ndarray:
    x, y, bw, bh = (int(v) for v in stats[i, :4])
    return np.array([x, y, x + bw, y + bh])


def _group_parts(parts: list[int], stats: np.ndarray, join_gap: float) -> list[tuple[list[int], np.ndarray]]:
    """Join the pieces of one person that thin occluders or background-coloured clothes cut apart: a smaller part
    joins a larger group when it lies mostly within the group's columns and at most ``join_gap`` x the group's
    height above or below it."""
    groups: list[tuple[list[int], np.ndarray]] = []
    for i in sorted(parts, key=lambda k: -int(stats[k, cv2.CC_STAT_AREA])):
        b = _box(stats, i)
        for ids, g in groups:
            overlap = min(b[2], g[2]) - max(b[0], g[0])
            gap = max(b[1] - g[3], g[1] - b[3], 0)
            if overlap >= 0.5 * (b[2] - b[0]) and gap <= join_gap * (g[3] - g[1]):
                ids.append(i)
                g[:2], g[2:] = np.minimum(g[:2], b[:2]), np.maximum(g[2:], b[2:])
                break
        else:
            groups.append(([i], b))
    return groups


def _split_side_by_side(labels: np.ndarray, ids: list[int], box: np.ndarray, aspect: float, valley: float,
                        dip: float, depth: int, *, own_rows_gap: float | None) -> list[tuple[list[int], np.ndarray]]:
    """Split a blob wider than ``aspect`` x its height into two pickers standing side by side: at its weakest
    column when that holds less than ``valley`` x the fuller column of either side, or where the blob's top edge
    dips more than ``dip`` x its height between two heads. Each side spans the rows of its own body only
    (:func:`_side_rows`, grouping pieces within ``own_rows_gap``), not a neighbour's foot or shadow that reaches past
    the cut; ``own_rows_gap=None`` takes every row of its columns instead."""
    x0, y0, x1, y1 = (int(v) for v in box)
    width, height = x1 - x0, y1 - y0
    if depth <= 0 or aspect <= 0 or width < aspect * height or width < 6:
        return [(ids, box)]
    inside = np.isin(labels[y0:y1, x0:x1], ids)
    lo, hi = max(2, int(0.2 * width)), min(width - 2, int(0.8 * width))
    if hi <= lo:
        return [(ids, box)]
    cols = np.convolve(np.count_nonzero(inside, axis=0).astype(np.float32), np.ones(3, np.float32) / 3, "same")
    cut = lo + int(np.argmin(cols[lo:hi]))
    split = cols[cut] < valley * min(cols[:cut].max(), cols[cut:].max())
    if not split and dip > 0:
        top = np.where(inside.any(axis=0), inside.argmax(axis=0), height).astype(np.float32)
        top = cv2.medianBlur(top.reshape(1, -1), 5).ravel() if width >= 5 else top
        left, right = np.minimum.accumulate(top), np.minimum.accumulate(top[::-1])[::-1]
        depth_at = top[lo:hi] - np.maximum(left[lo:hi], right[lo:hi])  # how far the edge sinks below both heads
        deepest = float(depth_at.max())
        if deepest >= dip * height:  # cut in the middle of the deepest stretch (between the shoulders)
            cut, split = lo + int(np.median(np.flatnonzero(depth_at >= deepest - 0.5))), True
    if not split:
        return [(ids, box)]
    out = []
    for a, b in ((x0, x0 + cut), (x0 + cut, x1)):
        side = inside[:, a - x0 : b - x0]
        rows = _column_rows(side) if own_rows_gap is None else _side_rows(side, own_rows_gap)
        if rows is not None:
            sub = np.array([a, y0 + rows[0], b, y0 + rows[1]])
            out += _split_side_by_side(labels, ids, sub, aspect, valley, dip, depth - 1, own_rows_gap=own_rows_gap)
    return out


def _column_rows(side: np.ndarray) -> tuple[int, int] | None:
    """First and last+1 row holding any of the side's pixels."""
    rows = np.flatnonzero(side.any(axis=1))
    return (int(rows[0]), int(rows[-1]) + 1) if rows.size else None


def _side_rows(side: np.ndarray, join_gap: float) -> tuple[int, int] | None:
    """First and last+1 row of one side of a split: the pieces grouped (as :func:`_group_parts` does) with the
    side's largest piece. Pieces left out are the other picker's, cut off where she reaches past the cut column
    (a foot, the tip of her shadow below a far picker); counting them doubled a far picker's MOR height."""
    n, _, stats, _ = cv2.connectedComponentsWithStats(np.ascontiguousarray(side, np.uint8), connectivity=8)
    if n <= 1:
        return None
    groups = _group_parts(list(range(1, n)), stats, join_gap)  # the first group grows from the largest piece
    _, top, _, bottom = groups[0][1]
    return int(top), int(bottom)
