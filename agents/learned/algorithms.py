"""The supported SB3 algorithms by CLI name, their action modes, and model-file checks (no torch import here)."""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from harvestsim.errors import UserInputError


@dataclass(frozen=True)
class Algorithm:
    """One trainable algorithm: where its SB3 class lives and which action modes it can drive."""

    name: str
    module: str
    class_name: str
    action_modes: tuple[str, ...]  # the first is the default
    maskable: bool = False
    recurrent: bool = False

    def sb3_class(self) -> Any:
        import importlib

        return getattr(importlib.import_module(self.module), self.class_name)


ALGORITHMS: dict[str, Algorithm] = {
    "ppo": Algorithm("ppo", "stable_baselines3", "PPO", ("call", "residual", "dispatch")),
    "a2c": Algorithm("a2c", "stable_baselines3", "A2C", ("call", "residual", "dispatch")),
    "maskable-ppo": Algorithm(
        "maskable-ppo", "sb3_contrib", "MaskablePPO", ("call", "residual", "dispatch"), maskable=True
    ),
    "dqn": Algorithm("dqn", "stable_baselines3", "DQN", ("discrete",)),
    # An LSTM actor-critic (sb3-contrib): perception is partially observable, memory may help.
    "recurrent-ppo": Algorithm(
        "recurrent-ppo", "sb3_contrib", "RecurrentPPO", ("call", "residual", "dispatch"), recurrent=True
    ),
}
# How training steps its envs (``--vector``): the first is the default.
VECTOR_BACKENDS: dict[str, str] = {
    "native": "TrayDispatchVectorEnv: all envs as arrays in this process (envs.vector), through an SB3 adapter",
    "sb3": "SB3 SubprocVecEnv (n_envs > 1) or DummyVecEnv of single envs",
    "sync": "gymnasium SyncVectorEnv of single envs through the SB3 adapter (the native path's reference)",
}
MODEL_FILE = "model.zip"
NORMALISER_FILE = "vecnormalize.pkl"
CONFIG_FILE = "config.json"


def algorithm(name: str) -> Algorithm:
    if name not in ALGORITHMS:
        raise UserInputError(f"unknown algorithm {name!r} (allowed: {', '.join(ALGORITHMS)})")
    return ALGORITHMS[name]


def resolve_model_path(path: str | Path) -> Path:
    """A model file, or a run directory holding ``model.zip``."""
    p = Path(path)
    return p / MODEL_FILE if p.is_dir() else p


def check_model_path(algo: str, path: str | Path) -> Path:
    """Raise UserInputError unless ``path`` is a readable SB3 model saved for ``algo``; return the file."""
    p = resolve_model_path(path)
    if not str(path):
        raise UserInputError(f"agent {algo}:PATH needs a model path, e.g. {algo}:runs/NAME/{MODEL_FILE}")
    if not p.is_file():
        raise UserInputError(f"{algo} model file {p} does not exist")
    try:
        with zipfile.ZipFile(p) as zf:
            names = set(zf.namelist())
    except (zipfile.BadZipFile, OSError) as exc:
        raise UserInputError(f"{p} is not a stable-baselines3 model file ({exc})") from None
    if not {"data", "policy.pth"} <= names:
        raise UserInputError(f"{p} is not a stable-baselines3 model file (no data/policy.pth inside)")
    config = read_run_config(p.parent)
    trained = config.get("algo") if config else None
    if trained is not None and trained != algo:
        raise UserInputError(f"{p} was trained with {trained}; load it as agent {trained}:{path}")
    return p


def read_run_config(directory: Path) -> dict[str, Any] | None:
    """The training config saved beside a model, or None when there is none (a model trained elsewhere)."""
    path = directory / CONFIG_FILE
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise UserInputError(f"{path} is not a readable training config ({exc})") from None
