"""A saved SB3 model as a Dispatcher: same ``predict`` contract and scoring as the rule-based agents.

The raw env observation gets the training run's extra features (``envs.features``, tracked per env and reset
at episode starts), is normalised with the VecNormalize statistics saved beside the model (frozen: no
updates at predict time), the model picks an action in its action mode (``envs.wrappers``), and the mode's
adapter turns it into per-robot orders. MaskablePPO gets the env's ``action_masks()`` in that mode.
"""

from __future__ import annotations

import pickle
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces

from envs.features import FILL_FEATURES, FillEstimator, make_fill_estimator
from envs.layout import DecodedObservation
from envs.wrappers import ACTION_MODES, make_action_adapter
from harvestsim.errors import UserInputError

from ..base import Dispatcher, episode_starts
from .algorithms import NORMALISER_FILE, algorithm, check_model_path, read_run_config


class ObsNormaliser:
    """VecNormalize's observation transform with frozen statistics (identical formula, no running update)."""

    def __init__(self, mean: np.ndarray, var: np.ndarray, clip: float, epsilon: float) -> None:
        self.mean, self.var = np.asarray(mean, dtype=np.float64).copy(), np.asarray(var, dtype=np.float64).copy()
        self.clip, self.epsilon = float(clip), float(epsilon)

    @classmethod
    def from_vec_normalize(cls, vecnorm: Any) -> ObsNormaliser | None:
        """From a (live or unpickled) VecNormalize; None when it does not normalise observations."""
        if not vecnorm.norm_obs:
            return None
        return cls(vecnorm.obs_rms.mean, vecnorm.obs_rms.var, vecnorm.clip_obs, vecnorm.epsilon)

    @classmethod
    def load(cls, path: Path) -> ObsNormaliser | None:
        from stable_baselines3.common.vec_env import VecNormalize

        try:
            with path.open("rb") as fh:
                vecnorm = pickle.load(fh)
        except Exception as exc:  # a truncated or foreign pickle: a user-supplied file
            raise UserInputError(f"{path} is not readable VecNormalize statistics ({exc})") from None
        if not isinstance(vecnorm, VecNormalize):
            raise UserInputError(f"{path} holds a {type(vecnorm).__name__}, not VecNormalize statistics")
        return cls.from_vec_normalize(vecnorm)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        out = np.clip((obs - self.mean) / np.sqrt(self.var + self.epsilon), -self.clip, self.clip)
        return out.astype(np.float32)


def infer_action_mode(env: Any, action_space: spaces.Space) -> str:
    """Which action mode a model's action space belongs to on ``env`` (for models saved without a config)."""
    for mode in ACTION_MODES:
        if make_action_adapter(mode, env).space == action_space:
            return mode
    raise UserInputError(f"the model's action space {action_space} fits no TrayDispatch action mode of this scenario")


class LearnedDispatcher(Dispatcher):
    """A trained SB3 policy behind the Dispatcher interface (build with :meth:`load` or from a live model)."""

    name = "learned"

    def __init__(
        self,
        env: Any,
        model: Any,
        algo: str,
        action_mode: str,
        normaliser: ObsNormaliser | None = None,
        features: str = "none",
    ) -> None:
        super().__init__(env)
        self.model = model
        self.algo = algorithm(algo)
        self.adapter = make_action_adapter(action_mode, self.env)
        self.normaliser = normaliser
        self.features = features
        self._estimators: dict[int, FillEstimator] = {}
        self._lstm_state: Any = None  # recurrent policies: the LSTM state between predict() calls
        expected = (self.layout.size + (len(FILL_FEATURES) * self.n_pickers if features == "fill" else 0),)
        if model.observation_space.shape != expected:
            raise UserInputError(
                f"the {algo} model expects observations of shape {model.observation_space.shape}, this scenario "
                f"gives {expected} (was it trained on another scenario?)"
            )
        if model.action_space != self.adapter.space:
            raise UserInputError(
                f"the {algo} model's action space {model.action_space} does not match action mode "
                f"{action_mode!r} on this scenario ({self.adapter.space})"
            )

    @classmethod
    def load(cls, env: Any, algo: str, path: str | Path) -> LearnedDispatcher:
        """Load ``path`` (a model.zip or its run directory) with the VecNormalize stats saved beside it."""
        file = check_model_path(algo, path)
        try:
            model = algorithm(algo).sb3_class().load(file, device="cpu")
        except Exception as exc:  # corrupt or incompatible zip contents
            raise UserInputError(f"cannot load {algo} model {file}: {exc}") from None
        normaliser_path = file.parent / NORMALISER_FILE
        normaliser = ObsNormaliser.load(normaliser_path) if normaliser_path.is_file() else None
        config = read_run_config(file.parent) or {}
        base = env.unwrapped if hasattr(env, "unwrapped") else env
        mode = config.get("action") or infer_action_mode(base, model.action_space)
        features = config.get("features") or (
            "fill"
            if model.observation_space.shape[0] == base.layout.size + len(FILL_FEATURES) * base.n_pickers
            else "none"
        )
        return cls(env, model, algo, mode, normaliser, features)

    @classmethod
    def check_arg(cls, arg: str | None, **options: Any) -> None:
        """``ALGO:PATH``: PATH must be a readable SB3 model saved for ALGO (checked without loading SB3)."""
        check_model_path(options["algo"], arg or "")

    @classmethod
    def create(cls, env: Any, seed: int = 0, arg: str | None = None, **options: Any) -> LearnedDispatcher:
        return cls.load(env, options["algo"], arg or "")

    def reset(self) -> None:
        super().reset()
        self._estimators.clear()
        self._lstm_state = None

    def policy_observation(self, rows: np.ndarray, episode_start: np.ndarray | None = None) -> np.ndarray:
        """Raw env observations (n, layout.size) → what the model saw in training (features, normalisation)."""
        if self.features == "fill":
            starts = episode_starts(episode_start, len(rows))
            extra = []
            for k, row in enumerate(rows):
                if k not in self._estimators:
                    self._estimators[k] = make_fill_estimator(self.env)
                elif starts[k]:
                    self._estimators[k].reset()
                extra.append(self._estimators[k].features(row))
            rows = np.concatenate([rows, np.stack(extra)], axis=1).astype(np.float32)
        return self.normaliser(rows) if self.normaliser is not None else rows

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
        action_masks: np.ndarray | None = None,
    ) -> tuple[np.ndarray, Any]:
        """Per-robot orders for one observation or a batch; masks default to the env's (single env only)."""
        obs = np.asarray(observation, dtype=np.float32)
        batched = obs.ndim == 2
        rows = obs if batched else obs[None, :]
        policy_obs = self.policy_observation(rows, episode_start)
        kwargs: dict[str, Any] = {}
        if self.algo.maskable:
            if action_masks is None:
                if len(rows) != 1:
                    raise ValueError("pass action_masks for a batch of observations from several envs")
                action_masks = self.adapter.action_masks()[None, :]
            kwargs["action_masks"] = np.asarray(action_masks, dtype=bool).reshape(len(rows), -1)
        if self.algo.recurrent:
            starts = episode_starts(episode_start, len(rows))
            if self._lstm_state is not None and self._lstm_state[0].shape[1] != len(rows):
                self._lstm_state = None  # another batch size: start afresh
            kwargs = {"state": self._lstm_state, "episode_start": starts}
            actions, self._lstm_state = self.model.predict(policy_obs, deterministic=deterministic, **kwargs)
        else:
            actions, _ = self.model.predict(policy_obs, deterministic=deterministic, **kwargs)
        actions = np.asarray(actions).reshape(len(rows), -1)
        orders = np.stack([self.adapter.to_env(a, row) for a, row in zip(actions, rows, strict=True)])
        return (orders if batched else orders[0]), state

    def policy_action(
        self, observation: np.ndarray, deterministic: bool = True, episode_start: bool = False
    ) -> np.ndarray:
        """The model's own action (in its action mode) for one raw observation, before translation to orders."""
        obs = np.asarray(observation, dtype=np.float32)[None, :]
        policy_obs = self.policy_observation(obs, np.array([episode_start]))
        kwargs: dict[str, Any] = {"action_masks": self.adapter.action_masks()[None, :]} if self.algo.maskable else {}
        if self.algo.recurrent:
            kwargs = {"state": self._lstm_state, "episode_start": np.array([episode_start])}
            action, self._lstm_state = self.model.predict(policy_obs, deterministic=deterministic, **kwargs)
            return np.asarray(action)[0]
        action, _ = self.model.predict(policy_obs, deterministic=deterministic, **kwargs)
        return np.asarray(action)[0]

    def act(self, obs: DecodedObservation, memory: dict[str, Any]) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError("LearnedDispatcher acts through predict() on raw observations")
