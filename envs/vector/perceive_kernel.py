"""What one world's pickers look like to the dispatcher, in numba: the step's FL labels from the batched source
(``envs.vector.source_kernel``), the ``PerceivedPickers`` summary (BFL, window shares, NP run, picked time) and the
observation row of ``envs.layout`` (a port of ``TrayDispatchEnv._observation``)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from harvestsim.activity import MISSING_LABEL

from .source_kernel import (
    A_BEFORE,
    A_BFL,
    A_HIST,
    A_KCOLL,
    A_NP,
    A_OUT,
    A_P,
    A_PEND_N,
    CONFUSION,
    MISSING_HISTORY,
    N_ACT,
    ORACLE,
    _flush,
    confusion_pieces,
    oracle_pieces,
    replay_pieces,
)
from .state import (
    ASSIGNED,
    BFL,
    C_CAP,
    C_EPISODE_S,
    C_FPS,
    C_FPT,
    C_LANE,
    C_MAX_ROUTE,
    C_ROW_LEN,
    C_STEP_S,
    END,
    ERR,
    FILL,
    HIST,
    KEY,
    LAST_COLL,
    LAST_TRUTH,
    LC0,
    LOAD,
    NP_RUN_S,
    PICKED_S,
    POS,
    PX,
    PY,
    RING_POS,
    RSTATE,
    RUN_LEFT,
    RX,
    RY,
    TARGET,
)

MISSING = int(MISSING_LABEL)
N_ROBOT_STATES = 5
TIME_SCALE = 1800.0  # envs.layout.TIME_SCALE_S


@njit(cache=True, _nrt=False, inline="always")
def begin(acc, p, q, i: int, start_t: float, cfg) -> None:
    """Start picker i's step: empty counts, her BFL state, the frame of a collection this step (or none)."""
    acc[A_P] = acc[A_NP] = acc[A_BEFORE] = acc[A_OUT] = acc[A_PEND_N] = 0
    acc[A_KCOLL] = -1
    if p[i, LAST_COLL] != p[i, LC0]:
        acc[A_KCOLL] = int(np.rint((p[i, LAST_COLL] - start_t) / cfg[0])) * int(cfg[C_FPT])
    acc[A_HIST] = q[i, HIST]
    acc[A_BFL] = q[i, BFL]


@njit(cache=True, _nrt=False, inline="always")
def perceive(p, q, win, ring_pos: int, acc, i: int, n: int, cfg) -> None:
    """``PerceivedPickers.update`` for picker i from the step's accumulated runs (``n`` frames)."""
    fps = cfg[C_FPS]
    if acc[A_KCOLL] >= 0:
        p[i, PICKED_S] = -acc[A_BEFORE] / fps  # the frames before the collection don't count
    p[i, PICKED_S] += acc[A_P] / fps
    win[i, ring_pos, 0] = acc[A_NP]
    win[i, ring_pos, 1] = acc[A_P] + acc[A_NP]
    win[i, ring_pos, 2] = n - acc[A_P] - acc[A_NP]
    if n:
        q[i, BFL] = acc[A_BFL]
        q[i, HIST] = acc[A_HIST]
    p[i, NP_RUN_S] = p[i, NP_RUN_S] + cfg[C_STEP_S] if q[i, BFL] == 0 else 0.0


@njit(cache=True, _nrt=False)
def reset_perception(p, q, win, activity) -> None:
    """``PerceivedPickers.reset`` (picked time warm-started from the tray fill) and the sources' per-picker state."""
    for i in range(p.shape[0]):
        q[i, BFL] = MISSING
        q[i, HIST] = MISSING_HISTORY
        p[i, NP_RUN_S] = 0.0
        p[i, PICKED_S] = p[i, FILL]
        q[i, RUN_LEFT], q[i, LAST_TRUTH], q[i, ERR] = -1, 0, 0
        q[i, KEY], q[i, POS], q[i, END] = -1, 0, 0
    win[:] = 0
    activity[:] = 0.0


# ------------------------------------------------------------------------------------------------ observation
@njit(cache=True, _nrt=False)
def clip01(v: float) -> np.float32:
    x = np.float32(v)
    return np.float32(0.0) if x < 0 else (np.float32(1.0) if x > 1 else x)


@njit(cache=True, _nrt=False, inline="always")
def write_observation(obs, p, q, r, s, win, activity, time_s: float, cfg, act_block: bool) -> None:
    """``TrayDispatchEnv._observation`` into one row (float64 features rounded to float32, clipped to [0, 1])."""
    n_p, n_r = p.shape[0], r.shape[0]
    lane, row_len, max_route = cfg[C_LANE], cfg[C_ROW_LEN], cfg[C_MAX_ROUTE]
    for i in range(n_p):
        o = i * 10
        bfl = q[i, BFL]
        obs[o] = clip01(0.5 if bfl < 0 else (1.0 if bfl == 0 else 0.0))
        np_count, valid, missing = 0.0, 0.0, 0.0
        for w in range(win.shape[1]):
            np_count += win[i, w, 0]
            valid += win[i, w, 1]
            missing += win[i, w, 2]
        obs[o + 1] = clip01(np_count / valid if valid > 0 else 0.0)
        obs[o + 2] = clip01(min(p[i, NP_RUN_S] / TIME_SCALE, 1.0))
        obs[o + 3] = clip01(min((time_s - p[i, LAST_COLL]) / TIME_SCALE, 1.0))
        obs[o + 4] = clip01(min(p[i, PICKED_S] / TIME_SCALE, 1.0))
        px, py = p[i, PX], p[i, PY]
        best = math.inf
        for j in range(n_r):
            dx = abs(r[j, RX] - px)
            d = abs(r[j, RY] - py) if dx < 1e-9 else r[j, RY] + dx + py
            best = min(best, d)
        obs[o + 5] = clip01(best / max_route)
        obs[o + 6] = 1.0 if q[i, ASSIGNED] >= 0 else 0.0
        obs[o + 7] = clip01(px / lane)
        obs[o + 8] = clip01(py / row_len)
        total = valid + missing
        obs[o + 9] = clip01(missing / total if total > 0 else 0.0)
    base = n_p * 10
    cap = cfg[C_CAP]
    for j in range(n_r):
        o = base + j * (N_ROBOT_STATES + 4)
        obs[o] = clip01(r[j, RX] / lane)
        obs[o + 1] = clip01(r[j, RY] / row_len)
        for k in range(N_ROBOT_STATES):
            obs[o + 2 + k] = 0.0
        obs[o + 2 + s[j, RSTATE]] = 1.0
        obs[o + 2 + N_ROBOT_STATES] = clip01((s[j, TARGET] + 1) / n_p)
        obs[o + 3 + N_ROBOT_STATES] = clip01(s[j, LOAD] / cap)
    k = base + n_r * (N_ROBOT_STATES + 4)
    obs[k] = clip01(min(time_s / cfg[C_EPISODE_S], 1.0))
    if act_block:
        for i in range(n_p):
            for a in range(N_ACT):
                obs[k + 1 + i * N_ACT + a] = clip01(activity[i, a])


@njit(cache=True, _nrt=False, inline="always")
def observe_step(p, q, win, wi, codes, labels, activity, scratch, acc, st, cfg, kind: int, sp, lib_fl, lib_next,
                 lib_proba, choose, fallback, pool_off, pool_start, pool_end, pool_cum, start_t: float, act_block: bool,
                 keep: bool) -> None:
    """The step's FL labels for every picker from the source, then the perception update (``scratch``: (2, 6),
    ``acc``: the run accumulator; ``keep`` also writes the labels into ``labels`` for inspection)."""
    fpt = int(cfg[C_FPT])
    ring_pos = wi[RING_POS]
    total = scratch[0]
    n = codes.shape[1] * fpt
    for i in range(p.shape[0]):
        total[:] = 0.0
        lab = labels[i]
        begin(acc, p, q, i, start_t, cfg)
        if kind == ORACLE:
            seen = oracle_pieces(codes[i], fpt, acc, lab, keep, act_block, total)
        elif kind == CONFUSION:
            seen = confusion_pieces(codes[i], fpt, q[i], sp, st, acc, lab, keep, act_block, total)
        else:
            seen = replay_pieces(codes[i], fpt, q[i], p[i, PY], wi, st, sp, lib_fl, lib_next, lib_proba, choose,
                                 fallback, pool_off, pool_start, pool_end, pool_cum, acc, lab, keep, act_block, total)
            if not act_block:
                seen = 0
        _flush(acc, lab, keep)
        if act_block:
            for a in range(N_ACT):
                activity[i, a] = np.float32(total[a] / seen) if seen > 0 else np.float32(0.0)
        perceive(p, q, win, ring_pos, acc, i, n, cfg)
    wi[RING_POS] = (ring_pos + 1) % win.shape[1]
