"""Episode metrics of finished worlds from the state arrays: the same keys, types and arithmetic as
``World.metrics().as_dict()`` plus the env's counters (and replay's jump statistics), batched the Gymnasium
vector-info way (one array per key plus a ``_key`` mask)."""

from __future__ import annotations

from dataclasses import fields
from typing import Any

import numpy as np

from harvestsim.world import EpisodeMetrics

from .source_kernel import REPLAY
from .state import (
    BAND_FB,
    BUSY,
    C_DT,
    CLASS_FB,
    CONFLICTS,
    DISPATCHES,
    DIST,
    EARLY_ARRIVALS,
    FALSE_DISPATCHES,
    INVALID,
    JUMPS,
    MANUAL_TRAYS,
    N_LAT,
    PICKING_S,
    ROBOT_TRAYS,
    STATE,
    TIME,
    TRAYS,
    VectorState,
)
from .world_kernel import MANUAL_TRANSPORT, TRAY_FULL


def finished_metrics(st: VectorState, finished: np.ndarray, n_envs: int, cfg: np.ndarray,
                     source_kind: int) -> dict[str, Any]:
    """``info["episode_metrics"]`` of the worlds in ``finished``: ``{key: (n_envs,) array, "_key": mask}`` with
    the keys, types and floats of ``World.metrics().as_dict()`` plus the env's counters (and replay's jump
    statistics). Vectorised over worlds: per-picker sums run column by column (picker order, as the single env adds
    them) and latency statistics per group of worlds with equal counts (each row as ``latency_stats`` gives it)."""
    e = np.asarray(finished, dtype=np.int64)
    n_p, n_r = st.pf.shape[1], st.rf.shape[1]
    wi = st.wi[e]
    time_s = st.wf[e, TIME]
    duration = np.maximum(time_s, float(cfg[C_DT]))
    lat_stats = np.full((4, e.size), np.nan)
    counts = wi[:, N_LAT]
    for n in np.unique(counts[counts > 0]):
        rows = np.flatnonzero(counts == n)
        lat = st.lat[e[rows], :n]
        lat_stats[0, rows] = lat.mean(axis=1)
        lat_stats[1:3, rows] = np.percentile(lat, [50, 95], axis=1)
        lat_stats[3, rows] = lat.max(axis=1)
    filled = st.pi[e, :, TRAYS].astype(np.int64).sum(axis=1)
    states = st.pi[e, :, STATE]
    values: dict[str, np.ndarray] = {
        "duration_s": time_s, "n_pickers": np.full(e.size, n_p), "n_robots": np.full(e.size, n_r),
        "latency_mean_s": lat_stats[0], "latency_p50_s": lat_stats[1], "latency_p95_s": lat_stats[2],
        "latency_max_s": lat_stats[3], "trays_filled": filled, "robot_trays": wi[:, ROBOT_TRAYS],
        "manual_trays": wi[:, MANUAL_TRAYS], "trays_per_hour": filled * 3600.0 / duration,
        "picker_efficiency": _sum_in_order(st.pf[e, :, PICKING_S]) / (n_p * duration),
        "robot_distance_m": _sum_in_order(st.rf[e, :, DIST]),
        "robot_utilisation": _sum_in_order(st.rf[e, :, BUSY]) / (n_r * duration) if n_r else np.zeros(e.size),
        "dispatches": wi[:, DISPATCHES], "false_dispatches": wi[:, FALSE_DISPATCHES],
        "early_arrivals": wi[:, EARLY_ARRIVALS],
        "open_calls": ((states == TRAY_FULL) | (states == MANUAL_TRANSPORT)).sum(axis=1),
        "invalid_actions": wi[:, INVALID], "conflicts": wi[:, CONFLICTS],
    }
    if source_kind == REPLAY:
        values.update(replay_jumps=wi[:, JUMPS], replay_band_fallbacks=wi[:, BAND_FB],
                      replay_class_fallbacks=wi[:, CLASS_FB])
    mask = np.zeros(n_envs, dtype=bool)
    mask[e] = True
    out: dict[str, Any] = {}
    for key, kind in METRIC_TYPES.items():
        if key not in values:
            continue
        arr = np.zeros(n_envs, dtype=kind)
        arr[e] = values[key]
        out[key], out[f"_{key}"] = arr, mask.copy()
    return out


def _sum_in_order(cols: np.ndarray) -> np.ndarray:
    """Row sums of (worlds, k) added left to right, as Python's ``sum`` over a picker list does (no pairwise
    reordering, so the floats equal the single env's)."""
    total = np.zeros(cols.shape[0])
    for k in range(cols.shape[1]):
        total = total + cols[:, k]
    return total


# every key of info["episode_metrics"] in the single env's order, with its array type
METRIC_TYPES: dict[str, type] = {
    **{f.name: (np.int64 if f.type in ("int", int) else np.float64) for f in fields(EpisodeMetrics)},
    "invalid_actions": np.int64, "conflicts": np.int64,
    "replay_jumps": np.int64, "replay_band_fallbacks": np.int64, "replay_class_fallbacks": np.int64,
}
