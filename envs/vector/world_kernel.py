"""One world's tick, dispatch and reset in numba: a port of ``harvestsim.world.simulation.World`` on the arrays
of ``envs.vector.state`` (same order of operations and tolerances, so a deterministic scenario gives identical
floats). Functions take one world's slices: p/q = picker floats/ints, r/s = robot floats/ints."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from harvestsim.world.entities import LOADING_CODE, STATE_ACTIVITY_CODE, PickerState, RobotState

from .rng import exponential, normal, uniform
from .state import (
    ASSIGNED,
    BUSY,
    C_BREAK_DUR,
    C_BREAK_RATE,
    C_CAP,
    C_DT,
    C_EXCHANGE,
    C_FILL_SCALE,
    C_MANUAL_WAIT,
    C_MAX_WAIT,
    C_N_ROWS,
    C_ROW_LEN,
    C_SPEED,
    C_START_ANYWHERE,
    C_START_POS_SPREAD,
    C_START_SPREAD,
    C_STATION_TIME,
    C_TURN,
    C_UNLOAD,
    C_WALK_DIST,
    C_WALK_RATE,
    CAP,
    DIRECTION,
    DISPATCHES,
    DIST,
    DUR,
    EARLY,
    EARLY_ARRIVALS,
    FALSE_DISPATCHES,
    FILL,
    FULL_SINCE,
    GOAL_X,
    GOAL_Y,
    HAS_RET,
    K_MEAN,
    K_PICK_SPEED,
    K_ROW_X,
    K_STD,
    K_WALK_SPEED,
    LAST_COLL,
    LOAD,
    MANUAL_TRAYS,
    N_LAT,
    NEXT_BREAK,
    NEXT_WALK,
    PICKING_S,
    PX,
    PY,
    RET_X,
    RET_Y,
    ROBOT_TRAYS,
    RSTATE,
    RTIMER,
    RX,
    RY,
    STATE,
    TARGET,
    TIME,
    TIMER,
    TRAYS,
    UNSERVED,
    WAITED,
)

EPS = 1e-6  # simulation tolerance
GEO_EPS = 1e-9  # field-geometry tolerance
PICKING, TRAY_FULL, EXCHANGE, WALKING, TURNING, BREAK, MANUAL_TRANSPORT, MANUAL_RETURN = (int(s) for s in PickerState)
IDLE, TO_PICKER, R_EXCHANGE, TO_STATION, UNLOADING = (int(s) for s in RobotState)
ACTIVITY_OF_STATE = np.array(STATE_ACTIVITY_CODE, dtype=np.int8)
LOADING = int(LOADING_CODE)
WORLD, SOURCE = 0, 1  # rng streams


# ------------------------------------------------------------------------------------------------ geometry
@njit(cache=True, _nrt=False, inline="always")
def distance(ax: float, ay: float, bx: float, by: float) -> float:
    if abs(ax - bx) < GEO_EPS:
        return abs(ay - by)
    return ay + abs(ax - bx) + by


@njit(cache=True, _nrt=False)
def advance(x: float, y: float, tx: float, ty: float, step_m: float):
    """``FieldMap.advance``: (new x, new y, metres moved) towards (tx, ty) along the route."""
    left = step_m
    if abs(x - tx) < GEO_EPS:
        d = ty - y
        move = min(abs(d), left)
        return tx, y + (move if d > 0 else -move), move
    moved = 0.0
    if y > 0.0:
        move = min(y, left)
        y -= move
        left -= move
        moved += move
        if y > GEO_EPS:
            return x, y, moved
        y = 0.0
    dx = tx - x
    move = min(abs(dx), left)
    x += move if dx > 0 else -move
    left -= move
    moved += move
    if abs(x - tx) > GEO_EPS:
        return x, 0.0, moved
    move = min(ty, left)
    return tx, move, moved + move


@njit(cache=True, _nrt=False)
def nearest_station(x: float, y: float, stations: np.ndarray) -> float:
    best, best_d = stations[0], distance(x, y, stations[0], 0.0)
    for k in range(1, stations.shape[0]):
        d = distance(x, y, stations[k], 0.0)
        if d < best_d:
            best, best_d = stations[k], d
    return best


@njit(cache=True, _nrt=False)
def at_station(x: float, y: float, stations: np.ndarray) -> bool:
    if y > EPS:
        return False
    for k in range(stations.shape[0]):  # noqa: SIM110 (a plain loop for numba)
        if abs(x - stations[k]) <= EPS:
            return True
    return False


# ------------------------------------------------------------------------------------------------ draws
@njit(cache=True, _nrt=False)
def draw_fill_time(i: int, pcls: np.ndarray, cfg: np.ndarray, st: np.ndarray) -> float:
    mean, std = pcls[i, K_MEAN], pcls[i, K_STD]
    draw = normal(st, WORLD, mean, std) if std else mean
    return min(max(draw, 0.3 * mean), 3.0 * mean) * cfg[C_FILL_SCALE]


@njit(cache=True, _nrt=False)
def draw_interval(rate_per_h: float, st: np.ndarray) -> float:
    return exponential(st, WORLD, 3600.0 / rate_per_h) if rate_per_h > 0 else math.inf


@njit(cache=True, _nrt=False, inline="always")
def activity_code(q: np.ndarray, p: np.ndarray, i: int) -> int:
    if q[i, STATE] == EXCHANGE and p[i, TIMER] <= p[i, DUR] / 2:
        return LOADING
    return ACTIVITY_OF_STATE[q[i, STATE]]


# ------------------------------------------------------------------------------------------------ reset
@njit(cache=True, _nrt=False)
def reset_world(p, q, r, s, wf, wi, lat, st, cfg, pcls, stations) -> None:
    """``World.__init__``: mid-shift pickers (positions and tray fill from the world stream), robots at stations."""
    wf[TIME] = 0.0
    wi[:] = 0
    n_rows = int(cfg[C_N_ROWS])
    row_len = cfg[C_ROW_LEN]
    half = row_len / 2
    for i in range(p.shape[0]):
        p[i, :] = 0.0
        q[i, :] = 0
        start = uniform(st, WORLD) * (cfg[C_START_POS_SPREAD] * half) + (half if i >= n_rows else 0.0)
        direction = 1
        if cfg[C_START_ANYWHERE] > 0:
            start = uniform(st, WORLD) * row_len
            direction = 1 if uniform(st, WORLD) < 0.5 else -1
        p[i, PX] = pcls[i, K_ROW_X]
        p[i, PY] = min(max(start, 0.0), row_len)
        q[i, DIRECTION] = direction
        q[i, STATE] = PICKING
        q[i, ASSIGNED] = -1
        p[i, CAP] = draw_fill_time(i, pcls, cfg, st)
        spread = cfg[C_START_SPREAD]
        p[i, FILL] = uniform(st, WORLD) * spread * p[i, CAP] if spread else 0.0
        p[i, LAST_COLL] = -p[i, FILL]
        p[i, FULL_SINCE] = -1.0
        p[i, NEXT_WALK] = draw_interval(cfg[C_WALK_RATE], st)
        p[i, NEXT_BREAK] = draw_interval(cfg[C_BREAK_RATE], st)
    for j in range(r.shape[0]):
        r[j, :] = 0.0
        s[j, :] = 0
        r[j, RX] = stations[j % stations.shape[0]]
        s[j, RSTATE] = IDLE
        s[j, TARGET] = -1


# ------------------------------------------------------------------------------------------------ dispatch
@njit(cache=True, _nrt=False, inline="always")
def can_dispatch(p, q, r, s, cfg, j: int, i: int) -> bool:
    st = s[j, RSTATE]
    if s[j, LOAD] >= cfg[C_CAP] or st not in (IDLE, TO_PICKER, TO_STATION):
        return False
    ps = q[i, STATE]
    if ps in (EXCHANGE, MANUAL_RETURN):
        return False
    return q[i, ASSIGNED] == -1 or q[i, ASSIGNED] == j


@njit(cache=True, _nrt=False)
def go_home(r, s, j: int, stations) -> None:
    if at_station(r[j, RX], r[j, RY], stations):
        s[j, RSTATE] = IDLE
    else:
        s[j, RSTATE] = TO_STATION
        r[j, GOAL_X] = nearest_station(r[j, RX], r[j, RY], stations)
        r[j, GOAL_Y] = 0.0


@njit(cache=True, _nrt=False)
def abandon(q, r, s, wi, j: int, stations) -> None:
    i = s[j, TARGET]
    if q[i, ASSIGNED] == j:
        q[i, ASSIGNED] = -1
    wi[FALSE_DISPATCHES] += 1
    s[j, TARGET] = -1
    go_home(r, s, j, stations)


@njit(cache=True, _nrt=False)
def dispatch(p, q, r, s, wi, cfg, stations, j: int, i: int) -> None:
    if not can_dispatch(p, q, r, s, cfg, j, i):
        return
    if s[j, RSTATE] == TO_PICKER and s[j, TARGET] == i:
        return
    if s[j, RSTATE] == TO_PICKER:
        abandon(q, r, s, wi, j, stations)
    s[j, RSTATE] = TO_PICKER
    s[j, TARGET] = i
    r[j, WAITED] = 0.0
    s[j, EARLY] = 0
    q[i, ASSIGNED] = j
    wi[DISPATCHES] += 1


@njit(cache=True, _nrt=False, inline="always")
def apply_action(p, q, r, s, wi, cfg, stations, action, want, invalid_idx: int, conflict_idx: int) -> None:
    """``TrayDispatchEnv._apply``: checks against the state before any order, conflicts to the nearest robot
    (``want``: scratch, one slot per robot)."""
    n_r, n_p = r.shape[0], p.shape[0]
    for j in range(n_r):
        want[j] = -1
        a = action[j]
        if a == 0:
            continue
        if a < 1 or a > n_p or not can_dispatch(p, q, r, s, cfg, j, a - 1):
            wi[invalid_idx] += 1
            continue
        want[j] = a - 1
    for j in range(n_r):
        i = want[j]
        if i < 0:
            continue
        first = True
        for k in range(j):
            if want[k] == i:
                first = False
        if not first:
            continue
        best, n_want = j, 0
        bk = (0 if j == q[i, ASSIGNED] else 1, distance(r[j, RX], r[j, RY], p[i, PX], p[i, PY]))
        for k in range(j, n_r):
            if want[k] != i:
                continue
            n_want += 1
            key = (0 if k == q[i, ASSIGNED] else 1, distance(r[k, RX], r[k, RY], p[i, PX], p[i, PY]))
            if key[0] < bk[0] or (key[0] == bk[0] and key[1] < bk[1]):
                best, bk = k, key
        wi[conflict_idx] += n_want - 1
        dispatch(p, q, r, s, wi, cfg, stations, best, i)


# ------------------------------------------------------------------------------------------------ tick
@njit(cache=True, _nrt=False)
def new_tray(p, i: int, t: float, pcls, cfg, st) -> None:
    p[i, FILL] = 0.0
    p[i, CAP] = draw_fill_time(i, pcls, cfg, st)
    p[i, LAST_COLL] = t


@njit(cache=True, _nrt=False, inline="always")
def start_timed(p, q, i: int, state: int, duration: float) -> None:
    q[i, STATE] = state
    p[i, TIMER] = duration
    p[i, DUR] = duration


@njit(cache=True, _nrt=False, inline="always")
def step_picker(p, q, wi, lat, st, cfg, pcls, stations, i: int, t: float, dt: float) -> None:
    """``World._step_picker``: the PICKING branch here (most ticks), the other states in ``step_picker_other``."""
    if q[i, STATE] != PICKING:
        step_picker_other(p, q, wi, lat, st, cfg, pcls, stations, i, t, dt)
        return
    row_len = cfg[C_ROW_LEN]
    p[i, PICKING_S] += dt
    p[i, FILL] += dt
    p[i, NEXT_WALK] -= dt
    p[i, NEXT_BREAK] -= dt
    y = p[i, PY] + q[i, DIRECTION] * (pcls[i, K_PICK_SPEED] * dt)
    p[i, PY] = 0.0 if y < 0.0 else min(y, row_len)
    if p[i, FILL] >= p[i, CAP] - EPS:
        q[i, STATE] = TRAY_FULL
        p[i, FULL_SINCE] = t
        p[i, UNSERVED] = 0.0
        q[i, TRAYS] += 1
    elif (q[i, DIRECTION] > 0 and p[i, PY] >= row_len - EPS) or (q[i, DIRECTION] < 0 and p[i, PY] <= EPS):
        q[i, DIRECTION] = -q[i, DIRECTION]
        start_timed(p, q, i, TURNING, cfg[C_TURN])
    elif p[i, NEXT_WALK] <= 0:
        p[i, NEXT_WALK] = draw_interval(cfg[C_WALK_RATE], st)
        start_timed(p, q, i, WALKING, cfg[C_WALK_DIST] / pcls[i, K_WALK_SPEED])
    elif p[i, NEXT_BREAK] <= 0:
        p[i, NEXT_BREAK] = draw_interval(cfg[C_BREAK_RATE], st)
        jitter = 0.5 + uniform(st, WORLD)
        start_timed(p, q, i, BREAK, cfg[C_BREAK_DUR] * jitter)


@njit(cache=True, _nrt=False, inline="always")
def step_picker_other(p, q, wi, lat, st, cfg, pcls, stations, i: int, t: float, dt: float) -> None:
    state = q[i, STATE]
    row_len = cfg[C_ROW_LEN]
    if state == TRAY_FULL:
        if q[i, ASSIGNED] < 0:
            p[i, UNSERVED] += dt
            if p[i, UNSERVED] >= cfg[C_MANUAL_WAIT] - EPS:
                p[i, RET_X], p[i, RET_Y], q[i, HAS_RET] = p[i, PX], p[i, PY], 1
                q[i, STATE] = MANUAL_TRANSPORT
    elif state == WALKING:
        y = p[i, PY] + q[i, DIRECTION] * (pcls[i, K_WALK_SPEED] * dt)
        p[i, PY] = 0.0 if y < 0.0 else min(y, row_len)
        p[i, TIMER] -= dt
        if p[i, TIMER] <= EPS:
            q[i, STATE] = PICKING
    elif state in (TURNING, BREAK):
        p[i, TIMER] -= dt
        if p[i, TIMER] <= EPS:
            q[i, STATE] = PICKING
    elif state == EXCHANGE:
        p[i, TIMER] -= dt
        if q[i, ASSIGNED] < 0 and p[i, TIMER] <= EPS:
            new_tray(p, i, t, pcls, cfg, st)
            q[i, STATE] = MANUAL_RETURN
    elif state == MANUAL_TRANSPORT:
        sx = nearest_station(p[i, PX], p[i, PY], stations)
        p[i, PX], p[i, PY], _ = advance(p[i, PX], p[i, PY], sx, 0.0, pcls[i, K_WALK_SPEED] * dt)
        if distance(p[i, PX], p[i, PY], sx, 0.0) <= EPS:
            wi[MANUAL_TRAYS] += 1
            start_timed(p, q, i, EXCHANGE, cfg[C_STATION_TIME])
            if p[i, TIMER] <= 0:
                new_tray(p, i, t, pcls, cfg, st)
                q[i, STATE] = MANUAL_RETURN
    elif state == MANUAL_RETURN:
        gx, gy = (p[i, RET_X], p[i, RET_Y]) if q[i, HAS_RET] else (p[i, PX], p[i, PY])
        p[i, PX], p[i, PY], _ = advance(p[i, PX], p[i, PY], gx, gy, pcls[i, K_WALK_SPEED] * dt)
        if distance(p[i, PX], p[i, PY], gx, gy) <= EPS:
            if p[i, FULL_SINCE] >= 0:
                lat[wi[N_LAT]] = t - p[i, FULL_SINCE]
                wi[N_LAT] += 1
                p[i, FULL_SINCE] = -1.0
            q[i, STATE] = PICKING


@njit(cache=True, _nrt=False)
def finish_exchange(p, q, r, s, st, cfg, pcls, stations, j: int, t: float) -> None:
    i = s[j, TARGET]
    new_tray(p, i, t, pcls, cfg, st)
    q[i, ASSIGNED] = -1
    q[i, STATE] = MANUAL_RETURN if r[j, WAITED] < 0 else PICKING
    s[j, LOAD] += 1
    s[j, TARGET] = -1
    r[j, WAITED] = 0.0
    go_home(r, s, j, stations)


@njit(cache=True, _nrt=False, inline="always")
def step_robot(p, q, r, s, wi, lat, st, cfg, pcls, stations, j: int, t: float, dt: float) -> None:
    """``World._step_robot`` (``tick`` skips idle robots: nothing happens to them)."""
    state = s[j, RSTATE]
    if state != IDLE:
        r[j, BUSY] += dt
    if state == TO_PICKER:
        i = s[j, TARGET]
        if distance(r[j, RX], r[j, RY], p[i, PX], p[i, PY]) > EPS:
            r[j, RX], r[j, RY], moved = advance(r[j, RX], r[j, RY], p[i, PX], p[i, PY], cfg[C_SPEED] * dt)
            r[j, DIST] += moved
        if distance(r[j, RX], r[j, RY], p[i, PX], p[i, PY]) > EPS:
            return
        ps = q[i, STATE]
        if ps in (TRAY_FULL, MANUAL_TRANSPORT):
            lat[wi[N_LAT]] = t - p[i, FULL_SINCE]
            wi[N_LAT] += 1
            p[i, FULL_SINCE] = -1.0
            wi[ROBOT_TRAYS] += 1
            start_timed(p, q, i, EXCHANGE, cfg[C_EXCHANGE])
            s[j, RSTATE] = R_EXCHANGE
            r[j, RTIMER] = cfg[C_EXCHANGE]
            r[j, WAITED] = -1.0 if ps == MANUAL_TRANSPORT else 0.0
            if r[j, RTIMER] <= 0:
                finish_exchange(p, q, r, s, st, cfg, pcls, stations, j, t)
        else:
            if not s[j, EARLY]:
                s[j, EARLY] = 1
                wi[EARLY_ARRIVALS] += 1
            r[j, WAITED] += dt
            if r[j, WAITED] > cfg[C_MAX_WAIT] + EPS:
                abandon(q, r, s, wi, j, stations)
    elif state == R_EXCHANGE:
        r[j, RTIMER] -= dt
        if r[j, RTIMER] <= EPS:
            finish_exchange(p, q, r, s, st, cfg, pcls, stations, j, t)
    elif state == TO_STATION:
        gx, gy = r[j, GOAL_X], r[j, GOAL_Y]
        r[j, RX], r[j, RY], moved = advance(r[j, RX], r[j, RY], gx, gy, cfg[C_SPEED] * dt)
        r[j, DIST] += moved
        if distance(r[j, RX], r[j, RY], gx, gy) <= EPS:
            if s[j, LOAD] > 0:
                s[j, RSTATE] = UNLOADING
                r[j, RTIMER] = cfg[C_UNLOAD]
            else:
                s[j, RSTATE] = IDLE
    elif state == UNLOADING:
        r[j, RTIMER] -= dt
        if r[j, RTIMER] <= EPS:
            s[j, LOAD] = 0
            s[j, RSTATE] = IDLE


@njit(cache=True, _nrt=False, inline="always")
def tick(p, q, r, s, wf, wi, lat, st, cfg, pcls, stations) -> int:
    """``World.step``: pickers then robots; returns how many pickers wait for their tray's removal."""
    dt = cfg[C_DT]
    wf[TIME] += dt
    t = wf[TIME]
    for i in range(p.shape[0]):
        step_picker(p, q, wi, lat, st, cfg, pcls, stations, i, t, dt)
    for j in range(r.shape[0]):
        if s[j, RSTATE] != IDLE:
            step_robot(p, q, r, s, wi, lat, st, cfg, pcls, stations, j, t, dt)
    waiting = 0
    for i in range(p.shape[0]):
        if q[i, STATE] == TRAY_FULL or q[i, STATE] == MANUAL_TRANSPORT:
            waiting += 1
    return waiting
