"""Action modes and fill features for a whole TrayDispatch vector env at once (the native one, or any other).

A Gymnasium ``VectorEnv`` in the single env's layout (per-robot orders, flat observation, ``action_masks()``)
becomes one in a training run's layout: the action mode's space (``envs.wrappers``: call, residual, dispatch,
discrete) and, with ``features="fill"``, the ``envs.features.FILL_FEATURES`` appended per env. The per-env
translation follows the single env's adapters and estimators on the raw observations, so a policy sees and
does exactly what it would through ``ActionModeWrapper`` + ``FillFeaturesWrapper`` on the single env (the per-env
Python adapters are re-done as batched numpy: one loop over pickers, not over envs; tests check equality).
Needs ``AutoresetMode.SAME_STEP`` (the final observation's features come before the estimator's reset).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv, VectorWrapper
from gymnasium.vector.utils import batch_space

from envs.features import FILL_FEATURES
from envs.layout import PICKER_FEATURES, ROBOT_FEATURES, TIME_SCALE_S
from envs.tray_dispatch import TrayDispatchEnv
from envs.wrappers import BFL_NP_THRESHOLD, BFL_REFRACTORY_S, make_action_adapter, urgency_order
from harvestsim.errors import ConfigError
from harvestsim.world import RobotState

from .vector_fill import BatchedFillEstimator, BatchedObservations


def find_method(venv: Any, name: str) -> Any:
    """``name`` on ``venv`` or the first vector env under it that has it (VectorWrapper does not forward)."""
    while venv is not None:
        method = getattr(venv, name, None)
        if method is not None:
            return method
        venv = getattr(venv, "env", None)
    return None


def vector_action_masks(venv: Any) -> np.ndarray:
    """The (num_envs, mask size) bool masks of ``venv``: its own batched ``action_masks()``, else its sub-envs'."""
    method = find_method(venv, "action_masks")
    if method is not None:
        return np.asarray(method(), dtype=bool)
    return np.stack([np.asarray(m, dtype=bool) for m in venv.call("action_masks")])


def autoreset_mode(venv: VectorEnv) -> AutoresetMode:
    mode = venv.metadata.get("autoreset_mode", AutoresetMode.NEXT_STEP)
    return AutoresetMode(mode) if isinstance(mode, str) else mode


def require_same_step(venv: VectorEnv, who: str) -> None:
    mode = autoreset_mode(venv)
    if mode != AutoresetMode.SAME_STEP:
        raise ConfigError(f"{who} needs a vector env with autoreset_mode SAME_STEP (got {mode})")


class VectorModes(VectorWrapper):
    """A dispatch-layout TrayDispatch vector env in action mode ``mode`` with ``features`` (fill / none)."""

    def __init__(self, env: VectorEnv, template: TrayDispatchEnv, mode: str, features: str = "none") -> None:
        super().__init__(env)
        require_same_step(env, "VectorModes")
        if features not in ("fill", "none"):
            raise ConfigError(f"features = {features!r} (allowed: fill, none)")
        self.adapter = make_action_adapter(mode, template)
        self.mode, self.features = mode, features
        self.layout = template.layout
        self.n_pickers, self.n_robots = template.n_pickers, template.n_robots
        n = env.num_envs
        robots = template.scenario.robots
        self.capacity = robots.capacity_trays
        self.estimator = BatchedFillEstimator(self.layout, n, robots.speed_mps, robots.capacity_trays)
        self.single_action_space = self.adapter.space
        self.action_space = batch_space(self.single_action_space, n)
        if features == "fill":
            size = self.layout.size + len(FILL_FEATURES) * self.n_pickers
            self.single_observation_space = spaces.Box(0.0, 1.0, shape=(size,), dtype=np.float32)
            self.observation_space = batch_space(self.single_observation_space, n)
        self._raw: np.ndarray | None = None
        first = len(PICKER_FEATURES) * self.n_pickers
        self._robots = slice(first, first + len(ROBOT_FEATURES) * self.n_robots)
        self._state = ROBOT_FEATURES.index("state_idle")

    def reset(self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        self._raw = np.array(obs, dtype=np.float32)
        self.estimator.reset()
        return self._augment(self._raw), info

    def step(self, actions: Any):
        if self._raw is None:
            raise RuntimeError("VectorModes.step() before reset()")
        orders = self._orders(actions)
        obs, rewards, terminations, truncations, infos = self.env.step(orders)
        raw = np.array(obs, dtype=np.float32)
        done = np.flatnonzero(np.logical_or(terminations, truncations))
        if self.features == "fill" and done.size:
            final = np.array(infos["final_obs"], dtype=object)  # a copy: the wrapped env may keep its own
            last = np.stack([np.asarray(final[i], dtype=np.float32) for i in done])
            extra = self.estimator.features(last, done)
            for k, i in enumerate(done):
                final[i] = np.concatenate([last[k], extra[k]])
            self.estimator.reset(done)
            infos = {**infos, "final_obs": final}
        self._raw = raw
        return self._augment(raw), rewards, terminations, truncations, infos

    def action_masks(self) -> np.ndarray:
        """(num_envs, sum of the mode's nvec) masks from the env's dispatch masks and the robots' observed state."""
        masks = vector_action_masks(self.env)
        if self.mode == "dispatch":
            return masks
        n = masks.shape[0]
        per_robot = masks.reshape(n, self.n_robots, self.n_pickers + 1)[:, :, 1:]
        if self.mode == "discrete":
            return np.concatenate([np.ones((n, 1), dtype=bool), per_robot.reshape(n, -1)], axis=1)
        robots = self._raw[:, self._robots].reshape(n, self.n_robots, len(ROBOT_FEATURES))
        state = np.argmax(robots[:, :, self._state : self._state + len(RobotState)], axis=2)
        free = (state == RobotState.IDLE) | (state == RobotState.TO_STATION)
        call = (per_robot & free[:, :, None]).any(axis=1)  # (n, n_pickers)
        ones = np.ones_like(call)
        parts = [ones, call] if self.mode == "call" else [ones, call, ones]
        return np.stack(parts, axis=2).reshape(n, -1)

    # ------------------------------------------------------------------------------------ internals
    def _orders(self, actions: Any) -> np.ndarray:
        """Per-robot orders (num_envs, n_robots); an action the mode cannot carry out becomes 'no new orders'."""
        if self.mode == "dispatch":
            return np.asarray(actions, dtype=np.int64)
        n, n_p = self.num_envs, self.n_pickers
        rows = np.asarray(actions).astype(np.int64).reshape(n, -1)
        out = np.zeros((n, self.n_robots), dtype=np.int64)
        if self.mode == "discrete":
            value = rows[:, 0]
            ok = (rows.shape[1] == 1) & (value >= 1) & (value <= self.n_robots * n_p)
            env, robot, picker = np.flatnonzero(ok), (value[ok] - 1) // n_p, (value[ok] - 1) % n_p
            out[env, robot] = picker + 1
            return out
        top = 2 if self.mode == "call" else 3
        valid = (rows.shape[1] == n_p) & (rows >= 0).all(axis=1) & (rows < top).all(axis=1)
        batch = BatchedObservations(self.layout, self._raw)
        if self.mode == "residual":
            bfl = (batch.picker("bfl_np") > BFL_NP_THRESHOLD) & (
                batch.picker("since_collection") >= BFL_REFRACTORY_S / TIME_SCALE_S
            )
            calls = np.where(rows == 0, bfl, rows == 1)
        else:
            calls = rows == 1
        wanted = calls & (batch.picker("assigned") < 0.5) & valid[:, None]
        if not wanted.any():
            return out
        free = batch.free_robots(self.capacity)
        distances = batch.route_distances()  # (n, n_robots, n_pickers)
        order = urgency_order(self.adapter.mean_fill_s, batch.picker("picked"))  # as the single env's adapter
        envs = np.arange(n)
        for k in range(n_p):
            picker = order[:, k]
            go = wanted[envs, picker] & free.any(axis=1)
            if not go.any():
                continue
            robot = np.argmin(np.where(free, distances[envs, :, picker], np.inf), axis=1)
            out[envs[go], robot[go]] = picker[go] + 1
            free[envs[go], robot[go]] = False
        return out

    def _augment(self, raw: np.ndarray) -> np.ndarray:
        if self.features != "fill":
            return raw
        return np.concatenate([raw, self.estimator.features(raw)], axis=1).astype(np.float32)
