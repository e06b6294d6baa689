"""Action-shaping wrappers for TrayDispatch: a per-picker "call a robot" action and a Discrete one for DQN.

The env's own action gives every robot an order (``MultiDiscrete([n_pickers + 1] * n_robots)``). Learned
policies may instead use:

- ``call`` — :class:`PickerCallWrapper`: ``MultiDiscrete([2] * n_pickers)``, 1 = "send a robot to picker i
  now"; the nearest free robot goes, most urgent picker first (:func:`urgency_order`: least picking left by her
  class mean fill time). This is the decision the BFL and predictive rules make, so the policy only has to learn
  *when* a picker needs a robot, not the routing.
- ``residual`` — :class:`BFLResidualWrapper`: ``MultiDiscrete([3] * n_pickers)`` over the BFL rule: per
  picker 0 = do what the BFL rule does, 1 = call a robot now, 2 = hold (no call even if BFL says NP). A policy
  that starts near "always 0" starts as the BFL dispatcher and learns where to depart from it.
- ``discrete`` — :class:`DiscreteDispatchWrapper`: ``Discrete(1 + n_robots * n_pickers)``, 0 = no new
  order, k ≥ 1 = send robot ``(k - 1) // n_pickers`` to picker ``(k - 1) % n_pickers`` (one order per step,
  plenty at one decision per 5 s). DQN needs a ``Discrete`` action.

Each mode is an :class:`ActionAdapter`: a pure function from (current observation, policy action) to the env
action, plus ``action_masks``; trained agents reuse the same adapter at predict time, so a policy acts the
same inside and outside the wrapper. Observations and rewards pass through unchanged.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from harvestsim.errors import ConfigError
from harvestsim.world import RobotState

from .layout import TIME_SCALE_S, DecodedObservation, ObservationLayout
from .tray_dispatch import TrayDispatchEnv, integer_action

ACTION_MODES = ("dispatch", "call", "residual", "discrete")
# The BFL rule as agents.rules.BFLDispatcher applies it by default (envs cannot import agents).
BFL_NP_THRESHOLD = 0.75
BFL_REFRACTORY_S = 60.0


# What an adapter hands the env for a policy action it cannot carry out (wrong length, a value out of range): a
# wrong-length order the env ignores and counts in info["invalid_actions"], as for its own actions.
INVALID = np.zeros(0, dtype=np.int64)


class ActionAdapter:
    """Identity mode ``dispatch``: the env's own per-robot orders."""

    mode = "dispatch"

    def __init__(self, env: TrayDispatchEnv) -> None:
        self.env = env
        self.layout: ObservationLayout = env.layout
        self.n_pickers, self.n_robots = env.n_pickers, env.n_robots
        self.capacity = env.scenario.robots.capacity_trays

    @property
    def space(self) -> spaces.Space:
        return self.env.action_space

    def to_env(self, action: Any, obs: np.ndarray) -> np.ndarray:
        """The env action for the policy's ``action`` given the observation it was chosen on (the env's rule:
        non-integer values raise InvalidActionError; a wrong length or range is passed on, ignored and counted)."""
        return integer_action(action, self.space)

    def _checked(self, action: Any, n_values: int) -> np.ndarray | None:
        """A per-picker action as int64, or None (ignored and counted) when its length or a value is out of range."""
        values = integer_action(action, self.space)
        if values.shape != (self.n_pickers,) or values.min() < 0 or values.max() >= n_values:
            return None
        return values

    def action_masks(self) -> np.ndarray:
        return self.env.action_masks()

    # helpers shared by the modes -----------------------------------------------------------------
    def free_robots(self, decoded: DecodedObservation) -> np.ndarray:
        """Robots that may take a new picker: idle or heading home, with room for a tray."""
        state = decoded.robot_state
        room = decoded.robot("load") * self.capacity < self.capacity - 1e-6
        return ((state == RobotState.IDLE) | (state == RobotState.TO_STATION)) & room


def urgency_order(mean_fill_s: np.ndarray, picked: np.ndarray) -> np.ndarray:
    """(num_envs, n_pickers) picker indices, most urgent first: least picking seconds left by each picker's class
    mean fill time (``picked``: the observation's feature, batched), ties by index. With robots scarce, the order
    matters: ``predictive:roster``'s calls score 54.4 s on replay served in this order, 78.0 s fullest tray first."""
    left = np.asarray(mean_fill_s, dtype=np.float64)[None, :] - np.asarray(picked, dtype=np.float64) * TIME_SCALE_S
    return np.argsort(left, axis=1, kind="stable")


class PickerCallActions(ActionAdapter):
    """Mode ``call``: one yes/no per picker; each called, unserved picker gets the nearest free robot, most urgent
    picker first (``urgency_order``)."""

    mode = "call"

    def __init__(self, env: TrayDispatchEnv) -> None:
        super().__init__(env)
        self.mean_fill_s = np.array(env.scenario.pickers.mean_fill_times_s())

    @property
    def space(self) -> spaces.Space:
        return spaces.MultiDiscrete(np.full(self.n_pickers, 2, dtype=np.int64))

    def to_env(self, action: Any, obs: np.ndarray) -> np.ndarray:
        calls = self._checked(action, 2)
        if calls is None:
            return INVALID
        out = np.zeros(self.n_robots, dtype=np.int64)
        decoded = self.layout.decode(obs)
        wanted = (calls == 1) & (decoded.picker("assigned") < 0.5)
        if not wanted.any():
            return out
        free = self.free_robots(decoded)
        distances = self.layout.route_distances(decoded)
        urgency = urgency_order(self.mean_fill_s, decoded.picker("picked")[None, :])[0]
        for picker in (int(i) for i in urgency if wanted[i]):
            candidates = np.flatnonzero(free)
            if candidates.size == 0:
                break
            robot = int(candidates[np.argmin(distances[candidates, picker])])
            out[robot] = picker + 1
            free[robot] = False
        return out

    def action_masks(self) -> np.ndarray:
        """Per picker [no call, call]; a call is allowed when some free robot may be dispatched to that picker."""
        robots = self.env.world.robots
        free = np.array([r.state in (RobotState.IDLE, RobotState.TO_STATION) for r in robots])
        per_robot = self.env.action_masks().reshape(self.n_robots, self.n_pickers + 1)[:, 1:]
        can = (per_robot & free[:, None]).any(axis=0)
        return np.stack([np.ones(self.n_pickers, dtype=bool), can], axis=1).reshape(-1)


class BFLResidualActions(PickerCallActions):
    """Mode ``residual``: per picker 0 = follow the BFL rule, 1 = call now, 2 = hold; then as mode ``call``."""

    mode = "residual"

    @property
    def space(self) -> spaces.Space:
        return spaces.MultiDiscrete(np.full(self.n_pickers, 3, dtype=np.int64))

    def to_env(self, action: Any, obs: np.ndarray) -> np.ndarray:
        choice = self._checked(action, 3)
        if choice is None:
            return INVALID
        decoded = self.layout.decode(obs)
        bfl = (decoded.picker("bfl_np") > BFL_NP_THRESHOLD) & (
            decoded.picker("since_collection") >= BFL_REFRACTORY_S / TIME_SCALE_S
        )
        calls = np.where(choice == 0, bfl, choice == 1).astype(np.int64)
        return super().to_env(calls, obs)

    def action_masks(self) -> np.ndarray:
        """Per picker [follow BFL, call, hold]; calling needs a free robot that may serve the picker."""
        call = super().action_masks().reshape(self.n_pickers, 2)[:, 1]
        ones = np.ones(self.n_pickers, dtype=bool)
        return np.stack([ones, call, ones], axis=1).reshape(-1)


class DiscreteDispatchActions(ActionAdapter):
    """Mode ``discrete``: at most one (robot, picker) order per step, or none (action 0)."""

    mode = "discrete"

    @property
    def space(self) -> spaces.Space:
        return spaces.Discrete(1 + self.n_robots * self.n_pickers)

    def to_env(self, action: Any, obs: np.ndarray) -> np.ndarray:
        values = integer_action(action, self.space)
        if values.shape != (1,) or not 0 <= values[0] <= self.n_robots * self.n_pickers:
            return INVALID
        out = np.zeros(self.n_robots, dtype=np.int64)
        if values[0] >= 1:
            robot, picker = divmod(int(values[0]) - 1, self.n_pickers)
            out[robot] = picker + 1
        return out

    def action_masks(self) -> np.ndarray:
        per_robot = self.env.action_masks().reshape(self.n_robots, self.n_pickers + 1)[:, 1:]
        return np.concatenate([[True], per_robot.reshape(-1)])


_ADAPTERS: dict[str, type[ActionAdapter]] = {
    "dispatch": ActionAdapter,
    "call": PickerCallActions,
    "residual": BFLResidualActions,
    "discrete": DiscreteDispatchActions,
}


def make_action_adapter(mode: str, env: gym.Env) -> ActionAdapter:
    """The adapter for ``mode`` (one of ``ACTION_MODES``) on the TrayDispatch env inside ``env``."""
    if mode not in _ADAPTERS:
        raise ConfigError(f"action mode {mode!r} is unknown (allowed: {', '.join(ACTION_MODES)})")
    base = env.unwrapped
    if not isinstance(base, TrayDispatchEnv):
        raise ConfigError(f"action modes wrap a TrayDispatchEnv, got {type(base).__name__}")
    return _ADAPTERS[mode](base)


class ActionModeWrapper(gym.Wrapper):
    """Exposes an :class:`ActionAdapter`'s action space and masks; observations and rewards unchanged."""

    def __init__(self, env: gym.Env, mode: str) -> None:
        super().__init__(env)
        self.adapter = make_action_adapter(mode, env)
        self.action_space = self.adapter.space
        self._last_obs: np.ndarray | None = None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        self._last_obs = obs
        return obs, info

    def step(self, action):
        if self._last_obs is None:
            raise gym.error.ResetNeeded("call reset() before step()")
        obs, reward, terminated, truncated, info = self.env.step(self.adapter.to_env(action, self._last_obs))
        self._last_obs = obs
        return obs, reward, terminated, truncated, info

    def action_masks(self) -> np.ndarray:
        return self.adapter.action_masks()


class PickerCallWrapper(ActionModeWrapper):
    """``MultiDiscrete([2] * n_pickers)``: call a robot for picker i (nearest free robot goes)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env, "call")


class BFLResidualWrapper(ActionModeWrapper):
    """``MultiDiscrete([3] * n_pickers)``: per picker follow the BFL rule / call now / hold."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env, "residual")


class DiscreteDispatchWrapper(ActionModeWrapper):
    """``Discrete(1 + n_robots * n_pickers)`` for DQN: no-op, or one (robot, picker) order per step."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env, "discrete")


def wrap_action_mode(env: gym.Env, mode: str) -> gym.Env:
    """``env`` unchanged for ``dispatch``, else wrapped in the mode's :class:`ActionModeWrapper`."""
    make_action_adapter(mode, env)  # validates the mode and the env
    return env if mode == "dispatch" else ActionModeWrapper(env, mode)
