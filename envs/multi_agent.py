"""TrayDispatch as a PettingZoo ``ParallelEnv``: every robot is an agent choosing its own order each step.

Agents ``robot_0`` .. ``robot_{n-1}`` act at once. Each sees a Dict: ``observation`` = the single env's flat
observation (everything the dispatcher sees) followed by the robot's own one-hot id, and ``action_mask`` = its
row of ``TrayDispatchEnv.action_masks()`` (keep plan, may serve picker i). Action ``Discrete(n_pickers + 1)``:
0 = keep its plan, i = serve picker i - 1 (the single env's per-robot order; a missing agent's action is 0).
The reward is shared (the single env's), all agents terminate together at the shift's end, and ``state()`` is
the global observation. The single env underneath does the work, so dynamics and metrics are identical.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from .tray_dispatch import TrayDispatchEnv


class TrayDispatchParallelEnv(ParallelEnv):
    """Robots as PettingZoo agents over one :class:`TrayDispatchEnv` (keyword arguments as for it)."""

    metadata: ClassVar[dict[str, Any]] = {
        "name": "harvestsim_tray_dispatch_v0",
        "render_modes": ["rgb_array", "ansi"],
        "is_parallelizable": True,
    }

    def __init__(self, **env_kwargs: Any) -> None:
        if env_kwargs.get("dict_observation"):
            raise ValueError("TrayDispatchParallelEnv builds its own Dict observations: leave dict_observation off")
        self.env = TrayDispatchEnv(**env_kwargs)
        self.render_mode = self.env.render_mode
        n_p, n_r = self.env.n_pickers, self.env.n_robots
        self.possible_agents = [f"robot_{j}" for j in range(n_r)]
        self.agents: list[str] = []
        size = self.env.layout.size
        self.state_space = spaces.Box(0.0, 1.0, shape=(size,), dtype=np.float32)
        self._obs_spaces = {
            a: spaces.Dict(
                {
                    "observation": spaces.Box(0.0, 1.0, shape=(size + n_r,), dtype=np.float32),
                    "action_mask": spaces.Box(0, 1, shape=(n_p + 1,), dtype=np.int8),
                }
            )
            for a in self.possible_agents
        }
        self._act_spaces = {a: spaces.Discrete(n_p + 1) for a in self.possible_agents}
        self._ids = np.eye(n_r, dtype=np.float32)
        self._state = np.zeros(size, dtype=np.float32)

    def observation_space(self, agent: str) -> spaces.Space:
        return self._obs_spaces[agent]

    def action_space(self, agent: str) -> spaces.Space:
        return self._act_spaces[agent]

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        self.agents = list(self.possible_agents)
        return self._observations(obs), {a: dict(info) for a in self.agents}

    def step(self, actions: dict[str, Any]):
        orders = np.zeros(self.env.n_robots, dtype=np.int64)
        for j, agent in enumerate(self.possible_agents):
            if agent in actions and actions[agent] is not None:
                orders[j] = int(actions[agent])
        obs, reward, terminated, truncated, info = self.env.step(orders)
        agents = self.agents
        observations = self._observations(obs)
        rewards = {a: float(reward) for a in agents}
        terminations = {a: bool(terminated) for a in agents}
        truncations = {a: bool(truncated) for a in agents}
        infos = {a: dict(info) for a in agents}
        if terminated or truncated:
            self.agents = []
        return observations, rewards, terminations, truncations, infos

    def action_masks(self) -> dict[str, np.ndarray]:
        """Per agent, the bool mask over its ``Discrete(n_pickers + 1)`` action."""
        rows = self.env.action_masks().reshape(self.env.n_robots, -1)
        return {a: rows[j].copy() for j, a in enumerate(self.possible_agents)}

    def state(self) -> np.ndarray:
        return self._state.copy()

    def render(self):
        return self.env.render()

    def close(self) -> None:
        self.env.close()

    def _observations(self, obs: np.ndarray) -> dict[str, dict[str, np.ndarray]]:
        self._state = np.asarray(obs, dtype=np.float32)
        rows = self.env.action_masks().reshape(self.env.n_robots, -1).astype(np.int8)
        return {
            a: {"observation": np.concatenate([self._state, self._ids[j]]), "action_mask": rows[j].copy()}
            for j, a in enumerate(self.possible_agents)
            if a in self.agents
        }


def parallel_env(**env_kwargs: Any) -> TrayDispatchParallelEnv:
    """PettingZoo's factory convention: ``envs.multi_agent.parallel_env(scenario="polytunnel", ...)``."""
    return TrayDispatchParallelEnv(**env_kwargs)
