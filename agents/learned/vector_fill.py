"""``envs.features.FillEstimator`` for a batch of envs at once: the same formulas on (num_envs, n_pickers) arrays.

The per-env estimator loops in Python; at 64+ envs that loop costs more than the native env's step. This one
keeps one row of sums and counts per env and computes the ``FILL_FEATURES`` of all envs in a few numpy calls,
in float64 like the original, so features are bit-identical (tests compare them).
"""

from __future__ import annotations

import numpy as np

from envs.features import DUE_SCALE_S, PRIOR_FILL_S
from envs.layout import PICKER_FEATURES, ROBOT_FEATURES, TIME_SCALE_S, ObservationLayout, route_distance
from harvestsim.world import RobotState


class BatchedObservations:
    """Named views of a (num_envs, layout.size) batch of flat observations, as float64 (like ``decode``)."""

    def __init__(self, layout: ObservationLayout, obs: np.ndarray) -> None:
        n_p, n_r = layout.n_pickers, layout.n_robots
        obs = np.asarray(obs, dtype=np.float64)
        k = n_p * len(PICKER_FEATURES)
        self.pickers = obs[:, :k].reshape(len(obs), n_p, len(PICKER_FEATURES))
        self.robots = obs[:, k : k + n_r * len(ROBOT_FEATURES)].reshape(len(obs), n_r, len(ROBOT_FEATURES))
        self.layout = layout

    def picker(self, name: str) -> np.ndarray:
        return self.pickers[:, :, PICKER_FEATURES.index(name)]

    def robot(self, name: str) -> np.ndarray:
        return self.robots[:, :, ROBOT_FEATURES.index(name)]

    def robot_state(self) -> np.ndarray:
        first = ROBOT_FEATURES.index("state_idle")
        return np.argmax(self.robots[:, :, first : first + len(RobotState)], axis=2)

    def free_robots(self, capacity: int) -> np.ndarray:
        """(num_envs, n_robots): idle or heading home, with room for a tray (``ActionAdapter.free_robots``)."""
        state = self.robot_state()
        room = self.robot("load") * capacity < capacity - 1e-6
        return ((state == RobotState.IDLE) | (state == RobotState.TO_STATION)) & room

    def route_distances(self) -> np.ndarray:
        """(num_envs, n_robots, n_pickers) route metres, as ``ObservationLayout.route_distances`` per env."""
        cfg = self.layout.field.config
        rx, ry = self.robot("x") * cfg.head_lane_length_m, self.robot("y") * cfg.row_length_m
        px, py = self.picker("x") * cfg.head_lane_length_m, self.picker("y") * cfg.row_length_m
        return route_distance(rx[:, :, None], ry[:, :, None], px[:, None, :], py[:, None, :], tol=1e-3)


class BatchedFillEstimator:
    """One ``FillEstimator`` per env, as arrays; ``reset(rows)`` restarts the envs whose episode restarted."""

    def __init__(self, layout: ObservationLayout, n_envs: int, robot_speed_mps: float, capacity_trays: int) -> None:
        self.layout, self.speed, self.capacity = layout, robot_speed_mps, capacity_trays
        shape = (n_envs, layout.n_pickers)
        self.sum, self.count = np.zeros(shape), np.zeros(shape)
        self.prev_picked, self.prev_since = np.zeros(shape), np.zeros(shape)

    def reset(self, rows: np.ndarray | slice = slice(None)) -> None:
        for arr in (self.sum, self.count, self.prev_picked, self.prev_since):
            arr[rows] = 0.0

    def features(self, obs: np.ndarray, rows: np.ndarray | slice = slice(None)) -> np.ndarray:
        """Update the envs ``rows`` with their raw observations ``obs``; return (len, n_pickers * 3) float32."""
        batch = BatchedObservations(self.layout, obs)
        picked = batch.picker("picked") * TIME_SCALE_S
        since = batch.picker("since_collection") * TIME_SCALE_S
        learn = (since < self.prev_since[rows]) & (self.prev_picked[rows] > 60.0)
        total, count = self.sum[rows], self.count[rows]
        total = np.where(learn, total + self.prev_picked[rows], total)
        count = np.where(learn, count + 1, count)
        self.sum[rows], self.count[rows] = total, count
        self.prev_picked[rows], self.prev_since[rows] = picked, since
        estimate = (total + PRIOR_FILL_S) / (count + 1.0)
        remaining = np.maximum(estimate - picked, 0.0)
        free = batch.free_robots(self.capacity)
        distances = np.where(free[:, :, None], batch.route_distances(), np.inf).min(axis=1)
        travel = np.where(free.any(axis=1)[:, None], distances / self.speed, DUE_SCALE_S)
        out = np.stack(
            [estimate / TIME_SCALE_S, remaining / TIME_SCALE_S, 0.5 + (remaining - travel) / (2.0 * DUE_SCALE_S)],
            axis=2,
        )
        return np.clip(out, 0.0, 1.0).astype(np.float32).reshape(len(obs), -1)
