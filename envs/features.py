"""Optional fill-time features for learned policies, computed from the observation stream only.

:class:`FillEstimator` learns each picker's perceived picking seconds per tray online — from the ``picked``
feature at every collection, shrunk towards a literature prior, as ``agents.predictive`` does — and turns it
into three extra per-picker features (all in [0, 1]):

- ``fill_estimate``: estimated perceived picking seconds per tray / TIME_SCALE_S
- ``remaining``: estimated picking seconds left in the current tray / TIME_SCALE_S
- ``due``: 0.5 + (remaining − travel time of the nearest free robot) / (2 · DUE_SCALE_S), clipped: below 0.5
  a robot sent now arrives after the tray fills.

:class:`FillFeaturesWrapper` appends them to the env observation (after the layout's own block). Trained
agents keep one estimator per env and reset it at episode starts, so they see exactly what training saw.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from harvestsim.world import RobotState

from .layout import TIME_SCALE_S, ObservationLayout

FILL_FEATURES = ("fill_estimate", "remaining", "due")
PRIOR_FILL_S = 692.1  # UC Davis medium picker (the predictive dispatcher's prior)
DUE_SCALE_S = 300.0


class FillEstimator:
    """Per-picker online estimate of perceived picking time per tray, and the features derived from it."""

    def __init__(self, layout: ObservationLayout, robot_speed_mps: float, capacity_trays: int) -> None:
        self.layout = layout
        self.speed = robot_speed_mps
        self.capacity = capacity_trays
        self.reset()

    def reset(self) -> None:
        n = self.layout.n_pickers
        self.sum = np.zeros(n)
        self.count = np.zeros(n)
        self.prev_picked = np.zeros(n)
        self.prev_since = np.zeros(n)

    def features(self, obs: np.ndarray) -> np.ndarray:
        """Update with one raw observation; return the ``FILL_FEATURES`` block, (n_pickers * 3,) float32."""
        decoded = self.layout.decode(obs[: self.layout.size])
        picked = decoded.picker("picked") * TIME_SCALE_S
        since = decoded.picker("since_collection") * TIME_SCALE_S
        learn = (since < self.prev_since) & (self.prev_picked > 60.0)  # a collection restarted the clock
        self.sum[learn] += self.prev_picked[learn]
        self.count[learn] += 1
        self.prev_picked, self.prev_since = picked, since
        estimate = (self.sum + PRIOR_FILL_S) / (self.count + 1.0)
        remaining = np.maximum(estimate - picked, 0.0)
        state = decoded.robot_state
        free = ((state == RobotState.IDLE) | (state == RobotState.TO_STATION)) & (
            decoded.robot("load") * self.capacity < self.capacity - 1e-6
        )
        if free.any():
            travel = self.layout.route_distances(decoded)[free].min(axis=0) / self.speed
        else:
            travel = np.full(self.layout.n_pickers, DUE_SCALE_S)
        out = np.stack(
            [
                estimate / TIME_SCALE_S,
                remaining / TIME_SCALE_S,
                0.5 + (remaining - travel) / (2.0 * DUE_SCALE_S),
            ],
            axis=1,
        )
        return np.clip(out, 0.0, 1.0).astype(np.float32).reshape(-1)


def make_fill_estimator(env: gym.Env) -> FillEstimator:
    base = env.unwrapped
    robots = base.scenario.robots
    return FillEstimator(base.layout, robots.speed_mps, robots.capacity_trays)


class FillFeaturesWrapper(gym.Wrapper):
    """Appends the ``FILL_FEATURES`` of every picker to a TrayDispatch observation (flat Box only)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.estimator = make_fill_estimator(env)
        size = env.unwrapped.layout.size + len(FILL_FEATURES) * env.unwrapped.n_pickers
        self.observation_space = spaces.Box(0.0, 1.0, shape=(size,), dtype=np.float32)

    def _augment(self, obs: np.ndarray) -> np.ndarray:
        return np.concatenate([obs, self.estimator.features(obs)]).astype(np.float32)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        self.estimator.reset()
        return self._augment(obs), info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        return self._augment(obs), reward, terminated, truncated, info

    def action_masks(self) -> np.ndarray:
        return self.env.get_wrapper_attr("action_masks")()
