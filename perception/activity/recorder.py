"""The activity side of ``run_pipeline``: per-track frame measurements and causal windows each frame, stored per
labelled picker (MOR height, frame and window features, sub-activity probabilities) for the result."""

from __future__ import annotations

import numpy as np

from ..motion import MorFlow
from .frame_features import FRAME_FEATURE_NAMES, KINEMATIC_FEATURES, frame_features, kinematic_features
from .windows import TrackWindows, WindowConfig

N_SUBACTIVITIES = 6
KINEMATIC_SPAN_S = 0.3  # box motion is measured against the box this long ago (one frame at 10 fps is too noisy)


class ActivityRecorder:
    """Call ``observe`` once per frame with the tracks seen (in frame order), then ``store`` per matched picker."""

    def __init__(self, fps: float, n_frames: int, n_pickers: int, window: WindowConfig | None = None) -> None:
        self.fps = float(fps)
        self.windows = TrackWindows(self.fps, window)
        n_window = len(self.windows.config.feature_names())
        shape = (n_frames, n_pickers)
        self.mor_height = np.full(shape, np.nan, np.float32)
        self.frame_features = np.full((*shape, len(FRAME_FEATURE_NAMES)), np.nan, np.float32)
        self.window_features = np.full((*shape, n_window), np.nan, np.float32)
        self.activity_proba = np.full((*shape, N_SUBACTIVITIES), np.nan, np.float32)
        self._rows = np.zeros((0, len(FRAME_FEATURE_NAMES)), np.float32)
        self._win = np.zeros((0, n_window), np.float32)
        self._heights = np.zeros(0, np.float32)
        self._span = max(1, round(KINEMATIC_SPAN_S * self.fps))
        self._boxes: dict[int, list[tuple[int, np.ndarray]]] = {}
        self._kin = slice(len(FRAME_FEATURE_NAMES) - len(KINEMATIC_FEATURES), len(FRAME_FEATURE_NAMES))

    def observe(self, t: int, observations, previous: dict, flows: dict[int, MorFlow]) -> np.ndarray:
        """Window rows (k, len(window.feature_names())) for this frame's ``observations`` (TrackObservation list);
        ``previous``: last frame's observations by track id; ``flows``: this frame's MOR flow by track id."""
        k = len(observations)
        self._rows = np.empty((k, len(FRAME_FEATURE_NAMES)), np.float32)
        self._win = np.empty((k, self.window_features.shape[-1]), np.float32)
        self._heights = np.empty(k, np.float32)
        for i, o in enumerate(observations):
            before = previous.get(o.track_id)
            self._rows[i] = frame_features(flows.get(o.track_id), o.mask, o.box,
                                           None if before is None else before.box, self.fps)
            history = [b for b in self._boxes.get(o.track_id, []) if b[0] >= t - self._span]
            if history:  # the oldest box within the span (the track's own, never another's)
                t0, box0 = history[0]
                self._rows[i, self._kin] = kinematic_features(o.box, box0, self.fps, t - t0)
            self._boxes[o.track_id] = [*history, (t, np.asarray(o.box, np.float32))]
            self._win[i] = self.windows.push(o.track_id, t, self._rows[i])
            self._heights[i] = float(o.box[3] - o.box[1])
        live = {o.track_id for o in observations}
        self.windows.forget(live, t)
        for tid in [k for k in self._boxes if k not in live]:
            del self._boxes[tid]
        return self._win

    def store(self, t: int, picker: int, index: int, proba: np.ndarray | None = None) -> None:
        """Keep observation ``index`` of frame ``t`` as labelled picker ``picker``'s row."""
        self.mor_height[t, picker] = self._heights[index]
        self.frame_features[t, picker] = self._rows[index]
        self.window_features[t, picker] = self._win[index]
        if proba is not None:
            self.activity_proba[t, picker] = proba[index]
