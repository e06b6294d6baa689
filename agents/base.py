"""The dispatcher protocol: SB3-style ``predict`` so SB3's ``evaluate_policy`` can score any agent.

Rule-based agents read only the observation (decoded with the env's ``ObservationLayout``), except the
oracle, which is documented as privileged. They accept one observation or a batch (n_envs, obs_dim) and
keep per-env memory, cleared by ``episode_start``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, ClassVar

import numpy as np

from envs.layout import DecodedObservation, ObservationLayout
from harvestsim.errors import UserInputError
from harvestsim.world import RobotState


class Dispatcher(ABC):
    """Base class of every dispatch agent. Subclasses implement :meth:`act` for one env."""

    name: ClassVar[str] = "dispatcher"
    # Scenario changes the agent needs in order to be scored fairly (e.g. NoRobots: pickers carry at once).
    picker_overrides: ClassVar[dict[str, Any]] = {}

    def __init__(self, env: Any) -> None:
        self.env = env.unwrapped if hasattr(env, "unwrapped") else env
        self.layout: ObservationLayout = self.env.layout
        self.n_pickers = self.layout.n_pickers
        self.n_robots = self.layout.n_robots
        self._memory: dict[int, dict[str, Any]] = {}

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """Actions for one observation (n_robots,) or a batch (n_envs, n_robots); ``state`` passes through."""
        obs = np.asarray(observation)
        batched = obs.ndim == 2
        rows = obs if batched else obs[None, :]
        starts = episode_starts(episode_start, len(rows))
        actions = np.zeros((len(rows), self.n_robots), dtype=np.int64)
        for k, row in enumerate(rows):
            if starts[k]:
                self._memory.pop(k, None)
            memory = self._memory.setdefault(k, self.new_memory())
            actions[k] = self.act(self.layout.decode(row), memory)
        return (actions if batched else actions[0]), state

    @classmethod
    def check_arg(cls, arg: str | None, **options: Any) -> None:
        """Validate the ARG of a ``NAME:ARG`` agent name cheaply (UserInputError) before anything is built."""
        if arg is not None:
            raise UserInputError(f"agent {cls.name!r} takes no ':{arg}' argument")

    @classmethod
    def create(cls, env: Any, seed: int = 0, arg: str | None = None, **options: Any) -> Dispatcher:
        """How ``agents.registry`` builds this agent: ``options`` are its registration's fixed settings; agents
        that use the episode seed or a ``NAME:ARG`` argument override this."""
        cls.check_arg(arg, **options)
        return cls(env, **options)

    def reset(self) -> None:
        """Forget all per-env memory (call between episodes when not using ``episode_start``)."""
        self._memory.clear()

    def seed_episode(self, seed: int) -> None:
        """Called with the episode seed before each episode; agents with randomness of their own re-seed here."""
        return None

    def new_memory(self) -> dict[str, Any]:
        return {}

    @abstractmethod
    def act(self, obs: DecodedObservation, memory: dict[str, Any]) -> np.ndarray:
        """One action per robot (0 = keep plan / go home, i = serve picker i - 1)."""


def episode_starts(episode_start: np.ndarray | None, n_rows: int) -> np.ndarray:
    """SB3's ``episode_start`` as one bool per batch row (all False when absent or of another length)."""
    if episode_start is None:
        return np.zeros(n_rows, dtype=bool)
    starts = np.asarray(episode_start, dtype=bool).reshape(-1)
    return starts if starts.size == n_rows else np.zeros(n_rows, dtype=bool)


def free_robots(obs: DecodedObservation) -> np.ndarray:
    """Robots that can take a new picker now: idle or heading home, with room for a tray."""
    state = obs.robot_state
    return ((state == RobotState.IDLE) | (state == RobotState.TO_STATION)) & (obs.robot("load") < 1.0 - 1e-6)


def assign_fcfs(queue: list[int], obs: DecodedObservation, layout: ObservationLayout, choose: Any) -> np.ndarray:
    """Serve queued pickers first-come-first-served, each with the free robot ``choose`` picks."""
    action = np.zeros(layout.n_robots, dtype=np.int64)
    free = free_robots(obs)
    distances = layout.route_distances(obs)
    for picker in queue:
        candidates = np.flatnonzero(free)
        if candidates.size == 0:
            break
        robot = int(choose(candidates, picker, distances))
        action[robot] = picker + 1
        free[robot] = False
    return action


def nearest_robot(candidates: np.ndarray, picker: int, distances: np.ndarray) -> int:
    """The candidate robot with the shortest route to ``picker`` (lowest id on ties)."""
    return int(candidates[np.argmin(distances[candidates, picker])])
