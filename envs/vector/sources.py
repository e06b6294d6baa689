"""The observation sources of the vector env as flat arrays for the kernels: ``oracle``, ``confusion`` (the Markov
error model, drawn per error run) and ``replay`` (index arithmetic into the library's ``ReplayStreams``).

Options are validated by building the single env's source (``harvestsim.observations.make_source``), so both envs
accept and refuse the same ``obs_kwargs``; its settings are then turned into arrays.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from envs.replay import ReplaySource
from harvestsim.errors import ConfigError
from harvestsim.observations import PICKING_CODE, ConfusionSource, OracleSource, fl_probabilities, make_source

from .source_kernel import (
    CONFUSION,
    N_ACT,
    N_SP,
    ORACLE,
    REPLAY,
    S_BY_ACTIVITY,
    S_E_NP,
    S_E_P,
    S_FOCAL,
    S_LOG_STAY,
    S_MIN_DIST,
    S_SETTLE,
    S_SPACING,
)

VECTOR_SOURCES = ("oracle", "confusion", "replay")
N_BANDS = 3


@dataclass(frozen=True)
class BatchedSource:
    """What the kernels need of one source: its kind, parameters and (replay) the library arrays and run pools."""

    name: str
    kind: int
    sp: np.ndarray  # (N_SP,) float64
    lib_fl: np.ndarray  # (M,) int8 library FL labels (replay), else a 1-frame dummy
    lib_next: np.ndarray  # (M,) int64 first frame after m with another label (M at the end): replay reads per run
    lib_proba: np.ndarray  # (M, 6) float32 perceived distribution per library frame, NaN rows unseen
    choose: np.ndarray  # (keys, 3 bands) int64 pool per (sub-activity or class, picker band)
    fallback: np.ndarray  # (keys, 3) int64: 0 none, 1 band fallback, 2 class fallback
    pool_off: np.ndarray  # (pools + 1,) int64 offsets into the run arrays
    pool_start: np.ndarray
    pool_end: np.ndarray
    pool_cum: np.ndarray  # cumulative run lengths per pool (float64), for length-weighted draws

    def kernel_args(self) -> tuple:
        return (self.kind, self.sp, self.lib_fl, self.lib_next, self.lib_proba, self.choose, self.fallback,
                self.pool_off, self.pool_start, self.pool_end, self.pool_cum)


def _log_stay(stay: float) -> float:
    return -math.inf if stay <= 0.0 else (0.0 if stay >= 1.0 else math.log(stay))


def _empty(name: str, kind: int, sp: np.ndarray) -> BatchedSource:
    one = np.zeros(1, np.int64)
    return BatchedSource(name, kind, sp, np.zeros(1, np.int8), np.ones(1, np.int64), np.zeros((1, N_ACT), np.float32),
                         np.zeros((1, N_BANDS), np.int64), np.zeros((1, N_BANDS), np.int64), np.zeros(2, np.int64),
                         one, one, np.ones(1))


def confusion_arrays(source: ConfusionSource) -> BatchedSource:
    """Error rates and the log stay-probability of each (truth, error) state of the Markov error process."""
    c = source.config
    sp = np.zeros(N_SP)
    sp[S_E_NP], sp[S_E_P] = 1.0 - c.specificity, 1.0 - c.sensitivity
    for truth in (0, 1):
        e = sp[S_E_P] if truth else sp[S_E_NP]
        for err in (0, 1):  # P(keep the state) = persistence + (1 - persistence) * P(redraw gives this state)
            sp[S_LOG_STAY + 2 * truth + err] = _log_stay(c.persistence + (1 - c.persistence) * (e if err else 1 - e))
    return _empty("confusion", CONFUSION, sp)


def replay_arrays(source: ReplaySource, with_proba: bool) -> BatchedSource:
    """The library's FL labels and its run pools, with the (key, band) -> pool table of ``ReplaySource``."""
    s = source.streams
    by_activity = source.match == "activity" and s.has_activities
    sp = np.zeros(N_SP)
    sp[S_SETTLE], sp[S_FOCAL], sp[S_MIN_DIST] = source.settle_frames, source.focal_px, source._min_distance_m
    sp[S_BY_ACTIVITY] = float(by_activity)
    sp[S_SPACING] = source.camera_spacing_m or 0.0
    pools: list[np.ndarray] = [s.runs[0], s.runs[1]]  # pool 0/1: the P/NP classes
    n_keys = len(s.activity_runs) if by_activity else 2
    choose = np.zeros((n_keys, N_BANDS), np.int64)
    fallback = np.zeros((n_keys, N_BANDS), np.int64)
    for key in range(n_keys):
        if not by_activity:
            choose[key] = key
            continue
        runs, bands = s.activity_runs[key], s.activity_bands[key]
        first = len(pools)
        pools += [runs[bands == b] for b in range(N_BANDS)] + [runs]
        for b in range(N_BANDS):
            if len(runs) == 0:  # the library never shows this sub-activity: same P/NP class instead
                choose[key, b], fallback[key, b] = int(key == PICKING_CODE), 2
            elif source.distance_bands and len(pools[first + b]):
                choose[key, b] = first + b
            else:
                choose[key, b], fallback[key, b] = first + N_BANDS, int(source.distance_bands)
    lengths = [len(r) for r in pools]
    pool_off = np.concatenate(([0], np.cumsum(lengths))).astype(np.int64)
    runs_all = np.concatenate([np.asarray(r, np.int64).reshape(-1, 2) for r in pools])
    cum_all = np.concatenate([np.cumsum(r[:, 1] - r[:, 0]) if len(r) else np.zeros(0) for r in pools])
    cum_all = cum_all.astype(np.float64)
    if with_proba:
        implied = fl_probabilities(s.fl)
        proba = implied if s.activity_proba is None else np.asarray(s.activity_proba, np.float32)
        proba = np.where(np.isfinite(proba).all(axis=-1, keepdims=True), proba, implied).astype(np.float32)
    else:
        proba = np.zeros((1, N_ACT), np.float32)
    fl = np.ascontiguousarray(s.fl, np.int8)
    return BatchedSource("replay", REPLAY, sp, fl, next_change(fl), proba, choose, fallback, pool_off,
                         runs_all[:, 0].copy(), runs_all[:, 1].copy(), cum_all)


def next_change(fl: np.ndarray) -> np.ndarray:
    """Per frame m, the first frame after m whose label differs (len(fl) when none): label runs in O(1) each."""
    edges = np.flatnonzero(fl[1:] != fl[:-1]) + 1
    ends = np.append(edges, len(fl)).astype(np.int64)
    return ends[np.searchsorted(edges, np.arange(len(fl)), side="right")]


def batched_source(obs_source: Any, obs_kwargs: dict[str, Any] | None, with_proba: bool) -> BatchedSource:
    """The batched form of a source name (or a single-env oracle / confusion / replay source object)."""
    if isinstance(obs_source, str):
        if obs_source not in VECTOR_SOURCES:
            raise ConfigError(f"obs_source = {obs_source!r} is not a vector-env source "
                              f"(known: {', '.join(VECTOR_SOURCES)})")
        source = make_source(obs_source, **(obs_kwargs or {}))
    else:
        source = obs_source
    if isinstance(source, OracleSource):
        return _empty("oracle", ORACLE, np.zeros(N_SP))
    if isinstance(source, ConfusionSource):
        return confusion_arrays(source)
    if type(source) is ReplaySource:
        return replay_arrays(source, with_proba)
    raise ConfigError(f"obs_source = {obs_source!r} is not a vector-env source (known: {', '.join(VECTOR_SOURCES)})")
