"""Per-frame, per-MOR flow descriptors: magnitude and orientation statistics and Correlation Sensitivity.

Orientation is the axial direction of a flow vector in image coordinates (x right, y down), in degrees in
[0, 180): ``atan2(dy, dx) mod 180`` — up and down motion are both 90. (The paper's centres lie in [0, 180].)

Correlation Sensitivity of frame f (the paper: CS = Σ (mag·θ) / (2·S), S = number of flow features) is evaluated
per frame as ``CS_f = sum_i(mag_i * theta_i) / (2 * S_f)`` over the S_f flow features i of the MOR in that frame,
mag in px/frame and theta in degrees — i.e. half the mean of the per-feature product. The paper's attribute
"mean of CS" is this per-frame value (the mean over the MOR's features is already inside it).

The normalised descriptors express magnitude in MOR heights per second (``mag * fps / mor_height``) and use the
5th/95th percentiles instead of min/max, which saturate once a MOR has many features.
"""

from __future__ import annotations

import numpy as np

from .motion import MorFlow

_STATS = ("mean", "std", "range", "min", "max", "rms")
DESCRIPTOR_NAMES: tuple[str, ...] = (
    *(f"mag_{s}" for s in _STATS),
    *(f"ori_{s}" for s in _STATS),
    "cs",
    "nmag_mean",
    "nmag_std",
    "nmag_p5",
    "nmag_p95",
    "nmag_prange",
    "ori_p5",
    "ori_p95",
    "ncs",
    "n_features",
)
DESCRIPTOR_INDEX: dict[str, int] = {n: i for i, n in enumerate(DESCRIPTOR_NAMES)}


def orientation_degrees(dx: np.ndarray, dy: np.ndarray) -> np.ndarray:
    """Axial orientation in degrees in [0, 180)."""
    return np.mod(np.degrees(np.arctan2(dy, dx)), 180.0)


def correlation_sensitivity(magnitude: np.ndarray, orientation_deg: np.ndarray) -> float:
    """CS of one frame: sum(mag * theta) / (2 * S); NaN when there are no features."""
    s = magnitude.size
    if s == 0:
        return float("nan")
    return float(np.sum(magnitude.astype(np.float64) * orientation_deg) / (2.0 * s))


def _stats(values: np.ndarray) -> list[float]:
    v = values.astype(np.float64)
    lo, hi = float(v.min()), float(v.max())
    return [float(v.mean()), float(v.std()), hi - lo, lo, hi, float(np.sqrt(np.mean(v * v)))]


def describe(flow: MorFlow, fps: float) -> np.ndarray:
    """Descriptor vector (float32, ``DESCRIPTOR_NAMES`` order); all NaN except n_features=0 with no features."""
    out = np.full(len(DESCRIPTOR_NAMES), np.nan, np.float32)
    out[-1] = flow.n_features
    if flow.n_features == 0:
        return out
    mag = np.hypot(flow.dx.astype(np.float64), flow.dy.astype(np.float64))
    ori = orientation_degrees(flow.dx.astype(np.float64), flow.dy.astype(np.float64))
    nmag = mag * fps / max(flow.mor_height, 1.0)
    p5, p95 = np.percentile(nmag, [5, 95])
    o5, o95 = np.percentile(ori, [5, 95])
    out[:-1] = [
        *_stats(mag),
        *_stats(ori),
        correlation_sensitivity(mag, ori),
        float(nmag.mean()),
        float(nmag.std()),
        p5,
        p95,
        p95 - p5,
        o5,
        o95,
        correlation_sensitivity(nmag, ori),
    ]
    return out
