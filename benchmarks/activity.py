"""FL per sub-activity for the paper classifier and the temporal one, on held-out world-driven sessions, and how
much each loses on another look, resolution and frame rate than it was fitted on.

Protocol: both classifiers are fitted on polytunnel sessions at 640x480 / 10 fps (world seeds ``seed + k``) and
tested on held-out sessions (seeds ``seed + 1000 + k``) rendered as polytunnel 640x480 / 10 fps (the base), orchard,
320x240, 160x120 and 25 fps, and under other light and camera conditions: ``harsh`` doubles the lighting drift,
flicker, motion blur, sensor noise, camera shake, wind and shadows (``CONDITION_CHALLENGES``), ``calm`` switches
them off. The paper classifier is the threshold rule (proposed set) calibrated twice: on the
paper-preset picking + unloading clips (what the library used before) and on the same fit sessions. The temporal
classifier is ``ActivityClassifier`` fitted on the fit sessions' window rows with the shipped recipe's settings
(``TrainingSpec().fit_params()``), scored twice: with its threshold chosen on the fit sessions (the recipe's ``cv``
rule) and at 0.5, the decision point its sample weights define (a threshold chosen on one look is fitted to that
look; the row at 0.5 isolates what the features and trees carry over). Transfer drop = base balanced accuracy
minus the variant's, in points; the share of labelled frames each scores (detected, and decided where a model
leaves frames undecided) is printed beside it. The shipped default model (``harvestsim activity train``: both
looks, three sizes, other world seeds; these held-out seeds were held out there too) is scored on the same sessions,
for reference.
Last, the renderer check: with oracle masks, near pickers' per-frame motion
statistics for picking against idle (``perception.motion_check``: medians, AUC, overlap per statistic).

Run: .venv/bin/python -m benchmarks.activity [--out runs/activity] [--sessions 4 --test-sessions 2 --minutes 3]
Sessions are rendered once under --data (default: the cache's activity/sessions) and reused by later runs.
"""

from __future__ import annotations

import argparse
import copy
import sys
import time
from dataclasses import replace
from pathlib import Path

# This file is named like a package module: keep its folder off the import path.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

import numpy as np  # noqa: E402

from harvestsim.atomic import atomic_write_json, atomic_write_text  # noqa: E402
from perception.activity.model import PICKING_CODE  # noqa: E402
from perception.activity.scores import SUBACTIVITY_NAMES, FlConfusion, fl_confusion, format_confusion  # noqa: E402
from perception.activity.training import (  # noqa: E402
    SessionRows,
    TrainingSpec,
    build_sessions,
    confusion_of,
    fit_on,
)
from perception.attributes import attributes_of  # noqa: E402

VARIANTS: dict[str, dict] = {  # held-out test sets: what differs from the fitted polytunnel 640x480 / 10 fps
    "base": {},
    "orchard": {"looks": ("orchard",)},
    "320x240": {"sizes": ((320, 240),)},
    "160x120": {"sizes": ((160, 120),)},
    "25fps": {"fps_values": (25.0,)},
    "harsh": {"conditions": 2.0},  # light, camera and weather challenges doubled (CONDITION_CHALLENGES)
    "calm": {"conditions": 0.0},  # the same challenges off: steady light, no noise, blur, shake, wind or shadows
}
TRANSFER_VARIANTS = ("orchard", "320x240", "160x120", "25fps")  # what issue 12's transfer target names


TEMPORAL_AT_HALF = "temporal, threshold 0.5"


def _paper_fl(sessions: list[SessionRows], calibration) -> FlConfusion:
    from perception.mcm import ThresholdClassifier

    clf = ThresholdClassifier(calibration, "proposed")
    fls, gts, hs = [], [], []
    for s in sessions:
        attrs = attributes_of(s.descriptors, calibration.form)
        fl = clf.predict(attrs.reshape(-1, attrs.shape[-1])).reshape(s.detected.shape)
        fl[~s.detected] = -1
        fls.append(fl.ravel())
        gts.append(s.gt_activity.ravel())
        hs.append(s.mor_height.ravel())
    return fl_confusion(np.concatenate(gts), np.concatenate(fls), np.concatenate(hs))


def _session_calibration(sessions: list[SessionRows]):
    from perception.attributes import DEFAULT_FORM
    from perception.calibration import fit_calibration

    x = np.concatenate([attributes_of(s.descriptors[s.detected], DEFAULT_FORM) for s in sessions])
    y = np.concatenate([(s.gt_activity[s.detected] == PICKING_CODE).astype(np.int8) for s in sessions])
    ok = np.isfinite(x).all(axis=1)
    return fit_calibration(x[ok], DEFAULT_FORM, y[ok])


def _paper_preset_calibration(progress: bool):
    from perception.default_library import DefaultLibrarySpec, default_calibration
    from perception.library import cache_root

    return default_calibration(DefaultLibrarySpec(), cache_root(), progress)


def _motion_check(data: Path, clips: int, progress: bool) -> tuple[str, dict]:
    from harvestsim.activity import Activity
    from perception import motion_check as mc

    dirs = mc.render_probe_clips(data / "probe-near", n_clips=clips, seconds=40.0, seed=0)
    rows = mc.perceive_oracle(dirs, progress=progress)
    sep = {band: mc.separation(rows, band, Activity.PICKING, Activity.IDLE) for band, _, _ in mc.HEIGHT_BANDS}
    return mc.format_report(rows), sep


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=Path("runs/activity"), help="CSV / JSON folder")
    ap.add_argument("--data", type=Path, default=None, help="rendered sessions (default: cache activity/sessions)")
    ap.add_argument("--sessions", type=int, default=4, help="fit sessions (polytunnel 640x480 10 fps)")
    ap.add_argument("--test-sessions", type=int, default=2, help="held-out sessions per test variant")
    ap.add_argument("--minutes", type=float, default=3.0, help="minutes per session")
    ap.add_argument("--seed", type=int, default=100, help="first world seed")
    ap.add_argument("--variants", default=",".join(VARIANTS), help=f"test variants (of {', '.join(VARIANTS)})")
    ap.add_argument("--probe-clips", type=int, default=2, help="near-picker oracle clips for the renderer check")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--no-paper-preset", action="store_true", help="skip the paper-preset calibration")
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args()
    from perception.library import cache_root

    progress = not args.no_progress
    data = args.data or cache_root() / "activity" / "sessions"
    variants = [v.strip() for v in args.variants.split(",") if v.strip()]
    unknown = [v for v in variants if v not in VARIANTS]
    if unknown:
        ap.error(f"unknown --variants {unknown} (allowed: {', '.join(VARIANTS)})")
    t0 = time.perf_counter()
    base = TrainingSpec(sessions=args.sessions, test_sessions=args.test_sessions, minutes=args.minutes,
                        seed=args.seed, looks=("polytunnel",))
    fit_specs, _ = base.split()
    tests = {v: replace(base, **VARIANTS[v]).split()[1] for v in variants}
    all_specs = [*fit_specs, *(s for specs in tests.values() for s in specs)]
    rows = build_sessions(all_specs, data, window=base.window, jobs=args.jobs, progress=progress)
    by_name = {s.name: r for s, r in zip(all_specs, rows, strict=True)}
    fit_rows = [by_name[s.name] for s in fit_specs]
    model = fit_on(fit_rows, 0, base.window, **base.fit_params())  # the shipped recipe, on the base sessions only
    at_half = copy.copy(model)  # the same trees, P when P(picking) > 0.5
    at_half.threshold = 0.5
    calibrations = {"paper (fit-session calibration)": _session_calibration(fit_rows)}
    if not args.no_paper_preset:
        calibrations = {"paper (paper-preset calibration)": _paper_preset_calibration(progress), **calibrations}
    from perception.activity.default import load_activity_model

    shipped = load_activity_model()  # fitted on other sessions (both looks, three sizes): not a transfer test
    if shipped.window != base.window:
        ap.error(f"the shipped model's windows {shipped.window.to_dict()} are not the recipe's {base.window.to_dict()}")
    results: dict[str, dict[str, FlConfusion]] = {}
    for v, specs in tests.items():
        test_rows = [by_name[s.name] for s in specs]
        results[v] = {"temporal": confusion_of(test_rows, model), TEMPORAL_AT_HALF: confusion_of(test_rows, at_half),
                      "temporal (shipped default model)": confusion_of(test_rows, shipped)}
        for name, cal in calibrations.items():
            results[v][name] = _paper_fl(test_rows, cal)
    report, sep = _motion_check(data, args.probe_clips, progress) if args.probe_clips > 0 else ("", {})
    elapsed = time.perf_counter() - t0

    print(f"fit: {len(fit_specs)} polytunnel 640x480 10 fps sessions x {args.minutes:g} min; "
          f"held out: {args.test_sessions} sessions per variant (other world seeds)\n")
    if "base" in results:
        for clf, conf in results["base"].items():
            print(format_confusion(conf, f"[base held-out] {clf}"), end="\n\n")
    clfs = list(next(iter(results.values())))
    print(f"{'balanced accuracy %':<36}" + "".join(f"{v:>10}" for v in results))
    for clf in clfs:
        line = f"{clf:<36}" + "".join(f"{100 * results[v][clf].balanced_accuracy:>10.1f}" for v in results)
        print(line)
    print(f"\n{'scored % (detected and decided)':<36}" + "".join(f"{v:>10}" for v in results))
    for clf in clfs:  # a model with an undecided band scores fewer frames: its accuracy is over those
        print(f"{clf:<36}" + "".join(f"{100 * results[v][clf].scored_share:>10.1f}" for v in results))
    if "base" in results:
        print(f"\n{'transfer drop (points, base - variant)':<36}" + "".join(f"{v:>10}" for v in results if
                                                                          v != "base"))
        for clf in clfs:
            b = results["base"][clf].balanced_accuracy
            print(f"{clf:<36}" + "".join(f"{100 * (b - results[v][clf].balanced_accuracy):>10.1f}"
                                         for v in results if v != "base"))
    if "base" in results:
        for clf in ("temporal", TEMPORAL_AT_HALF):
            t = results["base"][clf]
            drops = [100 * (t.balanced_accuracy - results[v][clf].balanced_accuracy) for v in results
                     if v in TRANSFER_VARIANTS]
            checks = [("idle called NP >= 85 %", t.per_activity["idle"].accuracy >= 0.85),
                      ("picking called P >= 85 %", t.per_activity["picking"].accuracy >= 0.85),
                      ("walking / transport called NP >= 90 %",
                       all(not t.per_activity[a].scored or t.per_activity[a].accuracy >= 0.90
                           for a in ("walking", "transport"))),
                      ("balanced accuracy >= 0.85", t.balanced_accuracy >= 0.85),
                      (f"every transfer drop ({', '.join(TRANSFER_VARIANTS)}) <= 5 points",
                       bool(drops) and max(drops) <= 5.0)]
            chosen = "" if clf == TEMPORAL_AT_HALF else f" (threshold {model.threshold:.3f}, chosen on the fit)"
            print(f"\nissue 12 targets, {clf}{chosen} on held-out sessions: "
                  + "; ".join(f"{name}: {'yes' if ok else 'NO'}" for name, ok in checks))
    if report:
        print("\nrenderer check, oracle masks, near-picker probe clips (per-frame statistics, MOR h/s):")
        print(report)
    print(f"\n({elapsed:.0f} s)")

    args.out.mkdir(parents=True, exist_ok=True)
    lines = ["variant,classifier,subactivity,scored,called_p,accuracy,balanced_accuracy"]
    for v, per in results.items():
        for clf, conf in per.items():
            for a in SUBACTIVITY_NAMES:
                c = conf.per_activity[a]
                lines.append(f"{v},{clf},{a},{c.scored},{c.called_p:.4f},{c.accuracy:.4f},"
                             f"{conf.balanced_accuracy:.4f}")
    atomic_write_text(args.out / "activity.csv", "\n".join(lines).replace("nan", "") + "\n")
    atomic_write_json(args.out / "activity.json", _strict({
        "protocol": {"fit": [s.name for s in fit_specs], "held_out": {v: [s.name for s in specs] for v, specs in
                                                                      tests.items()}},
        "results": {v: {clf: conf.as_dict() for clf, conf in per.items()} for v, per in results.items()},
        "renderer_check_picking_vs_idle": sep, "seconds": elapsed}))
    print(f"wrote {args.out / 'activity.csv'} and {args.out / 'activity.json'}")


def _strict(value):
    if isinstance(value, dict):
        return {k: _strict(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_strict(v) for v in value]
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value


if __name__ == "__main__":
    main()
