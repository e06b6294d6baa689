"""`harvestsim train` options beyond one run: ``--config FILE`` (e.g. tune's best.json) and ``--seeds K`` on any
execution backend (``--backend``, ``--ray-address``, ``--jobs``)."""

from __future__ import annotations

import argparse
import json
from dataclasses import fields, replace
from pathlib import Path
from typing import Any

from harvestsim.errors import UserInputError

from .backend_options import add_backend_options, execution_from_args
from .options import positive_int


def add_train_extras(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", type=Path, default=None,
                        help="JSON of training-config fields (e.g. best.json from `harvestsim tune`); its values "
                             "replace the options'")
    parser.add_argument("--seeds", type=positive_int, default=1,
                        help="train K runs, seeds --seed .. --seed+K-1, into OUT/seed-S (one job each)")
    add_backend_options(parser)


def config_from_file(path: Path, cfg: Any) -> Any:
    """``cfg`` with the fields of the JSON file at ``path`` (unknown or bad fields: one line naming them)."""
    from agents.learned.config import TrainConfig

    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise UserInputError(f"--config {path}: not valid JSON ({exc.msg}, line {exc.lineno})") from None
    if not isinstance(data, dict):
        raise UserInputError(f"--config {path}: expected a JSON object of training-config fields")
    known = {f.name for f in fields(TrainConfig)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise UserInputError(f"--config {path}: unknown field {unknown[0]!r} (allowed: {', '.join(sorted(known))})")
    if "net_arch" in data and isinstance(data["net_arch"], list):
        data["net_arch"] = tuple(data["net_arch"])
    try:
        return replace(cfg, **data)
    except TypeError as exc:
        raise UserInputError(f"--config {path}: {exc}") from None


def run_seeds(args: argparse.Namespace, cfg: Any) -> int:
    """``--seeds K`` (K > 1): the K runs over the chosen backend, then a one-line summary per seed."""
    from agents.learned.multi_seed import SUMMARY_FILE, train_seeds

    if args.resume:
        raise UserInputError("--resume applies to one run; with --seeds, rerun the same command to resume")
    execution = execution_from_args(args)
    summary = train_seeds(cfg, args.out, args.seeds, execution, progress=not args.no_progress)
    for row in summary["seeds"]:
        print(f"seed {row['seed']}: {row['timesteps']} steps, validation latency {row['latency_mean_s']} s"
              f"{' (already trained)' if row['reused'] else ''} -> {row['run']}")
    mean, std = summary["latency_mean_s"], summary["latency_std_s"]
    if mean is not None:
        print(f"mean validation latency over {args.seeds} seeds: {mean:.1f} s" + (f" (sd {std:.1f})" if std else ""))
    print(f"wrote {Path(args.out) / SUMMARY_FILE}")
    return 0
