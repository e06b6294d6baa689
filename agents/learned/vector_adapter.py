"""An SB3 ``VecEnv`` over a Gymnasium ``VectorEnv`` (SAME_STEP autoreset), so PPO / A2C / MaskablePPO train on it.

SB3 steps envs through its own ``VecEnv`` API: auto-reset on ``done`` with the last observation in
``infos[i]["terminal_observation"]``, a list of per-env info dicts, ``env_method("action_masks")`` for
MaskablePPO (``sb3_contrib.common.maskable.utils.get_action_masks``). :class:`GymVectorToSB3` gives a
Gymnasium vector env (the native ``TrayDispatchVectorEnv``, or ``SyncVectorEnv`` of single envs) that API;
``VecMonitor`` and ``VecNormalize`` go on top as for ``DummyVecEnv``. Seeds: ``seed(s)`` then ``reset()``
seeds env i with ``s + i`` (as ``DummyVecEnv`` does); later auto-resets continue each env's own generator.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium.vector import VectorEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices

from .vector_modes import find_method, require_same_step, vector_action_masks


def unbatch_info(infos: dict[str, Any], i: int) -> dict[str, Any]:
    """Env ``i``'s info dict from Gymnasium's batched infos (``key`` arrays + ``_key`` presence masks)."""
    out: dict[str, Any] = {}
    for key, value in infos.items():
        if key.startswith("_"):
            continue
        present = infos.get(f"_{key}")
        if present is not None and not present[i]:
            continue
        if isinstance(value, dict):
            out[key] = unbatch_info(value, i)
        else:
            item = value[i]
            out[key] = item.item() if isinstance(item, np.generic) else item
    return out


class GymVectorToSB3(VecEnv):
    """SB3's ``VecEnv`` API over a Gymnasium ``VectorEnv`` with ``autoreset_mode=SAME_STEP``."""

    def __init__(self, venv: VectorEnv) -> None:
        require_same_step(venv, "GymVectorToSB3")
        self.venv = venv
        self.render_mode = None
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)
        self._actions: np.ndarray | None = None

    def reset(self) -> np.ndarray:
        seeds = self._seeds
        if all(s is None for s in seeds):
            seed: int | list[int] | None = None
        elif all(s is not None and s == seeds[0] + k for k, s in enumerate(seeds)):
            seed = int(seeds[0])  # VectorEnv convention: env i gets seed + i
        else:
            seed = [int(s) if s is not None else None for s in seeds]
        options = self._options[0] or None
        obs, infos = self.venv.reset(seed=seed, options=options)
        self.reset_infos = [unbatch_info(infos, i) for i in range(self.num_envs)]
        self._reset_seeds()
        self._reset_options()
        return np.array(obs, copy=True)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self):
        obs, rewards, terminated, truncated, infos = self.venv.step(self._actions)
        dones = np.logical_or(terminated, truncated)
        out = []
        final_obs = infos.get("final_obs")
        final_info = infos.get("final_info", {})
        for i in range(self.num_envs):
            info = unbatch_info({k: v for k, v in infos.items() if k not in ("final_obs", "final_info")
                                 and k not in ("_final_obs", "_final_info")}, i)
            if dones[i]:
                self.reset_infos[i] = info
                info = unbatch_info(final_info, i)
                info["terminal_observation"] = np.array(final_obs[i], copy=True)
            info["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
            out.append(info)
        return np.array(obs, copy=True), np.asarray(rewards, dtype=np.float32), dones, out

    def action_masks(self) -> np.ndarray:
        return vector_action_masks(self.venv)

    def close(self) -> None:
        self.venv.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        frames = self.venv.render()
        return list(frames) if frames is not None else [None] * self.num_envs

    def _indices(self, indices: VecEnvIndices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        return [indices] if isinstance(indices, int) else list(indices)

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        idx = self._indices(indices)
        if attr_name == "action_masks":
            return [self.action_masks] * len(idx)
        if attr_name == "render_mode":
            return [getattr(self.venv, "render_mode", None)] * len(idx)
        base = self.venv.unwrapped
        if hasattr(base, "envs"):  # SyncVectorEnv / AsyncVectorEnv: per sub-env
            values = base.get_attr(attr_name)
            return [values[i] for i in idx]
        value = find_method(self.venv, attr_name)
        if value is None:
            raise AttributeError(f"{type(self.venv).__name__} has no attribute {attr_name!r}")
        return [value] * len(idx)

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        base = self.venv.unwrapped
        if hasattr(base, "envs"):
            base.set_attr(attr_name, value)
        else:
            setattr(self.venv, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs) -> list[Any]:
        idx = self._indices(indices)
        if method_name == "action_masks":
            masks = self.action_masks()
            return [masks[i] for i in idx]
        base = self.venv.unwrapped
        if hasattr(base, "envs"):
            values = base.call(method_name, *method_args, **method_kwargs)
            return [values[i] for i in idx]
        method = find_method(self.venv, method_name)
        if method is None:
            raise AttributeError(f"{type(self.venv).__name__} has no method {method_name!r}")
        result = method(*method_args, **method_kwargs)
        return [result[i] for i in idx]

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        return [False] * len(self._indices(indices))


def make_gym_vector_env(cfg: Any) -> VectorEnv:
    """The run's Gymnasium vector env in the single env's layout, SAME_STEP autoreset: the native
    ``TrayDispatchVectorEnv`` (``cfg.vector == "native"``) or ``SyncVectorEnv`` of single envs (``"sync"``)."""
    import gymnasium as gym
    from gymnasium.vector import AutoresetMode, SyncVectorEnv

    from envs.registration import ENV_ID, register_envs
    from envs.tray_dispatch import TrayDispatchEnv

    kwargs = cfg.env_kwargs()
    if cfg.vector == "sync":
        return SyncVectorEnv(
            [lambda: TrayDispatchEnv(**kwargs) for _ in range(cfg.n_envs)], autoreset_mode=AutoresetMode.SAME_STEP
        )
    register_envs()
    return gym.make_vec(
        ENV_ID,
        num_envs=cfg.n_envs,
        vectorization_mode="vector_entry_point",
        autoreset_mode=AutoresetMode.SAME_STEP,
        **kwargs,
    )


def make_adapted_vector_env(cfg: Any) -> GymVectorToSB3:
    """:func:`make_gym_vector_env` in the run's action mode and features, as an SB3 ``VecEnv``."""
    from envs.tray_dispatch import TrayDispatchEnv

    from .vector_modes import VectorModes

    template = TrayDispatchEnv(**cfg.env_kwargs())  # layout, adapters and estimators (never stepped)
    return GymVectorToSB3(VectorModes(make_gym_vector_env(cfg), template, cfg.action_mode, cfg.features))
