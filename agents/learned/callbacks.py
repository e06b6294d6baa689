"""Training-time callback: episode log, periodic validation (mean latency), best model, last checkpoint."""

from __future__ import annotations

import math
import os
import shutil
import time
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from envs.tray_dispatch import TrayDispatchEnv
from harvestsim.atomic import atomic_write_json, atomic_write_text

from ..evaluation import run_episode
from .algorithms import CONFIG_FILE, MODEL_FILE, NORMALISER_FILE
from .config import TrainConfig
from .policy import LearnedDispatcher, ObsNormaliser

CHECKPOINT_DIR = "checkpoint"
BEST_DIR = "best"
STATE_FILE = "state.json"


def save_bundle(directory: Path, model: Any, vecnorm: Any, cfg: TrainConfig, state: dict | None = None) -> None:
    """Write model + VecNormalize stats + config (+ state) into ``directory`` as one atomic swap."""
    parent, name = directory.parent, directory.name
    tmp, old = parent / f".{name}.tmp", parent / f".{name}.old"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    save_files(tmp, model, vecnorm, cfg)
    if state is not None:
        atomic_write_json(tmp / STATE_FILE, state, indent=1)
    if directory.exists():
        shutil.rmtree(old, ignore_errors=True)
        os.replace(directory, old)
    os.replace(tmp, directory)
    shutil.rmtree(old, ignore_errors=True)


def save_files(directory: Path, model: Any, vecnorm: Any, cfg: TrainConfig) -> None:
    """model.zip, vecnormalize.pkl and config.json in ``directory``, each written atomically."""
    model_tmp, norm_tmp = directory / f".{MODEL_FILE}.tmp", directory / f".{NORMALISER_FILE}.tmp"
    with model_tmp.open("wb") as fh:
        model.save(fh)
    os.replace(model_tmp, directory / MODEL_FILE)
    vecnorm.save(norm_tmp)
    os.replace(norm_tmp, directory / NORMALISER_FILE)
    atomic_write_text(directory / CONFIG_FILE, cfg.to_json())


def find_checkpoint(out: Path) -> Path | None:
    """The run's last complete checkpoint (also one left mid-swap by a crash), or None."""
    for candidate in (out / CHECKPOINT_DIR, out / f".{CHECKPOINT_DIR}.old"):
        if (candidate / STATE_FILE).is_file() and (candidate / MODEL_FILE).is_file():
            return candidate
    return None


def validation_scores(agent: Any, env: TrayDispatchEnv, seed: int, episodes: int) -> dict[str, float]:
    """Mean episode metrics of ``agent`` over seeds ``seed .. seed + episodes - 1`` (latency NaN-aware)."""
    runs = [run_episode(env, agent, seed + k) for k in range(episodes)]
    keys = ("latency_mean_s", "latency_p95_s", "false_dispatches", "open_calls", "picker_efficiency")
    out = {}
    for key in keys:
        values = np.array([r[key] for r in runs], dtype=float)
        out[key] = float(np.nanmean(values)) if np.isfinite(values).any() else math.nan
    return out


class TrainingMonitor(BaseCallback):
    """Logs finished episodes, validates every ``eval_every`` steps, keeps the best and the last checkpoint."""

    def __init__(self, cfg: TrainConfig, out: Path, history: dict[str, Any], pbar: Any, log: Any) -> None:
        super().__init__(verbose=0)
        self.cfg, self.out, self.history, self.pbar, self.log = cfg, out, history, pbar, log
        self.eval_env = TrayDispatchEnv(**cfg.env_kwargs())
        self._next_eval = self._next_ckpt = 0
        # The budget counts from here: imitation rounds before RL (agents.learned.imitation) spend it too.
        self.deadline = time.monotonic() + 60.0 * cfg.max_minutes if cfg.max_minutes > 0 else math.inf
        self.stopped_by_budget = False

    def _on_training_start(self) -> None:
        n = self.num_timesteps
        self._next_eval = (n // self.cfg.eval_every + 1) * self.cfg.eval_every
        self._next_ckpt = (n // self.cfg.checkpoint_every + 1) * self.cfg.checkpoint_every

    def _on_step(self) -> bool:
        for info in self.locals.get("infos", ()):
            if "episode" in info:
                metrics = info.get("episode_metrics", {})
                self.history["episodes"].append(
                    {
                        "timesteps": int(self.num_timesteps),
                        "return": float(info["episode"]["r"]),
                        "latency_mean_s": _finite(metrics.get("latency_mean_s")),
                        "false_dispatches": _finite(metrics.get("false_dispatches")),
                    }
                )
        self.pbar.update(self.training_env.num_envs)
        if self.num_timesteps >= self._next_eval:
            self._next_eval += self.cfg.eval_every
            self.validate()
        if self.num_timesteps >= self._next_ckpt:
            self._next_ckpt += self.cfg.checkpoint_every
            self.checkpoint()
        if time.monotonic() > self.deadline:
            self.stopped_by_budget = True
            self.log(f"step {self.num_timesteps}: the {self.cfg.max_minutes:g}-minute budget is spent; stopping")
            return False
        return True

    def validate(self) -> dict[str, float]:
        """Score the current policy on the validation seeds; save it as ``best/`` when its latency is lowest."""
        vecnorm = self.model.get_vec_normalize_env()
        normaliser = ObsNormaliser.from_vec_normalize(vecnorm) if vecnorm is not None else None
        agent = LearnedDispatcher(
            self.eval_env, self.model, self.cfg.algo, self.cfg.action_mode, normaliser, self.cfg.features
        )
        scores = validation_scores(agent, self.eval_env, self.cfg.eval_seed, self.cfg.eval_episodes)
        scores["timesteps"] = int(self.num_timesteps)
        self.history["evaluations"].append({k: _finite(v) for k, v in scores.items()})
        if getattr(self.model, "_logger", None) is not None:  # not before learn() (after imitation rounds)
            for key in ("latency_mean_s", "false_dispatches"):
                self.logger.record(f"eval/{key}", scores[key])
        latency = scores["latency_mean_s"] if math.isfinite(scores["latency_mean_s"]) else math.inf
        best = self.history.get("best_latency_mean_s")
        if best is None or latency < best:
            self.history["best_latency_mean_s"] = latency if math.isfinite(latency) else None
            self.history["best_timesteps"] = int(self.num_timesteps)
            save_bundle(self.out / BEST_DIR, self.model, vecnorm, self.cfg)
        self.log(
            f"step {self.num_timesteps}: validation latency {scores['latency_mean_s']:.1f} s, "
            f"false dispatches {scores['false_dispatches']:.1f}"
        )
        return scores

    def checkpoint(self) -> None:
        state = {"timesteps": int(self.num_timesteps), "history": self.history}
        save_bundle(self.out / CHECKPOINT_DIR, self.model, self.model.get_vec_normalize_env(), self.cfg, state)


def _finite(value: Any) -> float | None:
    """JSON-safe number: None for missing / NaN / inf."""
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None
