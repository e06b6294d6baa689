"""Episode metrics of finished worlds from the state arrays: the same keys, types and arithmetic as
``World.metrics().as_dict()`` plus the env's counters (and replay's jump statistics), batched the Gymnasium
vector-info way (one array per key plus a ``_key`` mask)."""

from __future__ import annotations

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


def world_metrics(st: VectorState, e: int, cfg: np.ndarray, source_kind: int) -> dict[str, Any]:
    """``info["episode_metrics"]`` of world ``e`` (sums in picker / robot order, as the single env adds them)."""
    time_s = float(st.wf[e, TIME])
    duration = max(time_s, float(cfg[C_DT]))
    n_p, n_r = st.pf.shape[1], st.rf.shape[1]
    wi = st.wi[e]
    mean, p50, p95, mx = EpisodeMetrics.latency_stats(st.lat[e, : wi[N_LAT]].tolist())
    filled = sum(st.pi[e, :, TRAYS].tolist())
    states = st.pi[e, :, STATE]
    metrics = EpisodeMetrics(
        duration_s=time_s, n_pickers=n_p, n_robots=n_r,
        latency_mean_s=mean, latency_p50_s=p50, latency_p95_s=p95, latency_max_s=mx,
        trays_filled=filled, robot_trays=int(wi[ROBOT_TRAYS]), manual_trays=int(wi[MANUAL_TRAYS]),
        trays_per_hour=filled * 3600.0 / duration,
        picker_efficiency=sum(st.pf[e, :, PICKING_S].tolist()) / (n_p * duration),
        robot_distance_m=sum(st.rf[e, :, DIST].tolist()),
        robot_utilisation=(sum(st.rf[e, :, BUSY].tolist()) / (n_r * duration)) if n_r else 0.0,
        dispatches=int(wi[DISPATCHES]), false_dispatches=int(wi[FALSE_DISPATCHES]),
        early_arrivals=int(wi[EARLY_ARRIVALS]),
        open_calls=int(((states == TRAY_FULL) | (states == MANUAL_TRANSPORT)).sum()),
    ).as_dict()
    metrics.update(invalid_actions=int(wi[INVALID]), conflicts=int(wi[CONFLICTS]))
    if source_kind == REPLAY:
        metrics.update(replay_jumps=int(wi[JUMPS]), replay_band_fallbacks=int(wi[BAND_FB]),
                       replay_class_fallbacks=int(wi[CLASS_FB]))
    return metrics


def batch_metrics(rows: dict[int, dict[str, Any]], n_envs: int) -> dict[str, Any]:
    """``{key: (N,) array, "_key": mask}`` over the finished worlds in ``rows`` (index -> metrics)."""
    out: dict[str, Any] = {}
    if not rows:
        return out
    mask = np.zeros(n_envs, dtype=bool)
    mask[list(rows)] = True
    first = next(iter(rows.values()))
    for key, value in first.items():
        arr = np.zeros(n_envs, dtype=type(value))
        for e, row in rows.items():
            arr[e] = row[key]
        out[key], out[f"_{key}"] = arr, mask.copy()
    return out
