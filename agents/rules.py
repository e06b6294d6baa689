"""Rule-based dispatchers: the seed paper's BFL rule (with RASberry's robot choices), random, no robots."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from envs.layout import TIME_SCALE_S, DecodedObservation

from .base import Dispatcher, assign_fcfs, nearest_robot

ROBOT_CHOICES = ("lexicographical", "nearest", "uniform_utilisation")


class BFLDispatcher(Dispatcher):
    """The paper's RSM rule: a picker whose BFL says "Call a robot" (NP) gets a robot, first come first served.

    ``robot_choice`` is one of the RASberry DES policies: ``lexicographical`` (lowest-id free robot),
    ``nearest`` (shortest route), ``uniform_utilisation`` (the free robot that has worked least so far).
    A picker whose tray was taken less than ``refractory_s`` ago is not called again (the exchange itself
    is NP). A call is withdrawn when the BFL returns to P before a robot was assigned.
    """

    name = "bfl"

    def __init__(self, env: Any, robot_choice: str = "nearest", refractory_s: float = 60.0) -> None:
        super().__init__(env)
        self.robot_choice = check_robot_choice(robot_choice)
        self.refractory = refractory_s / TIME_SCALE_S

    def new_memory(self) -> dict[str, Any]:
        return {"queue": [], "work": np.zeros(self.n_robots)}

    def calling(self, obs: DecodedObservation) -> np.ndarray:
        """Pickers whose perceived state asks for a robot now."""
        return (obs.picker("bfl_np") > 0.75) & (obs.picker("since_collection") >= self.refractory)

    def act(self, obs: DecodedObservation, memory: dict[str, Any]) -> np.ndarray:
        memory["work"] += obs.robot("state_idle") < 0.5
        calling = self.calling(obs) & (obs.picker("assigned") < 0.5)
        queue: list[int] = [i for i in memory["queue"] if calling[i]]
        queue += [i for i in np.flatnonzero(calling) if i not in queue]
        memory["queue"] = queue
        return assign_fcfs(queue, obs, self.layout, self._chooser(memory))

    def _chooser(self, memory: dict[str, Any]):
        return robot_chooser(self.robot_choice, memory["work"])


def check_robot_choice(robot_choice: str) -> str:
    """``robot_choice`` if it is one of :data:`ROBOT_CHOICES`, else ConfigError naming the allowed ones."""
    if robot_choice not in ROBOT_CHOICES:
        from harvestsim.errors import ConfigError

        raise ConfigError(f"robot_choice = {robot_choice!r} (allowed: {', '.join(ROBOT_CHOICES)})")
    return robot_choice


def robot_chooser(robot_choice: str, work: np.ndarray):
    """The RASberry robot-choice rule as ``choose(candidates, picker, distances)`` for ``assign_fcfs``.

    ``work`` counts, per robot, the decisions at which it was busy (``uniform_utilisation`` picks the least).
    """
    if robot_choice == "lexicographical":
        return lambda candidates, picker, distances: candidates[0]
    if robot_choice == "nearest":
        return nearest_robot
    return lambda candidates, picker, distances: candidates[np.argmin(work[candidates])]


class RandomDispatcher(Dispatcher):
    """Uniformly random valid order per robot (a floor, not a strategy); seeded."""

    name = "random"

    def __init__(self, env: Any, seed: int = 0) -> None:
        super().__init__(env)
        self.base_seed = seed
        self.rng = np.random.default_rng(seed)

    def seed_episode(self, seed: int) -> None:
        """A stream of its own per episode seed, so an episode's orders do not depend on which ran before it."""
        self.rng = np.random.default_rng([self.base_seed, seed])

    @classmethod
    def create(cls, env: Any, seed: int = 0, arg: str | None = None, **options: Any) -> RandomDispatcher:
        cls.check_arg(arg, **options)
        return cls(env, seed=seed, **options)

    def act(self, obs: DecodedObservation, memory: dict[str, Any]) -> np.ndarray:
        mask = self.env.action_masks().reshape(self.n_robots, self.n_pickers + 1)
        return np.array([self.rng.choice(np.flatnonzero(row)) for row in mask], dtype=np.int64)


class NoRobots(Dispatcher):
    """The manual baseline: robots never move; pickers carry each full tray to the station at once."""

    name = "no-robots"
    picker_overrides: ClassVar[dict[str, Any]] = {"manual_wait_s": 0.0}

    def act(self, obs: DecodedObservation, memory: dict[str, Any]) -> np.ndarray:
        return np.zeros(self.n_robots, dtype=np.int64)
