"""The oracle dispatcher: reads the simulator's true tray fill — a lower bound on latency, not a competitor."""

from __future__ import annotations

from typing import Any

import numpy as np

from envs.layout import DecodedObservation
from harvestsim.world import PickerState

from .base import Dispatcher, assign_fcfs, free_robots, nearest_robot


def oracle_wants_robot(
    remaining_s: np.ndarray, picking: np.ndarray, travel_s: np.ndarray, lead_s: float, assigned: np.ndarray
) -> np.ndarray:
    """The oracle's rule, per picker (any array shape): no robot assigned yet, and the tray is full, or she is
    picking (or waiting) and it fills within the nearest free robot's travel time plus ``lead_s``."""
    due = (remaining_s <= travel_s + lead_s) & picking
    return (due | (remaining_s <= 0)) & (assigned < 0.5)


class OracleDispatcher(Dispatcher):
    """Privileged: sends the nearest free robot to arrive as the tray fills, from ground-truth fill levels.

    Works only on the env instance it was built with (it reads ``env.world``), so it cannot run under a
    subprocess vector env.
    """

    name = "oracle"

    def act(self, obs: DecodedObservation, memory: dict[str, Any]) -> np.ndarray:
        world = self.env.world
        speed = world.scenario.robots.speed_mps
        step_s = self.env.decision_interval_s
        free = free_robots(obs)
        distances = self.layout.route_distances(obs)
        travel = distances[free].min(axis=0) / speed if free.any() else np.full(self.n_pickers, np.inf)
        remaining = np.array(
            [
                0.0
                if p.state in (PickerState.TRAY_FULL, PickerState.MANUAL_TRANSPORT)
                else p.tray_capacity_s - p.tray_fill_s
                for p in world.pickers
            ]
        )
        picking = np.array([p.state in (PickerState.PICKING, PickerState.TRAY_FULL) for p in world.pickers])
        wanted = oracle_wants_robot(remaining, picking, travel, step_s, obs.picker("assigned"))
        order = [int(i) for i in np.argsort(remaining, kind="stable") if wanted[i]]
        return assign_fcfs(order, obs, self.layout, nearest_robot)
