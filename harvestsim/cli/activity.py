"""`harvestsim activity train --out MODEL.joblib`: render library-like sessions, perceive them, fit the temporal
activity classifier and print its FL scores on held-out sessions. `harvestsim activity train-clips`: the same
method fitted on paper-preset clips (the shipped `clips` model), scored on held-out mixed clips."""

from __future__ import annotations

import argparse
from pathlib import Path

from harvestsim.errors import UserInputError

from .options import non_negative_float, non_negative_int, positive_float, positive_int


def register(sub) -> None:
    parser = sub.add_parser("activity", help="train the temporal activity classifier (sub-activity, P/NP)",
                            description="The temporal (window) activity classifier used by library builds and "
                            "`perceive` by default.")
    act = parser.add_subparsers(dest="activity_command", required=True, metavar="ACTION")
    p = act.add_parser("train", help="render world-driven sessions, perceive them, fit and score the classifier",
                       description=__doc__)
    p.add_argument("--out", type=Path, required=True, help="model to write (joblib; a .json sidecar beside it)")
    p.add_argument("--sessions", type=positive_int, default=24,
                   help="sessions to fit on (default 24: 2 looks x 3 start distances x 4 sizes)")
    p.add_argument("--test-sessions", type=non_negative_int, default=6,
                   help="sessions held out for scoring, other world seeds (default 6; 0 = none)")
    p.add_argument("--library-sessions", type=non_negative_int, default=24,
                   help="extra fit sessions filmed as the default library is (polytunnel 640x480, 10 fps; "
                        "default 24)")
    p.add_argument("--manual-sessions", type=non_negative_int, default=0,
                   help="extra fit sessions filmed without robots, the crew carrying its own trays (default 0)")
    p.add_argument("--manual-test-sessions", type=non_negative_int, default=0,
                   help="extra held-out sessions without robots (default 0)")
    p.add_argument("--minutes", type=positive_float, default=4.0, help="minutes per session (default 4)")
    p.add_argument("--seed", type=non_negative_int, default=100, help="first session's world seed (default 100)")
    p.add_argument("--looks", default="polytunnel,orchard", help="comma-separated looks (default both)")
    p.add_argument("--size", default="640x480,320x240,160x120,640x480",
                   help="render sizes WIDTHxHEIGHT, comma-separated; one listed twice gets twice the sessions "
                        "(default 640x480,320x240,160x120,640x480: the library's size weighs double)")
    p.add_argument("--fps", default="10", help="render frame rates, comma-separated (default 10); sessions count "
                   "through looks x starts x sizes x frame rates")
    p.add_argument("--starts", default="4,12,20",
                   help="metres from the camera the pickers start within, cycled: near / mid / far (default 4,12,20)")
    p.add_argument("--fast-s", type=non_negative_float, default=0.5,
                   help="seconds of the switch-detecting fast means (default 0.5, as shipped; 0 = none)")
    p.add_argument("--conditions", default="1,2",
                   help="light, camera and weather challenges (lighting drift, flicker, motion blur, sensor noise, "
                        "camera shake, wind, shadows) times these, comma-separated, each in [0, 3] (1 = the "
                        "default look, 0 = none). Several: the slowest digit of the fit sessions, cycled in the "
                        "library-like and held-out ones (default 1,2, as shipped: half of those doubled)")
    _add_weighting(p, "pnp", "P and NP halves, as in the shipped model")
    p.add_argument("--threshold", type=_threshold, default="cv",
                   help="P(picking) threshold: a number in (0, 1), cv (best out-of-fold balanced accuracy, 3 folds "
                        "by session; default, as shipped) or cv-pick-idle (out-of-fold picking and idle accuracies "
                        "equal)")
    p.add_argument("--np-threshold", type=_np_threshold, default=0.1,
                   help="NP only when P(picking) <= this; between it and --threshold a frame is undecided (FL "
                        "missing, no BFL vote). Default 0.1, as shipped: chosen by dispatch latency on the held-out "
                        "sessions (python -m benchmarks.undecided); none = no undecided band")
    p.add_argument("--max-iter", type=positive_int, default=200,
                   help="boosting rounds of the estimator (default 200, as shipped)")
    p.add_argument("--max-leaf-nodes", type=positive_int, default=16,
                   help="leaves per boosted tree, at least 2 (default 16, as shipped)")
    _add_fit_options(p, "sessions are rendered", "sessions")
    p.set_defaults(handler=run_train)
    c = act.add_parser("train-clips", help="draw paper-preset clips, perceive them, fit and score the classifier",
                       description="Fit the temporal classifier on paper-preset picking / unloading / mixed clips "
                       "(world seeds FIRST .. FIRST + SEEDS - 1) and score it on the mixed clips of the next "
                       "TEST_SEEDS seeds; the shipped `clips` model is this command's defaults.")
    c.add_argument("--out", type=Path, required=True, help="model to write (joblib; a .json sidecar beside it)")
    c.add_argument("--first-seed", type=non_negative_int, default=1000,
                   help="first clip set's seed (default 1000; reproduce-paper draws seed 0)")
    c.add_argument("--seeds", type=positive_int, default=32, help="clip sets to fit on (default 32)")
    c.add_argument("--test-seeds", type=non_negative_int, default=4, help="held-out mixed clip sets (default 4)")
    c.add_argument("--datasets", default="mixed",
                   help="comma-separated paper-preset sets to fit on: mixed, picking, unloading (default mixed)")
    c.add_argument("--fast-s", type=non_negative_float, default=0.5,
                   help="seconds of the switch-detecting fast means (default 0.5; 0 = the default model's features)")
    _add_weighting(c, "pnp", "P and NP halves, as in the shipped clips model")
    _add_fit_options(c, "clip sets are drawn", "clips")
    c.set_defaults(handler=run_train_clips)


def _add_fit_options(parser, what: str, subdir: str) -> None:
    """The options both trainings share (``_fit`` reads them)."""
    parser.add_argument("--detector", default="background", help="ODM: background (default) or oracle")
    parser.add_argument("--model-seed", type=non_negative_int, default=0, help="estimator seed (default 0)")
    parser.add_argument("--data", type=Path, default=None,
                        help=f"where {what} and reused (default: the cache's activity/{subdir})")
    parser.add_argument("--cache-dir", type=Path, default=None,
                        help="cache directory (default $HARVESTSIM_CACHE_DIR)")
    parser.add_argument("--jobs", type=positive_int, default=None,
                        help="worker processes (default: cores, at most 4)")
    parser.add_argument("--no-progress", action="store_true")


def _add_weighting(parser, default: str, why: str) -> None:
    # checked by the training spec (perception.activity.weighting.WEIGHTINGS): importing it here would load
    # perception for every command's --help
    parser.add_argument("--weighting", default=default,
                        help=f"how the fit weighs the sub-activities: subactivity or pnp (default {default}: {why})")


def _threshold(text: str) -> float | str:
    try:
        return float(text)
    except ValueError:
        return text  # a rule name, checked by the training spec


def _np_threshold(text: str) -> float | None:
    """``none`` or a number in (0, 1) (the training spec checks it against the threshold rule's range)."""
    if text.strip().lower() == "none":
        return None
    value = positive_float(text)
    if value >= 1:
        raise argparse.ArgumentTypeError(f"must be none or a number in (0, 1), got {text!r}")
    return value


def _sizes(text: str) -> tuple[tuple[int, int], ...]:
    try:
        return tuple((int(w), int(h)) for w, h in (part.lower().split("x") for part in text.split(",")))
    except ValueError:
        raise UserInputError(f"--size {text!r}: expected WIDTHxHEIGHT[,WIDTHxHEIGHT...], e.g. 640x480") from None


def _floats(option: str, text: str) -> tuple[float, ...]:
    try:
        return tuple(float(v) for v in text.split(","))
    except ValueError:
        raise UserInputError(f"{option} {text!r}: expected comma-separated numbers") from None


def _fit(args: argparse.Namespace, make_spec, subdir: str, train):
    """What both trainings share: check the detector and outputs, build the spec (a bad value: one line), render
    and perceive under ``--data`` (default: the cache's ``activity/SUBDIR``), fit, save; (spec, report, path)."""
    from harvestsim.atomic import check_writable_dir, check_writable_file
    from harvestsim.errors import ConfigError
    from harvestsim.parallel import default_jobs
    from perception.library import cache_root

    if args.detector not in ("background", "oracle"):
        raise UserInputError(f"--detector {args.detector!r}: activity training supports background or oracle")
    try:
        spec = make_spec()
    except ConfigError as exc:
        raise UserInputError(str(exc)) from None
    data = args.data or cache_root(args.cache_dir) / "activity" / subdir
    check_writable_file(args.out)  # before anything is rendered and perceived
    check_writable_dir(data)
    jobs = default_jobs() if args.jobs is None else args.jobs
    report = train(spec, data, seed=args.model_seed, jobs=jobs, progress=not args.no_progress)
    return spec, report, report.model.save(args.out)


def run_train(args: argparse.Namespace) -> int:
    from perception.activity.scores import format_confusion
    from perception.activity.training import TrainingSpec, train_activity_model
    from perception.activity.windows import WindowConfig

    looks = tuple(s.strip() for s in args.looks.split(",") if s.strip())
    _, report, path = _fit(args, lambda: TrainingSpec(
        sessions=args.sessions, minutes=args.minutes, seed=args.seed, looks=looks, test_sessions=args.test_sessions,
        sizes=_sizes(args.size), fps_values=_floats("--fps", args.fps), starts=_floats("--starts", args.starts),
        detector=args.detector, manual_sessions=args.manual_sessions, manual_test_sessions=args.manual_test_sessions,
        library_sessions=args.library_sessions, window=WindowConfig(fast_s=args.fast_s), weighting=args.weighting,
        threshold=args.threshold, np_threshold=args.np_threshold, max_iter=args.max_iter,
        max_leaf_nodes=args.max_leaf_nodes, conditions=_floats("--conditions", args.conditions)), "sessions",
        train_activity_model)
    print(f"fitted on {len(report.fit_sessions)} sessions, held out {len(report.test_sessions)} "
          f"({', '.join(report.test_sessions)})")
    if report.test_sessions:
        print(format_confusion(report.test_score, "FL on held-out sessions (temporal classifier):"))
    _print_fit(report, path)
    return 0


def run_train_clips(args: argparse.Namespace) -> int:
    from perception.activity.clips import ClipTrainingSpec, train_clip_model
    from perception.activity.scores import format_confusion
    from perception.activity.windows import WindowConfig

    spec, report, path = _fit(args, lambda: ClipTrainingSpec(
        first_seed=args.first_seed, seeds=args.seeds, test_seeds=args.test_seeds,
        datasets=tuple(d.strip() for d in args.datasets.split(",") if d.strip()), detector=args.detector,
        window=WindowConfig(fast_s=args.fast_s), weighting=args.weighting), "clips", train_clip_model)
    print(f"fitted on {len(report.fit_sessions)} {'/'.join(spec.datasets)} clips of seeds {spec.fit_seeds[0]}-"
          f"{spec.fit_seeds[-1]}, held out {len(report.test_sessions)} mixed clips")
    if report.test_sessions:
        conf = report.test_score
        print(format_confusion(conf, "FL on held-out mixed clips (temporal classifier):"))
        print(f"held-out mixed clips: FL accuracy {100 * conf.accuracy:.1f} %")
    _print_fit(report, path)
    return 0


def _print_fit(report, path: Path) -> None:
    m = report.model
    cv = m.metadata.get("threshold_cv_balanced_accuracy")
    rule = m.metadata.get("threshold_rule", f"where the {m.weighting} weighting of the fit puts the decision")
    how = f"{rule}; out-of-fold balanced accuracy {100 * cv:.1f} %" if cv is not None and cv == cv else rule
    print(f"FL rule: P when P(picking) > {m.threshold:g} ({how}); fit sessions: balanced accuracy "
          f"{100 * report.fit_score.balanced_accuracy:.1f} %")
    print(f"model: {path} (+ {path.with_suffix('.json').name})")
