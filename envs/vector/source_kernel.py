"""The batched observation sources in numba, as runs ("pieces") of equal FL labels fed to an accumulator, so the
perception summary costs per run, not per frame: ``oracle`` (FL = truth), ``confusion`` (the Markov error model
drawn per error run: geometric run lengths, same law as ``ConfusionSource``'s per-frame draws) and ``replay``
(``ReplaySource``'s run matching by index arithmetic into the library's arrays)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from harvestsim.bfl import BFL_WINDOW, bfl_labels
from harvestsim.observations import PICKING_CODE
from perception.streams import BAND_EDGES_PX, PICKER_HEIGHT_M

from .rng import geometric, uniform
from .state import BAND_FB, CLASS_FB, END, ERR, JUMPS, KEY, LAST_TRUTH, N_ACC, POS, RUN_LEFT

ORACLE, CONFUSION, REPLAY = 0, 1, 2
# source parameters (sp); log-stay takes 4 slots (truth x error state); spacing 0 = one headland camera
S_E_NP, S_E_P, S_LOG_STAY, S_SETTLE, S_FOCAL, S_MIN_DIST, S_BY_ACTIVITY, S_SPACING = 0, 1, 2, 6, 7, 8, 9, 10
N_SP = 11
SOURCE = 1  # rng stream
N_ACT = 6
P_CODE = int(PICKING_CODE)
BAND_LOW, BAND_HIGH = BAND_EDGES_PX
# accumulator slots (acc): label counts, P labels before the collection frame, frames so far, the collection
# frame, the packed 4-label BFL history, the BFL, the pending run (label, length)
A_P, A_NP, A_BEFORE, A_OUT, A_KCOLL, A_HIST, A_BFL, A_PEND_V, A_PEND_N = range(N_ACC)


def pack_history(labels: list[int]) -> int:
    """The 4 labels before the current frame (oldest first; -1 missing, 0 NP, 1 P) as one base-3 number."""
    return sum((v + 1) * 3**h for h, v in enumerate(labels))


def _bfl_tables() -> tuple[np.ndarray, np.ndarray]:
    """For every packed history, label and run length 1..5: the packed history after the run and the BFL it leaves
    (-1: no window of the run decided, the BFL keeps its value), computed by ``harvestsim.bfl.bfl_labels``, the
    one implementation of the rule (after 5 equal labels the window holds only that label, so 5 lengths suffice)."""
    n_codes = 3 ** (BFL_WINDOW - 1)
    after = np.zeros((n_codes, 3, BFL_WINDOW), np.int64)
    bfl = np.full((n_codes, 3, BFL_WINDOW), -1, np.int64)
    for code in range(n_codes):
        start = [(code // 3**h) % 3 - 1 for h in range(BFL_WINDOW - 1)]
        history = np.array(start, np.int8)
        for v in (-1, 0, 1):
            labels = bfl_labels(np.full(BFL_WINDOW, v, np.int8), BFL_WINDOW, history=history)
            for take in range(1, BFL_WINDOW + 1):
                after[code, v + 1, take - 1] = pack_history([*start, *[v] * take][-(BFL_WINDOW - 1) :])
                bfl[code, v + 1, take - 1] = labels[take - 1]
    return after, bfl


HIST_AFTER, HIST_BFL = _bfl_tables()
MISSING_HISTORY = pack_history([-1] * (BFL_WINDOW - 1))  # 0


@njit(cache=True, _nrt=False, inline="always")
def _flush(acc, labels, keep: bool) -> None:
    """Account for the pending run: counts, P frames before the collection, the BFL by table lookup (min(length,
    5) frames suffice: after 5 equal frames the window is all that label)."""
    v, take = acc[A_PEND_V], acc[A_PEND_N]
    if take <= 0:
        return
    out, k = acc[A_OUT], acc[A_KCOLL]
    if v == 1:
        acc[A_P] += take
        if out < k:
            acc[A_BEFORE] += min(take, k - out)
    elif v == 0:
        acc[A_NP] += take
    if keep:
        for f in range(take):
            labels[out + f] = v
    acc[A_OUT] = out + take
    hist, t = acc[A_HIST], min(take, BFL_WINDOW) - 1
    decided = HIST_BFL[hist, v + 1, t]
    if decided >= 0:
        acc[A_BFL] = decided
    acc[A_HIST] = HIST_AFTER[hist, v + 1, t]
    acc[A_PEND_N] = 0


@njit(cache=True, _nrt=False, inline="always")
def piece(acc, v: int, take: int, labels, keep: bool) -> None:
    """``take`` more frames of label ``v`` (merged with the pending run when equal)."""
    if take <= 0:
        return
    if acc[A_PEND_N] > 0 and acc[A_PEND_V] != v:
        _flush(acc, labels, keep)
    acc[A_PEND_V] = v
    acc[A_PEND_N] += take


@njit(cache=True, _nrt=False, inline="always")
def _add_implied(total, v: int, n: int) -> None:
    """``fl_probabilities`` of ``n`` frames of label ``v`` added to ``total`` (frame by frame, in float32)."""
    for _ in range(n):
        if v == 1:
            total[P_CODE] += np.float32(1.0)
        elif v == 0:
            for a in range(N_ACT):
                if a != P_CODE:
                    total[a] += np.float32(0.2)


@njit(cache=True, _nrt=False, inline="always")
def oracle_pieces(codes, fpt: int, acc, labels, keep: bool, proba: bool, total) -> int:
    """FL = truth; returns the frames with a detection (all). Proba: the true sub-activity, one-hot."""
    for k in range(codes.shape[0]):
        c = codes[k]
        piece(acc, 1 if c == P_CODE else 0, fpt, labels, keep)
        if proba:
            for _ in range(fpt):
                total[c] += np.float32(1.0)
    return codes.shape[0] * fpt


@njit(cache=True, _nrt=False, inline="always")
def confusion_pieces(codes, fpt: int, q, sp, st, acc, labels, keep: bool, proba: bool, total) -> int:
    """The Markov error model per error run: a state keeps for a geometric number of frames (its per-frame stay
    probability is persistence + (1 - persistence) x P(redraw gives it)); a new class redraws from the marginal.
    Ticks of equal truth are taken as one segment (usually the whole step): the same draws as tick by tick."""
    ticks = codes.shape[0]
    run_left, err, last_truth = q[RUN_LEFT], q[ERR], q[LAST_TRUTH]  # locals: the stores into acc cannot alias them
    k = 0
    while k < ticks:
        truth = 1 if codes[k] == P_CODE else 0
        k_end = k + 1
        while k_end < ticks and (1 if codes[k_end] == P_CODE else 0) == truth:
            k_end += 1
        if truth != last_truth:
            run_left = -1  # a new class starts its errors from the marginal rate
        need = (k_end - k) * fpt
        while need > 0:
            if run_left == -1:
                e = sp[S_E_P] if truth else sp[S_E_NP]
                err = 1 if uniform(st, SOURCE) < e else 0
                run_left = geometric(st, SOURCE, sp[S_LOG_STAY + 2 * truth + err])
            elif run_left == 0:
                err = 1 - err  # a run ends when the state changes
                run_left = geometric(st, SOURCE, sp[S_LOG_STAY + 2 * truth + err])
            take = min(need, run_left)
            v = truth ^ err
            piece(acc, v, take, labels, keep)
            if proba:
                _add_implied(total, v, take)
            run_left -= take
            need -= take
        last_truth = truth
        k = k_end
    q[RUN_LEFT], q[ERR], q[LAST_TRUTH] = run_left, err, last_truth
    return ticks * fpt


@njit(cache=True, _nrt=False)
def replay_jump(q, p_y: float, wi, st, sp, key: int, settle: bool, choose, fallback, pool_off, pool_start, pool_end,
                pool_cum) -> None:
    """``ReplaySource._jump``: a run of the sub-activity (length-weighted) from the picker's distance band."""
    y = p_y % sp[S_SPACING] if sp[S_SPACING] > 0 else p_y  # metres from the camera that sees her
    h = sp[S_FOCAL] * PICKER_HEIGHT_M / max(y, sp[S_MIN_DIST])
    band = 0 if h < BAND_LOW else (1 if h < BAND_HIGH else 2)
    pool = choose[key, band]
    fb = fallback[key, band]
    if fb == 1:
        wi[BAND_FB] += 1
    elif fb == 2:
        wi[CLASS_FB] += 1
    a, b = pool_off[pool], pool_off[pool + 1]
    x = uniform(st, SOURCE) * pool_cum[b - 1]
    lo, hi = a, b  # bisect_right over the pool's cumulative lengths
    while lo < hi:
        mid = (lo + hi) // 2
        if pool_cum[mid] <= x:
            lo = mid + 1
        else:
            hi = mid
    k = min(lo, b - 1)
    start, end = pool_start[k], pool_end[k]
    offset = min(int(sp[S_SETTLE]), (end - start) // 2) if settle else 0
    q[POS], q[END], q[KEY] = start + offset, end, key
    wi[JUMPS] += 1


@njit(cache=True, _nrt=False, inline="always")
def replay_pieces(codes, fpt: int, q, p_y: float, wi, st, sp, lib_fl, lib_next, lib_proba, choose, fallback, pool_off,
                  pool_start, pool_end, pool_cum, acc, labels, keep: bool, proba: bool, total) -> int:
    """``ReplaySource.observe`` for one picker: contiguous library runs per sub-activity segment; frames seen."""
    by_activity = sp[S_BY_ACTIVITY] > 0
    ticks = codes.shape[0]
    seen, k = 0, 0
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
            pos, stop = q[POS], q[POS] + take
            while pos < stop:  # one piece per run of equal labels (piece merges equal labels anyway)
                nxt = min(lib_next[pos], stop)
                piece(acc, lib_fl[pos], nxt - pos, labels, keep)
                pos = nxt
            pos = q[POS]
            if proba:
                for f in range(take):
                    if not math.isnan(lib_proba[pos + f, 0]):
                        seen += 1
                        for a in range(N_ACT):
                            total[a] += lib_proba[pos + f, a]
            q[POS] += take
            need -= take
            if q[POS] >= q[END]:
                replay_jump(q, p_y, wi, st, sp, c, True, choose, fallback, pool_off, pool_start, pool_end, pool_cum)
        k = k_end
    return seen
