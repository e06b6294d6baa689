"""Dataset-level steps shared by the commands: perceive many videos, pool labelled rows, calibrate, score."""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from harvestsim.dataset import find_videos, load_video
from harvestsim.errors import DatasetError, UserInputError

from .attributes import attributes_of
from .calibration import THRESHOLD_RULES, Calibration, fit_calibration
from .classifiers import FrameClassifier, TemporalClassifier
from .mcm import ATTRIBUTE_SETS, ThresholdClassifier
from .metrics import BinaryMetrics, binary_metrics
from .pipeline import PipelineConfig, VideoPerception, run_pipeline


def perceive_directory(root: str | Path, config: PipelineConfig, progress: bool = True) -> list[VideoPerception]:
    """Features (no FL) for every video under ``root``."""
    dirs = find_videos(root)
    if not dirs:
        raise DatasetError(f"{root}: no labelled videos (directories with labels.json) found")
    return [run_pipeline(load_video(d), config, progress=progress) for d in dirs]


@dataclass(frozen=True)
class PooledRows:
    """Detected, flow-bearing rows of many videos: descriptors (n, D) and ground-truth classes (n,)."""

    descriptors: np.ndarray
    labels: np.ndarray


def pool(results: list[VideoPerception], labelled_only: bool = True) -> PooledRows:
    d = np.concatenate([r.descriptors.reshape(-1, r.descriptors.shape[-1]) for r in results])
    y = np.concatenate([r.gt_class.ravel() for r in results])
    det = np.concatenate([r.detected.ravel() for r in results])
    keep = det & np.isfinite(d[:, 0])
    if labelled_only:
        keep &= y >= 0
    return PooledRows(d[keep], y[keep])


def calibrate(results: list[VideoPerception], form: str, rule: str = "midpoint", seed: int = 0) -> Calibration:
    rows = pool(results)
    labels = rows.labels if rows.labels.size and np.unique(rows.labels).size == 2 else None
    return fit_calibration(attributes_of(rows.descriptors, form), form, labels, rule=rule, seed=seed)


def label_with(results: list[VideoPerception], classifier) -> list[VideoPerception]:
    """FL + BFL for each result from a threshold/frame classifier over attributes or descriptors."""
    out = []
    for r in results:
        if isinstance(classifier, ThresholdClassifier):
            inputs = attributes_of(r.descriptors, classifier.calibration.form)
        else:
            inputs = r.descriptors
        fl = classifier.predict(inputs.reshape(-1, inputs.shape[-1])).reshape(r.fl.shape)
        fl[~r.detected] = -1
        out.append(r.with_labels(fl))
    return out


def label_temporal(results: list[VideoPerception], model: TemporalClassifier) -> list[VideoPerception]:
    out = []
    for r in results:
        fl = np.stack([model.predict(r.descriptors[:, j]) for j in range(r.fl.shape[1])], axis=1).astype(np.int8)
        fl[~r.detected] = -1
        out.append(r.with_labels(fl))
    return out


@dataclass(frozen=True)
class Score:
    fl: BinaryMetrics
    bfl: BinaryMetrics


def score(results: list[VideoPerception]) -> Score:
    gt = np.concatenate([r.gt_class.ravel() for r in results])
    return Score(binary_metrics(gt, np.concatenate([r.fl.ravel() for r in results])),
                 binary_metrics(gt, np.concatenate([r.bfl.ravel() for r in results])))


def choose_rule(calib_results: list[VideoPerception], form: str, seed: int = 0) -> dict[str, float]:
    """Two-fold validation over the calibration videos (even/odd index): mean FL accuracy of the proposed set
    per threshold rule. The caller picks the best; the test set is never used."""
    folds = [calib_results[0::2], calib_results[1::2]]
    acc: dict[str, float] = {}
    for rule in THRESHOLD_RULES:
        vals = []
        for a, b in ((0, 1), (1, 0)):
            if not folds[a] or not folds[b]:
                continue
            try:
                cal = calibrate(folds[a], form, rule, seed)
            except Exception:  # a fold without usable rows cannot vote
                continue
            vals.append(score(label_with(folds[b], ThresholdClassifier(cal, "proposed"))).fl.accuracy)
        acc[rule] = float(np.nanmean(vals)) if vals else float("nan")
    return acc


def evaluate_all(calib: list[VideoPerception], test: list[VideoPerception], calibration: Calibration,
                 seed: int = 0) -> dict[str, tuple[Score, list[VideoPerception]]]:
    """Table III rows: the four threshold sets and the learned classifiers (trained on ``calib``)."""
    out: dict[str, tuple[Score, list[VideoPerception]]] = {}
    for name in ATTRIBUTE_SETS:
        labelled = label_with(test, ThresholdClassifier(calibration, name))
        out[name] = (score(labelled), labelled)
    rows = pool(calib)
    try:
        for kind in ("logreg", "gboost"):
            labelled = label_with(test, FrameClassifier(kind, seed).fit(rows.descriptors, rows.labels))
            out[kind] = (score(labelled), labelled)
        streams = [r.descriptors[:, j] for r in calib for j in range(r.fl.shape[1])]
        labels = [np.where(r.detected[:, j], r.gt_class[:, j], -1) for r in calib for j in range(r.fl.shape[1])]
        labelled = label_temporal(test, TemporalClassifier(seed=seed).fit(streams, labels))
        out["gru"] = (score(labelled), labelled)
    except UserInputError as exc:  # too few detected frames: the report says so instead of failing
        warnings.warn(f"learned classifiers skipped: {exc}", stacklevel=2)
    return out


def evaluate_activity_model(root: str | Path, config: PipelineConfig, model, progress: bool = True,
                            ) -> tuple[Score, list[VideoPerception]]:
    """The window activity classifier (e.g. the shipped default) run in the pipeline on every video under ``root``:
    it needs the pipeline's per-frame flow, posture and box features, not only the paper's descriptors."""
    labelled = [run_pipeline(load_video(d), config, classifier=model, progress=progress) for d in find_videos(root)]
    return score(labelled), labelled


__all__ = ["PooledRows", "Score", "calibrate", "choose_rule", "evaluate_activity_model", "evaluate_all", "label_with",
           "perceive_directory", "pool", "score"]
