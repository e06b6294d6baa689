"""``reproduce-paper``: calibrate on the picking + unloading sets, evaluate on the mixed set, write the report."""

from __future__ import annotations

import json
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from harvestsim.errors import DatasetError

from .activity.default import load_activity_model
from .activity.lag import centred_lag_s, with_fixed_lag
from .attributes import attributes_of
from .calibration import Calibration
from .evaluation import (
    Score,
    calibrate,
    choose_rule,
    evaluate_activity_model,
    evaluate_all,
    perceive_directory,
    pool,
    score,
)
from .mcm import ThresholdClassifier
from .pipeline import PipelineConfig
from .report import figure_kde, figure_timelines, table_i, table_ii, table_iii, table_votes, write_markdown

SUBSETS = ("picking", "unloading", "mixed")


@dataclass(frozen=True)
class PaperResult:
    calibration: Calibration
    rule_validation: dict[str, float]
    scores: dict[str, Score]
    report: Path
    figures: tuple[Path, ...]
    calibration_path: Path
    results_json: Path


def ensure_dataset(data: Path | None, out_dir: Path, seed: int) -> Path:
    """Use ``data`` (must hold picking/unloading/mixed) or generate the paper-preset dataset under ``out_dir``."""
    if data is not None:
        missing = [s for s in SUBSETS if not (data / s).is_dir()]
        if missing:
            raise DatasetError(f"{data}: missing dataset folder(s) {', '.join(missing)} (need {', '.join(SUBSETS)})")
        return data
    target = out_dir / "data"
    if all((target / s).is_dir() for s in SUBSETS) and (target / "summary.json").exists():  # written last
        return target
    from harvestsim.video.datasets import generate_paper_dataset  # the renderer is only needed when generating

    partial = out_dir / "data.partial"  # drawn apart, then renamed: no half-drawn or stale clips under data/
    shutil.rmtree(partial, ignore_errors=True)
    generate_paper_dataset(partial, seed=seed)
    if target.exists():
        shutil.rmtree(target)  # an older or interrupted draw of ours (no summary.json)
    partial.rename(target)
    return target


def clip_model_note(model, seed: int | None) -> str:
    """Which clip sets the ``clips`` model was fitted on, and whether this set (drawn with ``seed``) was one."""
    fitted = [int(s) for s in model.metadata.get("training_data", {}).get("fit_seeds", [])]
    where = f"seeds {fitted[0]}-{fitted[-1]}" if fitted else "unrecorded seeds"
    line = (f"- The `clips` activity model (`--classifier clips`) was fitted on paper-preset clips of {where} "
            f"(`harvestsim activity train-clips`)")
    if seed is None:
        return line + "; this data was given with `--data`, so check it is none of them."
    if seed in fitted:
        return line + f"; **this set (seed {seed}) is one of them, so its row is no test**."
    return line + f"; this set is seed {seed}, never fitted on."


def reproduce_paper(out_dir: Path, data: Path | None = None, config: PipelineConfig | None = None,
                    seed: int = 0, progress: bool = True) -> PaperResult:
    cfg = config or PipelineConfig()
    out_dir = Path(out_dir)
    root = ensure_dataset(None if data is None else Path(data), out_dir, seed)
    calib = perceive_directory(root / "picking", cfg, progress) + perceive_directory(root / "unloading", cfg, progress)
    # the mixed set is perceived once, with the shipped window classifier (the env's default perception, fitted on
    # library-like sessions only); the threshold and learned rows relabel the same descriptors
    model = load_activity_model()
    activity_score, test = evaluate_activity_model(root / "mixed", cfg, model, progress)
    form = cfg.attribute_form
    validation = choose_rule(calib, form, seed)
    finite = {r: v for r, v in validation.items() if np.isfinite(v)}
    rule = max(finite, key=finite.__getitem__) if finite else "midpoint"
    cal = calibrate(calib, form, rule, seed)
    cal_path = cal.save(out_dir / "calibration.json")
    evaluated = evaluate_all(calib, test, cal, seed)
    evaluated["activity"] = (activity_score, test)
    lagged = [with_fixed_lag(r, centred_lag_s(model.window)) for r in test]  # how much is the causal lag
    evaluated["activity-lag"] = (score(lagged), lagged)
    clip_model = load_activity_model("clips")  # the same method fitted on other seeds' paper-preset clips
    evaluated["activity-clips"] = evaluate_activity_model(root / "mixed", cfg, clip_model, progress)
    scores = {k: v[0] for k, v in evaluated.items()}
    rows = pool(calib)
    figs = (
        figure_kde(cal, attributes_of(rows.descriptors, form), rows.labels, out_dir / "fig5_kde.png"),
        figure_timelines(evaluated["proposed"][1], out_dir / "fig6_timelines.png"),
    )
    n_test_frames = sum(int(r.gt_class.size) for r in test)
    detected = sum(int(r.detected.sum()) for r in test)
    sections = [
        "# Reproduction of the seed paper's perception evaluation",
        f"- Data: `{root}` ({len(calib)} calibration videos: picking + unloading; {len(test)} mixed test videos,"
        f" {n_test_frames} picker-frames, {detected} with a matched detection).",
        f"- Detector: `{cfg.detector}`; flow: `{cfg.flow.method}` on MOR crops (working height "
        f"{cfg.flow.working_height or 'full'} px); attributes: `{form}` form.",
        f"- Threshold rule chosen by 2-fold validation on the calibration videos: **{rule}** "
        f"(validation FL accuracy: {', '.join(f'{k} {100 * v:.1f}%' for k, v in validation.items())}).",
        "- Positive class: **Picking (P)**. TPR = P frames labelled P; TNR = NP frames labelled NP. Frames without"
        " a matched detection or without flow (each track's first frame) are excluded and counted below.",
        "- The paper's numbers come from its own videos and camera; ours from this dataset. No tuning toward them.",
        clip_model_note(clip_model, None if data is not None else seed),
        "## Table I — silhouette of 1-D K-means per attribute",
        table_i(cal),
        "## Table II — k=2 cluster centres per class",
        table_ii(cal),
        "## Table III — FL classification on the mixed set (%)",
        table_iii(scores),
        f"Frames scored (proposed): {scores['proposed'].fl.n}; excluded (no detection / no flow): "
        f"{scores['proposed'].fl.n_missing}.",
        *(f"- Calibration note: {n}" for n in cal.notes),
        "## Where the proposed rule goes wrong — mixed set, per sub-activity (%)",
        "Share of the scored frames called P, and share on the P side of each attribute's threshold (a frame is P"
        " when most attributes vote P).",
        table_votes(ThresholdClassifier(cal, "proposed"), test),
        "## Figures",
        "![Fig. 5](fig5_kde.png)",
        "![Fig. 6](fig6_timelines.png)",
    ]
    comparison = None
    if cfg.detector.weights:  # the ODM's downstream effect: maskrcnn vs background vs oracle on the same split
        from .detector_comparison import compare_detectors, comparison_table

        comparison = compare_detectors(root, cfg, seed, progress, {cfg.detector.name: scores["proposed"]})
        sections += ["## Detectors compared — proposed FL thresholds, each detector calibrated on its own features",
                     f"Mask R-CNN weights: `{cfg.detector.weights}`. Rates in %, positive class = picking.",
                     comparison_table(comparison)]
    report = write_markdown(out_dir / "report.md", sections)
    results = {
        "detector": cfg.detector.name, "detector_spec": cfg.detector.to_dict(), "attribute_form": form,
        "threshold_rule": rule, "rule_validation": validation,
        "scores": {k: {"fl": v.fl.as_dict(), "bfl": v.bfl.as_dict()} for k, v in scores.items()},
    }
    if comparison is not None:
        results["weights"] = cfg.detector.weights
        results["detector_comparison"] = {k: {"fl": v.fl.as_dict(), "bfl": v.bfl.as_dict()}
                                          for k, v in comparison.items()}
    from harvestsim.dataset.writer import write_json_atomic

    res_path = write_json_atomic(out_dir / "results.json", json.loads(json.dumps(results, default=float)))
    return PaperResult(cal, validation, scores, report, figs, cal_path, res_path)
