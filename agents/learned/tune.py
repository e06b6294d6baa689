"""``harvestsim tune``: PPO hyper-parameter search with Ray Tune and the ASHA scheduler.

Every trial is an ordinary training run (:func:`agents.learned.training.train`) of the base config with the
trial's learning rate, rollout length, gamma, entropy coefficient and network width; it reports its validation
latency after each validation, with the run's checkpoint, so ASHA stops poor trials early and Tune keeps the
checkpoints under ``OUT/tune`` (its ``storage_path``). The best trial's full config goes to ``OUT/best.json``:
``harvestsim train --config OUT/best.json --out DIR`` trains it again (same seed, same result).
"""

from __future__ import annotations

import json
import math
import os
import shutil
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from harvestsim.atomic import atomic_write_json, atomic_write_text
from harvestsim.errors import UserInputError

from .config import TrainConfig

METRIC = "latency_mean_s"  # validation latency (lower is better)
BEST_FILE = "best.json"
DEFAULT_SPACE: dict[str, tuple[Any, ...]] = {  # hyper-parameter -> (kind, arguments)
    "learning_rate": ("loguniform", 1e-4, 1e-3),
    "n_steps": ("choice", 128, 256, 512),
    "gamma": ("choice", 0.98, 0.99, 0.995),
    "ent_coef": ("choice", 0.0, 0.001, 0.01),
    "net_size": ("choice", 64, 128),  # net_arch = (size, size)
}


@dataclass(frozen=True)
class TuneSpec:
    """What to search: ``trials`` samples of ``space`` on the base config, ASHA over its validations."""

    trials: int = 4
    space: tuple[tuple[str, tuple[Any, ...]], ...] = tuple(DEFAULT_SPACE.items())
    grace_period: int = 1  # validations a trial gets before ASHA may stop it
    reduction_factor: int = 2


def trial_config(base: TrainConfig, params: dict[str, Any]) -> TrainConfig:
    """The base config with a trial's hyper-parameters (batch size capped at the rollout)."""
    changes = {k: v for k, v in params.items() if k != "net_size"}
    if "net_size" in params:
        changes["net_arch"] = (int(params["net_size"]), int(params["net_size"]))
    if "n_steps" in changes:
        changes["n_steps"] = int(changes["n_steps"])
    cfg = replace(base, **changes)
    return replace(cfg, batch_size=min(cfg.batch_size, cfg.n_steps * cfg.n_envs))


def _param_space(spec: TuneSpec) -> dict[str, Any]:
    from ray import tune

    out = {}
    for name, (kind, *values) in spec.space:
        if name != "net_size" and name not in TrainConfig.__dataclass_fields__:
            raise UserInputError(f"tune search space: unknown hyper-parameter {name!r}")
        if kind == "loguniform":
            out[name] = tune.loguniform(*values)
        elif kind == "choice":
            out[name] = tune.choice(list(values))
        else:
            raise UserInputError(f"tune search space {name!r}: kind {kind!r} (allowed: loguniform, choice)")
    return out


def _reporter(run: Path, eval_every: int, worst: float) -> Any:
    """An SB3 callback reporting each validation (read from the checkpoint just written) to Tune; a validation
    with no tray collected reports ``worst`` (the shift length: no latency can be longer)."""
    from ray import tune
    from stable_baselines3.common.callbacks import BaseCallback

    from .callbacks import find_checkpoint

    class TuneReport(BaseCallback):
        def __init__(self) -> None:
            super().__init__(verbose=0)
            self._reported = 0

        def _on_step(self) -> bool:
            if self.num_timesteps // eval_every > self._reported:
                self._reported = self.num_timesteps // eval_every
                checkpoint = find_checkpoint(run)
                state = json.loads((checkpoint / "state.json").read_text())
                evaluation = state["history"]["evaluations"][-1]
                latency = evaluation[METRIC]
                tune.report({METRIC: worst if latency is None or not math.isfinite(latency) else latency,
                             "timesteps": evaluation["timesteps"]},
                            checkpoint=tune.Checkpoint.from_directory(str(checkpoint)))
            return True

    return TuneReport()


def _trainable(params: dict[str, Any], base: dict[str, Any]) -> None:
    """One trial (runs in a Ray actor): train the trial's config, reporting every validation."""
    from ray import tune

    from .training import train

    cfg = trial_config(TrainConfig.from_dict(base), params)
    run = Path(tune.get_context().get_trial_dir()) / "run"
    restored = tune.get_checkpoint()
    if restored is not None:  # the trial is resumed (Tuner.restore): continue from its last checkpoint
        with restored.as_directory() as folder:
            shutil.rmtree(run / "checkpoint", ignore_errors=True)
            shutil.copytree(folder, run / "checkpoint")
    train(cfg, run, resume=restored is not None, progress=False, log=lambda _msg: None,
          callbacks=[_reporter(run, cfg.eval_every, cfg.episode_s)])


def tune_ppo(base: TrainConfig, out: Path, spec: TuneSpec = TuneSpec(), progress: bool = True) -> dict[str, Any]:
    """Run the search into ``out/tune`` on the Ray this process is connected to (else Tune starts a local one);
    write ``out/best.json`` (the best trial's config), ``out/trials.csv`` and ``out/tune.json``."""
    from ray import tune
    from ray.tune.schedulers import ASHAScheduler

    if base.algo not in ("ppo", "maskable-ppo"):
        raise UserInputError(f"tune searches PPO hyper-parameters: --algo ppo or maskable-ppo (got {base.algo!r})")
    base = replace(base, checkpoint_every=base.eval_every, max_minutes=0.0)  # a checkpoint with every report
    validations = max(1, base.timesteps // base.eval_every)
    out = Path(out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    os.environ.setdefault("TUNE_WARN_EXCESSIVE_EXPERIMENT_CHECKPOINT_SYNC_THRESHOLD_S", "0")  # short trials: quiet
    scheduler = ASHAScheduler(time_attr="training_iteration", max_t=validations, grace_period=spec.grace_period,
                              reduction_factor=spec.reduction_factor)
    trainable = tune.with_parameters(_trainable, base=json.loads(base.to_json()))
    tuner = tune.Tuner(
        tune.with_resources(trainable, {"cpu": 1}),
        param_space=_param_space(spec),
        tune_config=tune.TuneConfig(metric=METRIC, mode="min", scheduler=scheduler, num_samples=spec.trials),
        run_config=tune.RunConfig(name="tune", storage_path=str(out), verbose=1 if progress else 0,
                                  checkpoint_config=tune.CheckpointConfig(num_to_keep=1),
                                  failure_config=tune.FailureConfig(max_failures=2)),
    )
    results = tuner.fit()
    errors = [str(r.error).strip().splitlines()[-1] for r in results if r.error is not None]
    finished = [r for r in results if r.error is None and r.metrics and METRIC in r.metrics]
    if not finished:
        raise UserInputError(f"tune: no trial finished ({errors[0] if errors else 'no results'})")
    best = min(finished, key=lambda r: r.metrics[METRIC])
    best_cfg = trial_config(base, {k: best.config[k] for k in best.config})
    atomic_write_text(out / BEST_FILE, best_cfg.to_json())
    rows = [{**{k: r.config[k] for k in sorted(r.config)}, METRIC: r.metrics.get(METRIC),
             "validations": r.metrics.get("training_iteration"), "error": r.error is not None} for r in results]
    columns = list(rows[0])
    lines = [",".join(columns)] + [",".join("" if row[c] is None else str(row[c]) for c in columns) for row in rows]
    atomic_write_text(out / "trials.csv", "\n".join(lines) + "\n")
    summary = {"best": {**best.config, METRIC: best.metrics[METRIC]}, "trials": rows, "errors": errors,
               "storage": str(out / "tune")}
    atomic_write_json(out / "tune.json", summary, indent=1)
    return summary
