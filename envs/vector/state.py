"""Struct-of-arrays state of N harvest worlds (pickers, robots, trays, perception summaries) and the scenario
constants the kernels read, with the column index of every field.

Columns mirror ``harvestsim.world.entities.Picker`` / ``Robot`` and ``envs.perceived.PerceivedPickers``; the
kernels (``envs.vector.world_kernel``, ``envs.vector.perceive_kernel``) are line-by-line ports of
``World.step`` and ``TrayDispatchEnv.step``, which stay the readable reference.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from harvestsim.world import ScenarioConfig

# picker float columns (pf)
PX, PY, TIMER, DUR, FILL, CAP, NEXT_WALK, NEXT_BREAK, FULL_SINCE, UNSERVED, LAST_COLL, RET_X, RET_Y, PICKING_S, \
    PICKED_S, NP_RUN_S, LC0 = range(17)
N_PF = 17
# picker int columns (pi): world, then perception (BFL and its 4-label history, packed: source_kernel.pack_history),
# then the observation source
STATE, DIRECTION, ASSIGNED, TRAYS, HAS_RET, BFL, HIST, ERR, RUN_LEFT, LAST_TRUTH, POS, END, KEY = range(13)
N_PI = 13
N_ACC = 9  # slots of the per-picker run accumulator (source_kernel.A_*)
# robot float columns (rf) and int columns (ri)
RX, RY, RTIMER, WAITED, DIST, BUSY, GOAL_X, GOAL_Y = range(8)
N_RF = 8
RSTATE, TARGET, LOAD, EARLY = range(4)
N_RI = 4
# per-world int counters (wi); TIME is the one float per world (wf)
ROBOT_TRAYS, MANUAL_TRAYS, DISPATCHES, FALSE_DISPATCHES, EARLY_ARRIVALS, INVALID, CONFLICTS, N_LAT, JUMPS, \
    BAND_FB, CLASS_FB, RING_POS = range(12)
N_WI = 12
TIME = 0
N_WF = 1
# scenario scalars (cfg)
(C_DT, C_ROW_LEN, C_LANE, C_MAX_ROUTE, C_TURN, C_WALK_RATE, C_WALK_DIST, C_BREAK_RATE, C_BREAK_DUR, C_MANUAL_WAIT,
 C_STATION_TIME, C_EXCHANGE, C_START_SPREAD, C_START_POS_SPREAD, C_START_ANYWHERE, C_FILL_SCALE, C_SPEED, C_CAP,
 C_UNLOAD, C_MAX_WAIT, C_N_ROWS, C_FPS, C_FPT, C_TICKS, C_STEP_S, C_EPISODE_S, C_DIST_W, C_WINDOW) = range(28)
N_CFG = 28
# picker class columns (pcls)
K_MEAN, K_STD, K_PICK_SPEED, K_WALK_SPEED, K_ROW_X, K_ROW = range(6)
N_K = 6


def scenario_arrays(scenario: ScenarioConfig, ticks_per_step: int, step_s: float, episode_s: float,
                    distance_weight: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(cfg scalars, per-picker class table, station x positions) for the kernels."""
    f, pc, rc = scenario.field, scenario.pickers, scenario.robots
    cfg = np.zeros(N_CFG)
    cfg[C_DT] = scenario.tick_s
    cfg[C_ROW_LEN] = f.row_length_m
    cfg[C_LANE] = f.head_lane_length_m
    cfg[C_MAX_ROUTE] = 2 * f.row_length_m + f.head_lane_length_m
    cfg[C_TURN], cfg[C_WALK_RATE], cfg[C_WALK_DIST] = pc.turn_duration_s, pc.walk_rate_per_h, pc.walk_distance_m
    cfg[C_BREAK_RATE], cfg[C_BREAK_DUR], cfg[C_MANUAL_WAIT] = pc.break_rate_per_h, pc.break_duration_s, pc.manual_wait_s
    cfg[C_STATION_TIME], cfg[C_EXCHANGE] = pc.station_time, pc.exchange_time_s
    cfg[C_START_SPREAD], cfg[C_START_POS_SPREAD] = pc.start_spread, pc.start_position_spread
    cfg[C_START_ANYWHERE], cfg[C_FILL_SCALE] = float(pc.start_anywhere), pc.fill_time_scale
    cfg[C_SPEED], cfg[C_CAP], cfg[C_UNLOAD], cfg[C_MAX_WAIT] = (rc.speed_mps, rc.capacity_trays, rc.unload_time_s,
                                                                rc.max_wait_at_picker_s)
    cfg[C_N_ROWS], cfg[C_FPS], cfg[C_FPT] = f.n_rows, scenario.fps, scenario.frames_per_tick
    cfg[C_TICKS], cfg[C_STEP_S], cfg[C_EPISODE_S], cfg[C_DIST_W] = ticks_per_step, step_s, episode_s, distance_weight
    cfg[C_WINDOW] = max(1, math.ceil(30.0 / step_s - 1e-9))  # PerceivedPickers' 30 s window, in steps
    pcls = np.zeros((pc.n_pickers, N_K))
    for i in range(pc.n_pickers):
        k = pc.picker_class(i)
        row = i % f.n_rows
        pcls[i] = (k.fill_time_mean_s, k.fill_time_std_s, k.picking_speed_mps, k.walking_speed_mps, f.row_x(row), row)
    stations = np.asarray(f.station_positions_m, dtype=np.float64)
    return cfg, pcls, stations


@dataclass
class VectorState:
    """All mutable arrays of N worlds; ``lat`` (latencies, for the percentiles) grows when a world nears its end."""

    pf: np.ndarray  # (N, P, N_PF) float64
    pi: np.ndarray  # (N, P, N_PI) int64
    rf: np.ndarray  # (N, R, N_RF) float64
    ri: np.ndarray  # (N, R, N_RI) int64
    wf: np.ndarray  # (N, N_WF) float64
    wi: np.ndarray  # (N, N_WI) int64
    win: np.ndarray  # (N, P, window, 3) int32: per step NP, valid, missing frame counts (30 s window)
    lat: np.ndarray  # (N, capacity) float64 latencies of the episode so far (wi[:, N_LAT] of them)
    rng: np.ndarray  # (N, 2) uint64: world stream, observation-source stream
    labels: np.ndarray  # (N, P, frames per step) int8 scratch: the step's FL labels
    codes: np.ndarray  # (N, P, ticks per step) int8 scratch: the step's true sub-activity codes
    activity: np.ndarray  # (N, P, 6) float32: perceived sub-activity distribution of the last step
    want: np.ndarray  # (N, R) int64 scratch: the picker each robot's order names
    scratch: np.ndarray  # (N, 2, 6) float32 scratch: probability sums
    acc: np.ndarray  # (N, N_ACC) int64 scratch: one picker's run accumulator (source_kernel.A_*)

    @classmethod
    def allocate(cls, n: int, n_pickers: int, n_robots: int, cfg: np.ndarray) -> VectorState:
        ticks, fpt, window = int(cfg[C_TICKS]), int(cfg[C_FPT]), int(cfg[C_WINDOW])
        return cls(
            pf=np.zeros((n, n_pickers, N_PF)), pi=np.zeros((n, n_pickers, N_PI), np.int64),
            rf=np.zeros((n, n_robots, N_RF)), ri=np.zeros((n, n_robots, N_RI), np.int64),
            wf=np.zeros((n, N_WF)), wi=np.zeros((n, N_WI), np.int64),
            win=np.zeros((n, n_pickers, window, 3), np.int32),
            lat=np.zeros((n, max(8, 4 * n_pickers))), rng=np.zeros((n, 2), np.uint64),
            labels=np.zeros((n, n_pickers, ticks * fpt), np.int8), codes=np.zeros((n, n_pickers, ticks), np.int8),
            activity=np.zeros((n, n_pickers, 6), np.float32), want=np.zeros((n, n_robots), np.int64),
            scratch=np.zeros((n, 2, 6), np.float32), acc=np.zeros((n, N_ACC), np.int64),
        )

    def ensure_latency_room(self, per_step: int) -> None:
        """Grow ``lat`` so that every world can log ``per_step`` more latencies this step."""
        need = int(self.wi[:, N_LAT].max()) + per_step
        if need > self.lat.shape[1]:
            grown = np.zeros((self.lat.shape[0], max(need, 2 * self.lat.shape[1])))
            grown[:, : self.lat.shape[1]] = self.lat
            self.lat = grown

    def nbytes(self) -> int:
        return sum(getattr(self, f).nbytes for f in self.__dataclass_fields__)
