"""Train an SB3 dispatch policy on TrayDispatch: vector envs, VecNormalize, validation, checkpoints, resume.

A run directory holds ``model.zip`` + ``vecnormalize.pkl`` + ``config.json`` (the final policy, loadable as
agent ``ALGO:DIR/model.zip``), ``best/`` (lowest validation latency), ``checkpoint/`` (the last one; resume
continues from it, and a crashed or interrupted run keeps it), ``progress.json``, ``evaluations.csv``,
``learning_curve.png``, ``timing.json`` (wall-clock, kept apart from the deterministic outputs), ``tb/``
(TensorBoard, only when tensorboard is installed).
"""

from __future__ import annotations

import contextlib
import importlib.util
import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tqdm import tqdm

from envs.features import FILL_FEATURES, FillFeaturesWrapper
from envs.tray_dispatch import TrayDispatchEnv
from envs.wrappers import wrap_action_mode
from harvestsim.atomic import atomic_write_csv, atomic_write_json, atomic_write_text
from harvestsim.errors import UserInputError
from harvestsim.world import resolve_scenario, scenario_label

from ..evaluation import EvaluationSpec, evaluate
from .algorithms import CONFIG_FILE, MODEL_FILE, NORMALISER_FILE, algorithm
from .config import TRAIN_SEED_BASE, TrainConfig

REFERENCE_AGENTS = ("bfl", "predictive", "predictive:roster")


@dataclass(frozen=True)
class TrainResult:
    out: Path
    model_path: Path
    timesteps: int
    steps_per_s: float
    wall_s: float
    curve_path: Path
    last_validation: dict[str, Any] | None


def _env_factory(cfg: TrainConfig) -> Callable[[], Any]:
    def make() -> Any:
        import torch

        torch.set_num_threads(cfg.torch_threads)  # also in SubprocVecEnv workers
        env = wrap_action_mode(TrayDispatchEnv(**cfg.env_kwargs()), cfg.action_mode)
        return FillFeaturesWrapper(env) if cfg.features == "fill" else env

    return make


def make_vec_env(cfg: TrainConfig) -> Any:
    """VecMonitor over the run's envs (``cfg.vector``: native / sync through the SB3 adapter, or SB3's
    SubprocVecEnv (n_envs > 1) / DummyVecEnv), without normalisation."""
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecMonitor

    if cfg.vector != "sb3":
        from .vector_adapter import make_adapted_vector_env

        return VecMonitor(make_adapted_vector_env(cfg))
    fns = [_env_factory(cfg) for _ in range(cfg.n_envs)]
    venv = SubprocVecEnv(fns) if cfg.n_envs > 1 else DummyVecEnv(fns)
    return VecMonitor(venv)


def build_model(cfg: TrainConfig, venv: Any, tensorboard_dir: Path | None) -> Any:
    """A fresh SB3 model for ``cfg.algo`` with the config's hyper-parameters (CPU)."""
    algo = algorithm(cfg.algo)
    policy_kwargs: dict[str, Any] = {"net_arch": list(cfg.net_arch)}
    policy: Any = "MlpLstmPolicy" if algo.recurrent else "MlpPolicy"
    if cfg.policy_kind == "per-picker":
        from .nets import PerPickerPolicy

        policy = PerPickerPolicy
        policy_kwargs = {
            "net_arch": {"pi": [], "vf": list(cfg.net_arch)},
            "hidden": cfg.picker_hidden,
            "extra_features": len(FILL_FEATURES) if cfg.features == "fill" else 0,
        }
    common = {
        "policy": policy,
        "env": venv,
        "learning_rate": cfg.learning_rate,
        "gamma": cfg.gamma,
        "seed": cfg.seed,
        "device": "cpu",
        "verbose": 0,
        "tensorboard_log": str(tensorboard_dir) if tensorboard_dir else None,
        "policy_kwargs": policy_kwargs,
    }
    if cfg.algo in ("ppo", "maskable-ppo", "recurrent-ppo"):
        extra = {
            "n_steps": cfg.n_steps,
            "batch_size": cfg.batch_size,
            "n_epochs": cfg.n_epochs,
            "ent_coef": cfg.ent_coef,
        }
    elif cfg.algo == "a2c":
        extra = {"n_steps": cfg.n_steps, "ent_coef": cfg.ent_coef}
    else:  # dqn
        extra = {
            "batch_size": cfg.batch_size,
            "buffer_size": min(100_000, max(cfg.timesteps, 1_000)),
            "learning_starts": min(1_000, cfg.timesteps // 4),
            "train_freq": 4,
            "target_update_interval": min(1_000, max(cfg.timesteps // 10, 1)),
            "exploration_fraction": 0.3,
            "exploration_final_eps": 0.05,
        }
    model = algo.sb3_class()(**common, **extra)
    if cfg.algo != "dqn" and cfg.initial_departure_prob > 0:
        bias_towards_default_action(model, cfg.initial_departure_prob)
    return model


def bias_towards_default_action(model: Any, departure_prob: float) -> None:
    """Set the action head's biases so each dimension starts at action 0 with prob. ``1 - departure_prob``.

    SB3 initialises the action head with gain 0.01, so the logits start ≈ the biases: with k choices the
    k - 1 others get bias log(p / ((k - 1)(1 - p))) and action 0 gets 0.
    """
    import torch
    from gymnasium import spaces

    space = model.action_space
    nvec = space.nvec if isinstance(space, spaces.MultiDiscrete) else [space.n]
    bias = []
    for k in nvec:
        others = math.log(departure_prob / ((k - 1) * (1.0 - departure_prob))) if k > 1 else 0.0
        bias += [0.0] + [others] * (int(k) - 1)
    target = model.policy.action_net.bias
    if target.numel() != len(bias):  # a head shared by equal dimensions (agents.learned.nets.SharedHead)
        bias = bias[: target.numel()]
    with torch.no_grad():
        target.copy_(torch.tensor(bias, dtype=target.dtype))


def reference_scores(cfg: TrainConfig) -> dict[str, dict[str, float | None]]:
    """Rule-based agents on the validation seeds, for the learning curve."""
    out = {}
    for name in REFERENCE_AGENTS:
        spec = EvaluationSpec(
            agent=name,
            scenario=resolve_scenario(cfg.scenario),
            obs=cfg.obs,
            obs_kwargs=dict(cfg.obs_kwargs),
            episodes=cfg.eval_episodes,
            seed=cfg.eval_seed,
            episode_s=cfg.episode_s,
            decision_interval_s=cfg.decision_interval_s,
        )
        summary = evaluate(spec, progress=False).summary()
        out[name] = {k: _none_if_nan(summary[k]["mean"]) for k in ("latency_mean_s", "false_dispatches")}
    return out


def train(
    cfg: TrainConfig,
    out: Path,
    resume: bool = False,
    progress: bool = True,
    log: Callable[[str], None] = print,
    callbacks: Sequence[Any] = (),
) -> TrainResult:
    """Train (or resume) one run into ``out``; ``callbacks`` are extra SB3 callbacks (tests use them)."""
    import torch
    from stable_baselines3.common.vec_env import VecNormalize

    from .callbacks import TrainingMonitor, find_checkpoint, save_bundle, save_files

    torch.set_num_threads(cfg.torch_threads)
    out = Path(out)
    checkpoint = find_checkpoint(out) if out.is_dir() else None
    if resume:
        if checkpoint is None:
            raise UserInputError(f"{out} has no checkpoint to resume from (train without --resume first)")
        saved = TrainConfig.from_dict(json.loads((checkpoint / CONFIG_FILE).read_text()))
        differ = saved.differences(cfg)
        if differ:
            detail = ", ".join(f"{k} = {getattr(cfg, k)!r} (run has {getattr(saved, k)!r})" for k in differ)
            raise UserInputError(f"--resume: the options differ from the run in {out}: {detail}")
        state = json.loads((checkpoint / "state.json").read_text())
    elif checkpoint is not None or (out / MODEL_FILE).exists():
        raise UserInputError(
            f"{out} already holds a training run; pass --resume to continue it, or choose another --out"
        )
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / CONFIG_FILE, cfg.to_json())
    tensorboard_dir = out / "tb" if importlib.util.find_spec("tensorboard") else None

    venv = make_vec_env(cfg)
    try:
        if resume:
            venv = VecNormalize.load(str(checkpoint / NORMALISER_FILE), venv)
            model = (
                algorithm(cfg.algo)
                .sb3_class()
                .load(checkpoint / MODEL_FILE, env=venv, device="cpu", tensorboard_log=common_tb(tensorboard_dir))
            )
            history = state["history"]
            log(f"resuming {out} at step {model.num_timesteps}")
        else:
            venv = VecNormalize(venv, norm_obs=cfg.norm_obs, norm_reward=cfg.norm_reward, gamma=cfg.gamma)
            model = build_model(cfg, venv, tensorboard_dir)
            history = {"episodes": [], "evaluations": [], "reference": reference_scores(cfg)}
        # SB3 seeds the vec env with cfg.seed (which would overlap the test seeds 0, 1, ...): re-seed it.
        venv.seed(TRAIN_SEED_BASE + 1000 * cfg.seed + int(model.num_timesteps))
        start_steps = int(model.num_timesteps)
        remaining = cfg.timesteps - start_steps
        title = f"{cfg.algo} ({cfg.action_mode} actions) on {scenario_label(cfg.scenario)} / {cfg.obs}"
        imitate_now = cfg.imitation_timesteps > 0 and "imitation" not in history
        total = cfg.timesteps + (cfg.imitation_timesteps if imitate_now else 0)
        with tqdm(total=total, initial=start_steps, disable=not progress, unit="step", desc=title, leave=False) as pbar:
            monitor = TrainingMonitor(cfg, out, history, pbar, log=pbar.write if progress else log)
            t0 = time.perf_counter()
            if imitate_now:
                run_imitation(cfg, model, venv, monitor, pbar)
            try:
                if remaining > 0:
                    model.learn(
                        remaining, callback=[monitor, *callbacks], reset_num_timesteps=not resume, tb_log_name="run"
                    )
            except KeyboardInterrupt:
                _write_progress(out, history, title)
                log(f"interrupted at step {model.num_timesteps}; the last checkpoint is kept in {out / 'checkpoint'}")
                raise
            wall = time.perf_counter() - t0
            if not history["evaluations"] or history["evaluations"][-1]["timesteps"] != model.num_timesteps:
                monitor.validate()
            save_files(out, model, venv, cfg)
            save_bundle(
                out / "checkpoint", model, venv, cfg, {"timesteps": int(model.num_timesteps), "history": history}
            )
        curve = _write_progress(out, history, title)
        steps = int(model.num_timesteps) - start_steps
        timing: dict[str, Any] = {
            "stopped_by_budget": monitor.stopped_by_budget,
            "timesteps_this_session": steps,
            "wall_s": round(wall, 1),
            "steps_per_s": round(steps / max(wall, 1e-9), 1),
        }
        atomic_write_json(out / "timing.json", timing, indent=1)
        return TrainResult(
            out=out,
            model_path=out / MODEL_FILE,
            timesteps=int(model.num_timesteps),
            steps_per_s=timing["steps_per_s"],
            wall_s=wall,
            curve_path=curve,
            last_validation=history["evaluations"][-1] if history["evaluations"] else None,
        )
    finally:
        _close(venv)


def run_imitation(cfg: TrainConfig, model: Any, venv: Any, monitor: Any, pbar: Any) -> None:
    """DAgger rounds from the privileged oracle before RL; validated (so ``best/`` may hold the imitation
    policy), checkpointed, and the vec env re-seeded so RL's episodes stay deterministic."""
    from .imitation import imitate

    monitor.init_callback(model)
    rows = imitate(model, venv, cfg, deadline=monitor.deadline, log=monitor.log, pbar=pbar)
    monitor.history["imitation"] = rows
    monitor.validate()
    monitor.checkpoint()  # a run stopped during RL resumes after the imitation, not before it
    venv.seed(TRAIN_SEED_BASE + 1000 * cfg.seed + 500 + len(rows))


def common_tb(tensorboard_dir: Path | None) -> str | None:
    return str(tensorboard_dir) if tensorboard_dir else None


def _write_progress(out: Path, history: dict[str, Any], title: str) -> Path:
    """progress.json, evaluations.csv and learning_curve.png from the history so far."""
    from .curves import plot_learning_curve

    atomic_write_json(out / "progress.json", history, indent=1)
    rows = history["evaluations"]
    if rows:
        atomic_write_csv(out / "evaluations.csv", rows, list(rows[0]))
    return plot_learning_curve(history, out / "learning_curve.png", title)


def _close(venv: Any) -> None:
    """Close the vec env; after Ctrl-C the subprocess workers may already be gone."""
    with contextlib.suppress(EOFError, BrokenPipeError, ConnectionError, OSError):
        venv.close()


def _none_if_nan(value: float) -> float | None:
    return None if value != value else float(value)
