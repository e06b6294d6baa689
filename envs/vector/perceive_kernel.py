"""What one world's pickers look like to the dispatcher, in numba: the step's FL labels from the batched source
(oracle, confusion, replay), the ``PerceivedPickers`` summary (BFL, window shares, NP run, picked time) and the
observation row of ``envs.layout`` (a port of ``TrayDispatchEnv._observation``)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from harvestsim.activity import MISSING_LABEL
from harvestsim.observations import PICKING_CODE
from perception.streams import BAND_EDGES_PX, PICKER_HEIGHT_M

from .rng import geometric, uniform
from .state import (
    ASSIGNED,
    BAND_FB,
    BFL,
    C_CAP,
    C_EPISODE_S,
    C_FPS,
    C_FPT,
    C_LANE,
    C_MAX_ROUTE,
    C_ROW_LEN,
    C_STEP_S,
    C_TICKS,
    CLASS_FB,
    END,
    ERR,
    FILL,
    H0,
    JUMPS,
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
    TIME,
)

ORACLE, CONFUSION, REPLAY = 0, 1, 2
# source parameters (sp)
S_E_NP, S_E_P, S_LOG_STAY, S_SETTLE, S_FOCAL, S_MIN_DIST, S_BY_ACTIVITY = 0, 1, 2, 6, 7, 8, 9  # log-stay: 4 slots
N_SP = 10
SOURCE = 1  # rng stream
N_ACT = 6
P_CODE = int(PICKING_CODE)
MISSING = int(MISSING_LABEL)
BAND_LOW, BAND_HIGH = BAND_EDGES_PX
N_ROBOT_STATES = 5
TIME_SCALE = 1800.0  # envs.layout.TIME_SCALE_S


@njit(cache=True)
def implied_proba(label: int, out: np.ndarray) -> bool:
    """``fl_probabilities`` of one label into ``out``; False for a missing label (unseen)."""
    if label < 0:
        return False
    for a in range(N_ACT):
        out[a] = 0.0
    if label == 1:
        out[P_CODE] = 1.0
    else:
        for a in range(N_ACT):
            if a != P_CODE:
                out[a] = np.float32(0.2)
    return True


# ------------------------------------------------------------------------------------------------ sources
@njit(cache=True)
def oracle_labels(codes, labels, fpt: int, proba, total) -> int:
    """FL = truth; returns the number of frames with a detection (all)."""
    out = 0
    for k in range(codes.shape[0]):
        c = codes[k]
        v = 1 if c == P_CODE else 0
        for f in range(fpt):
            labels[out + f] = v
        if proba:
            for _f in range(fpt):
                total[c] += np.float32(1.0)
        out += fpt
    return out


@njit(cache=True)
def confusion_labels(codes, labels, fpt: int, q, sp, st, proba, total, tmp) -> int:
    """The Markov error model of ``ConfusionSource``, drawn per error run (geometric lengths), not per frame."""
    out = 0
    for k in range(codes.shape[0]):
        truth = 1 if codes[k] == P_CODE else 0
        if truth != q[LAST_TRUTH]:
            q[RUN_LEFT] = -1  # a new class starts its errors from the marginal rate
        need = fpt
        while need > 0:
            if q[RUN_LEFT] == -1:
                e = sp[S_E_P] if truth else sp[S_E_NP]
                q[ERR] = 1 if uniform(st, SOURCE) < e else 0
                q[RUN_LEFT] = geometric(st, SOURCE, sp[S_LOG_STAY + 2 * truth + q[ERR]])
            elif q[RUN_LEFT] == 0:
                q[ERR] = 1 - q[ERR]  # a run ends when the state changes
                q[RUN_LEFT] = geometric(st, SOURCE, sp[S_LOG_STAY + 2 * truth + q[ERR]])
            take = min(need, q[RUN_LEFT])
            v = truth ^ q[ERR]
            for f in range(take):
                labels[out + f] = v
            if proba:
                implied_proba(v, tmp)
                for _f in range(take):
                    for a in range(N_ACT):
                        total[a] += tmp[a]
            q[RUN_LEFT] -= take
            need -= take
            out += take
        q[LAST_TRUTH] = truth
    return out


@njit(cache=True)
def replay_jump(q, p_y: float, wi, st, sp, key: int, settle: bool, choose, fallback, pool_off, pool_start, pool_end,
                pool_cum) -> None:
    """``ReplaySource._jump``: a run of the sub-activity (length-weighted) from the picker's distance band."""
    h = sp[S_FOCAL] * PICKER_HEIGHT_M / max(p_y, sp[S_MIN_DIST])
    band = 0 if h < BAND_LOW else (1 if h < BAND_HIGH else 2)
    pool = choose[key, band]
    fb = fallback[key, band]
    if fb == 1:
        wi[BAND_FB] += 1
    elif fb == 2:
        wi[CLASS_FB] += 1
    a, b = pool_off[pool], pool_off[pool + 1]
    x = uniform(st, SOURCE) * pool_cum[b - 1]
    k = np.searchsorted(pool_cum[a:b], x, side="right")
    k = a + min(k, b - a - 1)
    start, end = pool_start[k], pool_end[k]
    offset = min(int(sp[S_SETTLE]), (end - start) // 2) if settle else 0
    q[POS], q[END], q[KEY] = start + offset, end, key
    wi[JUMPS] += 1


@njit(cache=True)
def replay_labels(codes, labels, fpt: int, q, p_y: float, wi, st, sp, lib_fl, lib_proba, choose, fallback,
                  pool_off, pool_start, pool_end, pool_cum, proba, total) -> int:
    """``ReplaySource.observe`` for one picker: contiguous library runs per sub-activity segment; frames seen."""
    by_activity = sp[S_BY_ACTIVITY] > 0
    ticks = codes.shape[0]
    out, seen, k = 0, 0, 0
    while k < ticks:
        c = codes[k] if by_activity else (1 if codes[k] == P_CODE else 0)
        k_end = k + 1
        while k_end < ticks and (codes[k_end] if by_activity else (1 if codes[k_end] == P_CODE else 0)) == c:
            k_end += 1
        if c != q[KEY]:
            replay_jump(q, p_y, wi, st, sp, c, False, choose, fallback, pool_off, pool_start, pool_end, pool_cum)
        need = (k_end - k) * fpt
        while need > 0:
            take = min(need, q[END] - q[POS])
            pos = q[POS]
            for f in range(take):
                labels[out + f] = lib_fl[pos + f]
            if proba:
                for f in range(take):
                    if not math.isnan(lib_proba[pos + f, 0]):
                        seen += 1
                        for a in range(N_ACT):
                            total[a] += lib_proba[pos + f, a]
            q[POS] += take
            out += take
            need -= take
            if q[POS] >= q[END]:
                replay_jump(q, p_y, wi, st, sp, c, True, choose, fallback, pool_off, pool_start, pool_end, pool_cum)
        k = k_end
    return seen


# ------------------------------------------------------------------------------------------------ perception
@njit(cache=True)
def perceive(p, q, win, ring_pos: int, labels, i: int, start_t: float, cfg) -> None:
    """``PerceivedPickers.update`` for picker i with the step's labels (collection frame from the world)."""
    n = labels.shape[0]
    fps, dt = cfg[C_FPS], cfg[0]
    n_p, n_np = 0, 0
    for f in range(n):
        v = labels[f]
        if v == 1:
            n_p += 1
        elif v == 0:
            n_np += 1
    if p[i, LAST_COLL] != p[i, LC0]:
        k = int(np.rint((p[i, LAST_COLL] - start_t) / dt)) * int(cfg[C_FPT])
        before = 0
        for f in range(k):
            if labels[f] == 1:
                before += 1
        p[i, PICKED_S] = -before / fps
    p[i, PICKED_S] += n_p / fps
    win[i, ring_pos, 0] = n_np
    win[i, ring_pos, 1] = n_p + n_np
    win[i, ring_pos, 2] = n - n_p - n_np
    if n:
        # BFL at the step's last frame: the latest 5-frame window (history included) with a strict majority
        for t in range(n - 1, -1, -1):
            votes_p, votes_np = 0, 0
            for w in range(t - 4, t + 1):
                v = labels[w] if w >= 0 else q[i, H0 + 4 + w]
                if v == 1:
                    votes_p += 1
                elif v == 0:
                    votes_np += 1
            if votes_p != votes_np:
                q[i, BFL] = 1 if votes_p > votes_np else 0
                break
        for h in range(4):  # the last 4 labels, history first
            src = n - 4 + h
            q[i, H0 + h] = labels[src] if src >= 0 else q[i, H0 + h + n]
    p[i, NP_RUN_S] = p[i, NP_RUN_S] + cfg[C_STEP_S] if q[i, BFL] == 0 else 0.0


@njit(cache=True)
def reset_perception(p, q, win, activity) -> None:
    """``PerceivedPickers.reset`` (picked time warm-started from the tray fill) and the sources' per-picker state."""
    for i in range(p.shape[0]):
        q[i, BFL] = MISSING
        for h in range(4):
            q[i, H0 + h] = MISSING
        p[i, NP_RUN_S] = 0.0
        p[i, PICKED_S] = p[i, FILL]
        q[i, RUN_LEFT], q[i, LAST_TRUTH], q[i, ERR] = -1, 0, 0
        q[i, KEY], q[i, POS], q[i, END] = -1, 0, 0
    win[:] = 0
    activity[:] = 0.0


# ------------------------------------------------------------------------------------------------ observation
@njit(cache=True)
def clip01(v: float) -> np.float32:
    x = np.float32(v)
    return np.float32(0.0) if x < 0 else (np.float32(1.0) if x > 1 else x)


@njit(cache=True)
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


@njit(cache=True)
def observe_step(p, q, win, wi, codes, labels, activity, st, cfg, kind: int, sp, lib_fl, lib_proba, choose,
                 fallback, pool_off, pool_start, pool_end, pool_cum, start_t: float, act_block: bool) -> None:
    """The step's FL labels for every picker from the source, then the perception update."""
    fpt = int(cfg[C_FPT])
    ring_pos = wi[RING_POS]
    total = np.zeros(N_ACT, np.float32)
    tmp = np.zeros(N_ACT, np.float32)
    for i in range(p.shape[0]):
        total[:] = 0.0
        lab = labels[i]
        if kind == ORACLE:
            seen = oracle_labels(codes[i], lab, fpt, act_block, total)
        elif kind == CONFUSION:
            confusion_labels(codes[i], lab, fpt, q[i], sp, st, act_block, total, tmp)
            seen = lab.shape[0]
        else:
            seen = replay_labels(codes[i], lab, fpt, q[i], p[i, PY], wi, st, sp, lib_fl, lib_proba, choose,
                                 fallback, pool_off, pool_start, pool_end, pool_cum, act_block, total)
        if act_block:
            for a in range(N_ACT):
                activity[i, a] = np.float32(total[a] / seen) if seen > 0 else np.float32(0.0)
        perceive(p, q, win, ring_pos, lab, i, start_t, cfg)
    wi[RING_POS] = (ring_pos + 1) % win.shape[1]
    _ = C_TICKS, TIME, RSTATE  # (column names shared with the world kernel)
