"""Perception in the loop: observation sources that replay a clip library's perceived FL labels.

Each picker's ground-truth timeline from the world model is mapped onto library frames of the same
ground-truth *sub-activity* (picking, idle, loading, unloading, transport, walking), in contiguous runs, so the
perception pipeline's real temporal structure (its lag after a transition, error runs, misses) reaches the
agent, and a picker waiting with a full tray is shown frames of pickers waiting, not of pickers walking:

* when the world picker's sub-activity changes, her stream jumps to the *start* of a library run of the new
  sub-activity (a real transition, perception lag included);
* when a run is used up while the activity goes on, the stream chains to another run of the same sub-activity,
  entering it ``settle_frames`` in (steady state, not a second transition);
* runs are drawn from the picker's distance band (MOR height expected at her distance from the camera that sees
  her: < 40, 40-100, > 100 px) where the library has that sub-activity in that band, else from any band, else (a
  library without that sub-activity) from runs of the same P/NP class; both fallbacks are counted and reported
  in ``episode_metrics`` (``replay_band_fallbacks``, ``replay_class_fallbacks``).

Cameras: a fixed camera sees a picker only as far as the library was filmed (the renderer's 2.5-25 m), so a
field's rows carry one camera every ``camera_spacing_m`` (default: that visible range, 25 m), each looking down
the row, and a picker at ``y`` metres is ``y mod camera_spacing_m`` from the one behind her.
``camera_spacing_m=None`` is a single headland camera for the whole row: pickers beyond its range all read as the
farthest band, whose frames the library hardly has (most of a 120 m row would replay 25 m frames).

``match="class"`` restores the P/NP-only mapping (for comparison). Runs are drawn with probability proportional
to their length, from ``self.np_random``-derived streams only.
"""

from __future__ import annotations

import bisect
import numbers
from collections.abc import Callable

import numpy as np

from harvestsim.errors import ConfigError
from harvestsim.observations import PICKING_CODE
from harvestsim.video.config import RenderConfig
from harvestsim.world import World
from perception.streams import ReplayStreams, expected_mor_height, height_band

MATCH_MODES = ("activity", "class")

Pool = tuple[list[float], list[tuple[int, int]]]  # cumulative run lengths, runs


def _pool(runs: np.ndarray) -> Pool | None:
    if len(runs) == 0:
        return None
    return np.cumsum(runs[:, 1] - runs[:, 0]).tolist(), [(int(a), int(b)) for a, b in runs]


def check_camera_spacing(camera_spacing_m: float | str | None) -> float | None:
    """``camera_spacing_m`` as metres (``"visible"``: the renderer's filmed range) or None (one headland camera);
    a :class:`ConfigError` naming the value otherwise."""
    render = RenderConfig()
    if camera_spacing_m == "visible":
        camera_spacing_m = render.max_distance_m
    if camera_spacing_m is not None and (
        not isinstance(camera_spacing_m, numbers.Real) or isinstance(camera_spacing_m, bool)
        or not render.min_distance_m < float(camera_spacing_m) <= 1e4
    ):
        raise ConfigError(
            f"replay camera_spacing_m = {camera_spacing_m!r} must be None (one headland camera) or metres in "
            f"({render.min_distance_m}, 10000]"
        )
    return None if camera_spacing_m is None else float(camera_spacing_m)


class ReplaySource:
    """Observation source ``replay``: FL labels replayed from a clip library (see module docstring)."""

    name = "replay"

    def __init__(
        self,
        streams: ReplayStreams | Callable[[], ReplayStreams] | None = None,
        settle_frames: int = 10,
        library: str = "default",
        root: str | None = None,
        match: str = "activity",
        distance_bands: bool = True,
        focal_px: float | None = None,
        camera_spacing_m: float | str | None = "visible",
    ) -> None:
        if match not in MATCH_MODES:
            raise ConfigError(f"replay match = {match!r} (allowed: {', '.join(MATCH_MODES)})")
        self._streams_or_loader = streams
        self.library = library
        self.root = root
        self.settle_frames = int(settle_frames)
        self.match = match
        self.distance_bands = bool(distance_bands)
        render = RenderConfig()  # the camera the default library was filmed with
        self.focal_px = float(focal_px) if focal_px is not None else render.focal_scale * render.width
        self._min_distance_m = render.min_distance_m
        self.camera_spacing_m = check_camera_spacing(camera_spacing_m)
        self._streams: ReplayStreams | None = None

    @property
    def streams(self) -> ReplayStreams:
        if self._streams is None:
            source = self._streams_or_loader
            if source is None:
                from perception.library import load_library_streams

                source = lambda: load_library_streams(self.library, self.root)  # noqa: E731
            self._streams = source if isinstance(source, ReplayStreams) else source()
        return self._streams

    def reset(self, world: World, rng: np.random.Generator) -> None:
        s = self.streams
        n = len(world.pickers)
        self._world = world
        self._rng = rng
        self._frames = world.scenario.frames_per_tick
        self._by_activity = self.match == "activity" and s.has_activities
        # plain Python lists: a jump is a bisect plus one pre-drawn uniform, a few microseconds
        self._class_pools = [_pool(r) for r in s.runs]
        self._activity_pools: list[dict[int, Pool | None]] = []
        if self._by_activity:
            for runs, bands in zip(s.activity_runs, s.activity_bands, strict=True):
                pools = {b: _pool(runs[bands == b]) for b in (0, 1, 2)}
                pools[-1] = _pool(runs)  # any band
                self._activity_pools.append(pools)
        self._uniforms: list[float] = []
        self.pos = np.zeros(n, dtype=np.int64)
        self.end = np.zeros(n, dtype=np.int64)
        self.key = np.full(n, -1, dtype=np.int16)  # sub-activity code (or class) each stream plays now
        self.counts = {"replay_jumps": 0, "replay_band_fallbacks": 0, "replay_class_fallbacks": 0}
        self.last_positions: np.ndarray | None = None  # library frame index behind every label (tests, live)

    def episode_stats(self) -> dict[str, int]:
        """How often streams jumped and fell back to another band or to the P/NP class, this episode."""
        return dict(self.counts)

    def camera_distance(self, y_m: float) -> float:
        """Metres from a picker ``y_m`` into her row to the camera that sees her (see the module docstring)."""
        return y_m if self.camera_spacing_m is None else y_m % self.camera_spacing_m

    def _picker_band(self, i: int) -> int:
        y = self.camera_distance(self._world.pickers[i].position.y)
        return int(height_band(expected_mor_height(np.array([y]), self.focal_px, self._min_distance_m))[0])

    def _choose_pool(self, i: int, key: int) -> Pool:
        if not self._by_activity:
            return self._class_pools[key]  # type: ignore[return-value]
        pools = self._activity_pools[key]
        if pools[-1] is None:  # the library never shows this sub-activity: same P/NP class instead
            self.counts["replay_class_fallbacks"] += 1
            return self._class_pools[int(key == PICKING_CODE)]  # type: ignore[return-value]
        if self.distance_bands:
            banded = pools[self._picker_band(i)]
            if banded is not None:
                return banded
            self.counts["replay_band_fallbacks"] += 1
        return pools[-1]

    def _jump(self, i: int, key: int, settle: bool) -> None:
        if not self._uniforms:
            self._uniforms = self._rng.random(1024).tolist()[::-1]
        cum, runs = self._choose_pool(i, key)
        k = bisect.bisect_right(cum, self._uniforms.pop() * cum[-1])
        start, end = runs[min(k, len(cum) - 1)]
        offset = min(self.settle_frames, (end - start) // 2) if settle else 0
        self.pos[i], self.end[i], self.key[i] = start + offset, end, key
        self.counts["replay_jumps"] += 1

    def observe(self, activity_codes: np.ndarray) -> np.ndarray:
        codes = np.asarray(activity_codes)
        keys = codes.astype(np.int16) if self._by_activity else (codes == PICKING_CODE).astype(np.int16)
        n, ticks = keys.shape
        f = self._frames
        positions = np.empty((n, ticks * f), dtype=np.int64)
        # Fast path, vectorised: the activity holds for the whole step and the current run has frames enough.
        length = ticks * f
        same = (keys == keys[:, :1]).all(axis=1) & (keys[:, 0] == self.key) & (self.end - self.pos > length)
        if same.any():
            positions[same] = self.pos[same, None] + np.arange(length)
            self.pos[same] += length
        for i in np.flatnonzero(~same):
            k = 0
            while k < ticks:  # one segment of equal activity at a time (usually the whole step)
                c = int(keys[i, k])
                k_end = k + 1
                while k_end < ticks and keys[i, k_end] == c:
                    k_end += 1
                if c != self.key[i]:
                    self._jump(i, c, settle=False)
                out, need = k * f, (k_end - k) * f
                while need > 0:
                    take = min(need, int(self.end[i] - self.pos[i]))
                    positions[i, out : out + take] = np.arange(self.pos[i], self.pos[i] + take)
                    self.pos[i] += take
                    out += take
                    need -= take
                    if self.pos[i] >= self.end[i]:
                        self._jump(i, c, settle=True)
                k = k_end
        self.last_positions = positions
        return self.labels_at(positions)

    def labels_at(self, positions: np.ndarray) -> np.ndarray:
        """FL labels of the given library frames (``live`` recomputes these instead of reading the cache)."""
        return self.streams.fl[positions]

    def last_probabilities(self) -> np.ndarray | None:
        """Perceived sub-activity distribution of the last observed frames, when the library stores it."""
        proba = self.streams.activity_proba
        if proba is None or self.last_positions is None:
            return None
        return proba[self.last_positions]


class LiveSource(ReplaySource):
    """Observation source ``live``: the same mapping as ``replay``, but the perception pipeline runs on the
    library's video frames during the episode instead of reading the cache (slow; it exists to show that
    ``replay`` gives exactly the observations ``live`` gives for the same frames).

    The pipeline is causal and stateful (background model, tracks), so a video is perceived from its first frame
    the first time any of its frames is needed, and its labels are kept for the rest of the episode.
    """

    name = "live"

    def __init__(self, library: str = "default", root: str | None = None, settle_frames: int = 10,
                 **mapping: object) -> None:
        from perception.library import load_library

        self.entries = load_library(library, root)
        super().__init__(
            ReplayStreams.from_streams([s for e in self.entries for s in e.streams()]),
            settle_frames=settle_frames,
            library=library,
            root=root,
            **mapping,  # match / distance_bands / focal_px, as for replay
        )
        # stream k covers [offsets[k], offsets[k] + length) of the concatenation, then one separator frame
        self._streams_of = [(e_idx, j) for e_idx, e in enumerate(self.entries) for j in range(e.n_pickers)]
        lengths = [self.entries[e].n_frames + 1 for e, _ in self._streams_of]
        self._offsets = np.concatenate(([0], np.cumsum(lengths)))
        self._live_fl: dict[int, np.ndarray] = {}
        self.videos_perceived = 0

    def _perceive(self, e_idx: int) -> np.ndarray:
        if e_idx not in self._live_fl:
            from perception.api import perceive_video
            from perception.library import library_calibration, library_detector

            entry = self.entries[e_idx]
            calibration = library_calibration(self.library, self.root)
            detector = library_detector(self.library, self.root)
            self._live_fl[e_idx] = perceive_video(entry.video, calibration, detector=detector).fl
            self.videos_perceived += 1
        return self._live_fl[e_idx]

    def labels_at(self, positions: np.ndarray) -> np.ndarray:
        stream = np.searchsorted(self._offsets, positions, side="right") - 1
        out = np.empty(positions.shape, dtype=np.int8)
        for k in np.unique(stream):
            e_idx, picker = self._streams_of[int(k)]
            where = stream == k
            out[where] = self._perceive(e_idx)[positions[where] - self._offsets[k], picker]
        return out
