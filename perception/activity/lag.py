"""Fixed-lag labels: each frame's FL decided ``lag_s`` seconds later, from the window that ends then.

The window classifier is causal: at a switch its window still holds the previous activity, so its labels lag
every transition by about half a window. Offline (a recorded clip) the label of frame t can wait for frame
t + lag of the same track; ``centred_lag_s`` (half the short window) centres that window on frame t. This only
moves labels in time (no refit, no ground truth); dispatch in the loop keeps the causal labels.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from harvestsim.activity import MISSING_LABEL
from harvestsim.errors import ConfigError

from .windows import WindowConfig

if TYPE_CHECKING:
    from ..pipeline import VideoPerception


def centred_lag_s(window: WindowConfig) -> float:
    """The lag that centres the short window on the labelled frame."""
    return window.short_s / 2.0


def lagged_columns(fl: np.ndarray, track_id: np.ndarray, lag_frames: int) -> np.ndarray:
    """(n, p) FL where frame t of picker j takes the label of the latest frame s in t .. t + lag_frames with the
    same track and a label (so a track's last frames keep their own); frames without a label stay missing."""
    out = np.full_like(fl, MISSING_LABEL)
    n = fl.shape[0]
    for j in range(fl.shape[1]):
        for t in range(n):
            if fl[t, j] == MISSING_LABEL:
                continue
            s = min(n - 1, t + lag_frames)
            while s > t and (track_id[s, j] != track_id[t, j] or fl[s, j] == MISSING_LABEL):
                s -= 1
            out[t, j] = fl[s, j]
    return out


def with_fixed_lag(result: VideoPerception, lag_s: float) -> VideoPerception:
    """A copy of a ``VideoPerception`` whose FL (and its BFL) are decided ``lag_s`` seconds late."""
    if not 0 <= lag_s <= 10:
        raise ConfigError(f"label lag must be in [0, 10] s, got {lag_s}")
    return result.with_labels(lagged_columns(np.asarray(result.fl), np.asarray(result.track_id),
                                             round(lag_s * result.fps)))


__all__ = ["centred_lag_s", "lagged_columns", "with_fixed_lag"]
