"""``harvestsim train --seeds K``: K training runs (seeds seed .. seed + K - 1), one job each, on any backend.

Each run is an ordinary run folder ``OUT/seed-S`` written by the worker itself (models are large: they come
back as files, not as task results); ``OUT/seeds.json`` summarises them. Rerunning the same command skips the
finished seeds and resumes the interrupted ones from their last checkpoint.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from harvestsim.atomic import atomic_write_json
from harvestsim.errors import UserInputError
from harvestsim.parallel import SERIAL, Execution, run_jobs

from .algorithms import CONFIG_FILE, MODEL_FILE
from .config import TrainConfig

SUMMARY_FILE = "seeds.json"


def seed_dir(out: Path, seed: int) -> Path:
    return Path(out) / f"seed-{seed}"


def _state(cfg: TrainConfig, run: Path) -> str:
    """``done`` (model and timing written for this config), ``resume`` (a checkpoint of it) or ``new``."""
    from .callbacks import find_checkpoint

    saved = run / CONFIG_FILE
    if saved.is_file():
        old = TrainConfig.from_dict(json.loads(saved.read_text()))
        differ = old.differences(cfg, ignore=("max_minutes",))
        if differ:
            raise UserInputError(f"{run} holds a run with other options ({', '.join(differ)}); choose another --out")
    if (run / MODEL_FILE).is_file() and (run / "timing.json").is_file():
        return "done"
    return "resume" if find_checkpoint(run) is not None else "new"


def train_one(cfg: TrainConfig, run: str) -> dict[str, Any]:
    """One seed's run (a job): trains, resumes or reuses ``run``; returns its final validation and timesteps."""
    from .training import train

    path = Path(run)
    state = _state(cfg, path)
    if state != "done":
        train(cfg, path, resume=state == "resume", progress=False, log=lambda _msg: None)
    progress = json.loads((path / "progress.json").read_text())
    last = progress["evaluations"][-1] if progress["evaluations"] else {}
    steps = last.get("timesteps")
    return {"seed": cfg.seed, "run": str(path), "timesteps": None if steps is None else int(steps),
            "latency_mean_s": last.get("latency_mean_s"), "false_dispatches": last.get("false_dispatches"),
            "reused": state == "done"}


def train_seeds(cfg: TrainConfig, out: Path, seeds: int, execution: Execution = SERIAL, progress: bool = True
                ) -> dict[str, Any]:
    """Train seeds ``cfg.seed .. cfg.seed + seeds - 1`` into ``out/seed-S``; writes and returns the summary."""
    out = Path(out)
    cfgs = [replace(cfg, seed=cfg.seed + k) for k in range(seeds)]
    for c in cfgs:  # a folder holding other options fails now, not after the other seeds trained
        _state(c, seed_dir(out, c.seed))
    out.mkdir(parents=True, exist_ok=True)
    rows = run_jobs(train_one, [(c, str(seed_dir(out, c.seed))) for c in cfgs], desc=f"train {cfg.algo} seeds",
                    progress=progress, unit="run", backend=execution)
    latencies = np.array([math.nan if r["latency_mean_s"] is None else r["latency_mean_s"] for r in rows])
    finite = latencies[np.isfinite(latencies)]
    summary = {"config": json.loads(cfg.to_json()), "seeds": rows,
               "latency_mean_s": float(finite.mean()) if finite.size else None,
               "latency_std_s": float(finite.std(ddof=1)) if finite.size > 1 else None}
    atomic_write_json(out / SUMMARY_FILE, summary, indent=1)
    return summary
