"""Picker activities: the paper's two classes (P / NP), their sub-activities and timeline segments.

These types are shared by the world model (ground truth), video synthesis (animation) and perception
(labels), so they live in one small module with no heavy imports.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from enum import IntEnum, StrEnum

import numpy as np


class ActivityClass(IntEnum):
    """The seed paper's frame classes. Picking is the *positive* class everywhere in this project."""

    NOT_PICKING = 0
    PICKING = 1

    @property
    def short(self) -> str:
        return "P" if self is ActivityClass.PICKING else "NP"


# FL label code used for "no detection this frame" in perceived label streams (int8 arrays).
MISSING_LABEL = -1


class Activity(StrEnum):
    """Sub-activities a picker can be seen doing. Only ``picking`` is class P; the rest are NP."""

    PICKING = "picking"
    IDLE = "idle"  # standing: waiting for a robot with a full tray, or a short break
    UNLOADING = "unloading"  # handing a full tray over / setting it down (bending, lifting, turning)
    LOADING = "loading"  # taking an empty tray
    TRANSPORT = "transport"  # walking while carrying a tray
    WALKING = "walking"  # walking without a tray (to the next section, turning at the row end)

    @property
    def activity_class(self) -> ActivityClass:
        return ActivityClass.PICKING if self is Activity.PICKING else ActivityClass.NOT_PICKING

    @classmethod
    def parse(cls, name: str) -> Activity:
        """Parse an activity name, raising ValueError that lists the allowed names."""
        try:
            return cls(name.strip().lower())
        except ValueError:
            allowed = ", ".join(a.value for a in cls)
            raise ValueError(f"unknown activity {name!r} (allowed: {allowed})") from None


ACTIVITY_CODES: dict[Activity, int] = {a: i for i, a in enumerate(Activity)}
ACTIVITY_BY_CODE: tuple[Activity, ...] = tuple(Activity)


@dataclass(frozen=True, slots=True)
class ActivitySegment:
    """A run of frames ``[start, end)`` in which one picker does one activity."""

    start: int
    end: int
    activity: Activity

    def __post_init__(self) -> None:
        if self.start < 0 or self.end <= self.start:
            raise ValueError(f"segment [{self.start}, {self.end}) must have 0 <= start < end")

    @property
    def length(self) -> int:
        return self.end - self.start


def segments_to_frames(segments: Sequence[ActivitySegment], n_frames: int) -> np.ndarray:
    """Per-frame activity codes (int8, -1 where no segment covers a frame)."""
    codes = np.full(n_frames, -1, dtype=np.int8)
    for seg in segments:
        codes[seg.start : min(seg.end, n_frames)] = ACTIVITY_CODES[seg.activity]
    return codes


def frames_to_segments(codes: Iterable[int]) -> list[ActivitySegment]:
    """Merge per-frame activity codes into contiguous segments (frames with code -1 are skipped)."""
    arr = np.asarray(list(codes), dtype=np.int64)
    if arr.size == 0:
        return []
    breaks = np.flatnonzero(np.diff(arr)) + 1
    starts = np.concatenate(([0], breaks))
    ends = np.concatenate((breaks, [arr.size]))
    return [
        ActivitySegment(int(s), int(e), ACTIVITY_BY_CODE[int(arr[s])])
        for s, e in zip(starts, ends, strict=True)
        if arr[s] >= 0
    ]


def class_of_codes(codes: np.ndarray) -> np.ndarray:
    """Map activity codes to ActivityClass values (int8), keeping -1 for uncovered frames."""
    picking = ACTIVITY_CODES[Activity.PICKING]
    out = np.where(codes == picking, 1, 0).astype(np.int8)
    out[codes < 0] = MISSING_LABEL
    return out
