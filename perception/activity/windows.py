"""Causal window features per track: statistics of the last few seconds of its per-frame measurements.

Windows are set in seconds (``WindowConfig``) and converted to frames with the video's frame rate, so a model fitted
at 10 fps reads the same time span at 25 fps. The output at frame t only uses frames t - k + 1 .. t of the same
track (never later frames): ``window_features`` (a whole stream at once) and ``TrackWindows`` (streaming, inside
the pipeline) call the same ``summarise`` and give identical rows.

Features: over the short window (default 1.5 s) the mean and spread of every frame measurement and the trend
(least-squares slope per second) of the motion-energy and posture ones; over the long window (default 6 s) the
mean of the key ones, and the periodicity of the non-rigid motion energy (autocorrelation peak at lags of 1-3.3 s,
i.e. 0.3-1 Hz, and the share of its spectrum in that band); detection persistence (share of window frames with
flow) and track age. With ``fast_s`` > 0 (off by default), also the mean of every frame measurement over the last
``fast_s`` and its change from the ``2 * fast_s`` before: an activity switch shows there a second before the
1.5 s window has turned over.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from harvestsim.errors import ConfigError

from .frame_features import FRAME_FEATURE_INDEX, FRAME_FEATURE_NAMES

# The canopy-motion measurements (s_*) are recorded but not classified on: they follow the scene's foliage and wind
# (a model fitted on polytunnel lost ~7 points more on orchard with them).
_UNUSED = ("has_flow", "s_mean", "s_resid", "s_resid_top", "resid_contrast")
_MEAN_STD = tuple(n for n in FRAME_FEATURE_NAMES if n not in _UNUSED)
_TREND = ("e_mean", "e_p90", "e_resid", "mass_y", "aspect", "speed")
_LONG_MEAN = ("e_mean", "e_p90", "e_resid", "e_top", "moving_share", "speed", "speed_x", "scale_rate", "mass_y",
              "aspect")
_LONG_STD = ("e_resid", "e_p90", "mass_y")
_CURRENT = ("e_p90", "e_resid", "speed")
PERIODIC_SOURCE = "e_resid"
BAND_HZ = (0.3, 1.0)

WINDOW_FEATURE_NAMES: tuple[str, ...] = (
    *(f"{n}_mean" for n in _MEAN_STD),
    *(f"{n}_std" for n in _MEAN_STD),
    *(f"{n}_trend" for n in _TREND),
    *(f"{n}_long_mean" for n in _LONG_MEAN),
    *(f"{n}_long_std" for n in _LONG_STD),
    *(f"{n}_now" for n in _CURRENT),
    "period_acf",
    "period_band_share",
    "seen_short",
    "seen_long",
    "age",
)
_IDX = {k: np.array([FRAME_FEATURE_INDEX[n] for n in names]) for k, names in
        (("ms", _MEAN_STD), ("trend", _TREND), ("lmean", _LONG_MEAN), ("lstd", _LONG_STD), ("now", _CURRENT))}
_PERIODIC = FRAME_FEATURE_INDEX[PERIODIC_SOURCE]
_HAS_FLOW = FRAME_FEATURE_INDEX["has_flow"]
FAST_FEATURE_NAMES: tuple[str, ...] = (*(f"{n}_fast" for n in _MEAN_STD), *(f"{n}_fast_change" for n in _MEAN_STD))


@dataclass(frozen=True)
class WindowConfig:
    """Window lengths in seconds: ``short_s`` for mean / spread / trend, ``long_s`` for context and periodicity,
    ``fast_s`` for the switch-detecting means (0: none, the shipped default's features)."""

    short_s: float = 1.5
    long_s: float = 6.0
    fast_s: float = 0.0

    def __post_init__(self) -> None:
        if not 0.1 <= self.short_s <= 30:
            raise ConfigError(f"window.short_s must be in [0.1, 30] s, got {self.short_s}")
        if not self.short_s <= self.long_s <= 60:
            raise ConfigError(f"window.long_s must be in [short_s, 60] s, got {self.long_s}")
        if self.fast_s != 0 and not 0.1 <= self.fast_s <= self.long_s / 3:
            raise ConfigError(f"window.fast_s must be 0 (off) or in [0.1, long_s / 3] s, got {self.fast_s}")

    def frames(self, fps: float) -> tuple[int, int]:
        """(short, long) window lengths in frames at ``fps`` (at least 2 and 4)."""
        return max(2, round(self.short_s * fps)), max(4, round(self.long_s * fps))

    def fast_frames(self, fps: float) -> int:
        """The fast window in frames at ``fps`` (0 when off; else at least 1, and 3 of them fit the long window)."""
        if not self.fast_s:
            return 0
        return max(1, min(round(self.fast_s * fps), self.frames(fps)[1] // 3))

    def feature_names(self) -> tuple[str, ...]:
        """Column names of the rows ``summarise`` makes with this config."""
        return WINDOW_FEATURE_NAMES + (FAST_FEATURE_NAMES if self.fast_s else ())

    def to_dict(self) -> dict[str, float]:
        out = {"short_s": self.short_s, "long_s": self.long_s}
        return {**out, "fast_s": self.fast_s} if self.fast_s else out


def _nanmean_std(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    ok = np.isfinite(x)
    n = ok.sum(axis=0)
    z = np.where(ok, x, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = z.sum(axis=0) / n
        var = np.where(ok, (x - mean) ** 2, 0.0).sum(axis=0) / n
    return mean, np.sqrt(var)


def _trend(t: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Least-squares slope of each column of ``x`` against times ``t`` (s); NaN with fewer than 3 finite values."""
    ok = np.isfinite(x)
    n = ok.sum(axis=0)
    tt = np.where(ok, t[:, None], 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        tm = tt.sum(axis=0) / n
        xm = np.where(ok, x, 0.0).sum(axis=0) / n
        dt = np.where(ok, t[:, None] - tm, 0.0)
        cov = (dt * np.where(ok, x - xm, 0.0)).sum(axis=0)
        var = (dt * dt).sum(axis=0)
        slope = cov / var
    return np.where((n >= 3) & (var > 0), slope, np.nan)


def _periodicity(series: np.ndarray, fps: float) -> tuple[float, float]:
    """Autocorrelation peak at lags of 1/BAND_HZ[1] .. 1/BAND_HZ[0] s and the spectral share of that band."""
    ok = np.isfinite(series)
    if ok.sum() < max(4, series.size // 2):
        return float("nan"), float("nan")
    x = np.where(ok, series, series[ok].mean())
    x = x - x.mean()
    energy = float(np.dot(x, x))
    if energy <= 1e-12:
        return 0.0, 0.0
    n = x.size
    lo, hi = max(1, round(fps / BAND_HZ[1])), min(round(fps / BAND_HZ[0]), (3 * n) // 4)
    full = np.correlate(x, x, "full")[n - 1 :]  # lag 0 .. n-1
    acf = float(full[lo : hi + 1].max()) / energy if hi >= lo else float("nan")
    power = np.abs(np.fft.rfft(x)) ** 2
    freqs = np.fft.rfftfreq(n, 1.0 / fps)
    band = (freqs >= BAND_HZ[0]) & (freqs <= BAND_HZ[1])
    total = float(power[1:].sum())
    return acf, float(power[band].sum() / total) if total > 0 else 0.0


def summarise(times: np.ndarray, rows: np.ndarray, t: int, fps: float, age: int, config: WindowConfig) -> np.ndarray:
    """The window row at frame ``t`` from one track's frames ``times`` (ints, all <= t, ascending) and their
    frame-feature ``rows``; ``age`` is how many frames the track has existed. Only frames > t - long are used."""
    ks, kl = config.frames(fps)
    keep = times > t - kl
    times, rows = times[keep], rows[keep].astype(np.float64)
    short = times > t - ks
    rs, ts = rows[short], times[short] / fps
    mean, std = _nanmean_std(rs[:, _IDX["ms"]])
    trend = _trend(ts, rs[:, _IDX["trend"]])
    lmean, _ = _nanmean_std(rows[:, _IDX["lmean"]])
    _, lstd = _nanmean_std(rows[:, _IDX["lstd"]])
    now = rows[-1, _IDX["now"]] if times.size and times[-1] == t else np.full(len(_CURRENT), np.nan)
    series = np.full(kl, np.nan)
    series[times - (t - kl + 1)] = rows[:, _PERIODIC]
    acf, share = _periodicity(series, fps)
    flow_frames = rows[:, _HAS_FLOW] > 0
    seen_short = float(flow_frames[short].sum()) / ks
    seen_long = float(flow_frames.sum()) / kl
    parts = [mean, std, trend, lmean, lstd, now, [acf, share, seen_short, seen_long, min(age, kl) / kl]]
    kf = config.fast_frames(fps)
    if kf:
        recent = times > t - kf
        before = (times > t - 3 * kf) & ~recent
        fast, _ = _nanmean_std(rows[recent][:, _IDX["ms"]])
        prior, _ = _nanmean_std(rows[before][:, _IDX["ms"]])
        parts += [fast, fast - prior]
    return np.concatenate(parts).astype(np.float32)


def window_features(times: np.ndarray, rows: np.ndarray, fps: float, config: WindowConfig | None = None
                    ) -> np.ndarray:
    """Window rows (m, len(config.feature_names())) for every frame of one track's stream (``times`` ascending)."""
    cfg = config or WindowConfig()
    times = np.asarray(times, np.int64)
    rows = np.asarray(rows, np.float32)
    out = np.empty((times.size, len(cfg.feature_names())), np.float32)
    _, kl = cfg.frames(fps)
    start = 0
    for i, t in enumerate(times):
        while times[start] <= t - kl:
            start += 1
        out[i] = summarise(times[start : i + 1], rows[start : i + 1], int(t), fps, int(t - times[0]) + 1, cfg)
    return out


def has_flow_in_window(window_rows: np.ndarray) -> np.ndarray:
    """Rows whose long window holds at least one frame with flow (the classifier answers only for those)."""
    return np.asarray(window_rows)[..., WINDOW_FEATURE_NAMES.index("seen_long")] > 0


class TrackWindows:
    """Streaming window features for many tracks: ``push`` one frame's row per seen track, in frame order."""

    def __init__(self, fps: float, config: WindowConfig | None = None) -> None:
        self.fps, self.config = float(fps), config or WindowConfig()
        self._long = self.config.frames(self.fps)[1]
        self._buffers: dict[int, deque[tuple[int, np.ndarray]]] = {}
        self._first: dict[int, int] = {}

    def push(self, track_id: int, t: int, row: np.ndarray) -> np.ndarray:
        buf = self._buffers.setdefault(track_id, deque())
        self._first.setdefault(track_id, t)
        buf.append((t, np.asarray(row, np.float32)))
        while buf[0][0] <= t - self._long:
            buf.popleft()
        times = np.fromiter((b[0] for b in buf), np.int64, len(buf))
        rows = np.stack([b[1] for b in buf])
        return summarise(times, rows, t, self.fps, t - self._first[track_id] + 1, self.config)

    def forget(self, live: set[int], t: int) -> None:
        """Drop tracks not in ``live`` whose newest frame left the long window (bounded memory)."""
        for tid in [k for k, b in self._buffers.items() if k not in live and b[-1][0] <= t - self._long]:
            del self._buffers[tid]
            del self._first[tid]
