"""`harvestsim perceive VIDEO`: features CSV, activity timeline (CSV, JSON summary, PNG), annotated MP4 and, with
labels, metrics for one labelled video (or each video under a dataset folder) or for a plain video file (MP4/AVI
of real footage, any size and frame rate, no labels needed)."""

from __future__ import annotations

import argparse
from pathlib import Path

from .options import add_detector_options, detector_spec, non_negative_float, positive_float


def register(sub) -> None:
    p = sub.add_parser("perceive", help="run the perception pipeline on a video: features, annotated MP4, metrics",
                       description=__doc__)
    p.add_argument("video_dir", type=Path, metavar="VIDEO",
                   help="a plain video file (MP4/AVI, no labels), a labelled-video directory or a folder of them")
    add_detector_options(p)
    p.add_argument("--classifier", default="temporal",
                   help="FL classifier: temporal (the shipped window classifier: sub-activity, P/NP; default), "
                        "clips (the same fitted on paper-preset clips: short clips, frequent switches), paper (the "
                        "calibration's thresholds; needs --calibration), or a model file from "
                        "`harvestsim activity train`")
    p.add_argument("--calibration", type=Path, default=None,
                   help="calibration JSON from `harvestsim calibrate` (for --classifier paper)")
    p.add_argument("--attribute-set", default="proposed", choices=["proposed", "i", "ii", "iii"],
                   help="attributes the FL thresholds use (default: proposed)")
    p.add_argument("--attributes", default=None, choices=["normalised", "paper"],
                   help="attribute form; must match the calibration's (default: the calibration's, else normalised)")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument("--fps", type=positive_float, default=None,
                   help="plain video: frame rate to use instead of the file's (when it records none or a wrong one)")
    p.add_argument("--plate", type=Path, default=None,
                   help="plain video: an image of the empty scene from the same camera for the background detector "
                        "(default: the median of frames sampled across the clip)")
    p.add_argument("--plate-at", type=non_negative_float, default=None, metavar="SECONDS",
                   help="plain video: use the frame at this time of the clip as the empty-scene plate")
    p.add_argument("--no-video", action="store_true", help="skip the annotated MP4")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from harvestsim.atomic import check_writable_dir
    from harvestsim.dataset import find_videos, load_video
    from harvestsim.errors import DatasetError, UserInputError
    from perception.attributes import DEFAULT_FORM
    from perception.calibration import load_calibration
    from perception.perceive import perceive
    from perception.pipeline import PipelineConfig

    cal = load_calibration(args.calibration, expected_form=args.attributes) if args.calibration else None
    form = cal.form if cal is not None else (args.attributes or DEFAULT_FORM)
    config = PipelineConfig(detector=detector_spec(args), attribute_form=form)
    if _is_plain(args.video_dir):
        return _run_plain(args, config, cal)
    if args.fps is not None or args.plate is not None or args.plate_at is not None:
        raise UserInputError("--fps, --plate and --plate-at are for plain video files; a labelled video has its own")
    dirs = find_videos(args.video_dir)
    if not dirs:
        raise DatasetError(f"{args.video_dir}: no labelled video (labels.json) found (for footage without labels, "
                           "pass the video file itself)")
    check_writable_dir(args.out)
    for d in dirs:
        video = load_video(d)
        out = args.out if len(dirs) == 1 else args.out / d.relative_to(args.video_dir)
        res = perceive(video, out, config, cal, args.attribute_set, not args.no_video, not args.no_progress,
                       classifier=args.classifier)
        r = res.result
        print(f"{d}: {len(r.records)} track-frames, detection rate {100 * r.detected.mean():.1f}% "
              f"({config.detector} detector, {form} attributes)")
        print(f"  features: {res.features_csv}")
        print(f"  timeline: {res.timeline_csv} ({res.timeline_png.name}, {res.summary_json.name})")
        if res.video is not None:
            print(f"  annotated video: {res.video}")
        if res.fl_metrics is None:
            print("  no activity labels in this video: metrics skipped")
        else:
            for name, m in (("FL ", res.fl_metrics), ("BFL", res.bfl_metrics)):
                print(f"  {name} ACC {100 * m.accuracy:.2f}%  TNR {100 * m.tnr:.2f}%  TPR {100 * m.tpr:.2f}%  "
                      f"(n={m.n}, missing={m.n_missing}; positive = picking)")
            print(f"  metrics: {res.metrics_json}")
            if r.gt_activity is not None:
                from perception.activity.scores import fl_confusion, format_confusion

                conf = fl_confusion(r.gt_activity, r.fl, r.mor_height)
                print(format_confusion(conf, f"  FL per sub-activity and MOR height ({args.classifier} classifier):"))
    return 0


def _is_plain(path: Path) -> bool:
    """A plain video file (or a missing path that names one), not a labelled-video directory."""
    from harvestsim.dataset import PLAIN_VIDEO_SUFFIXES

    return path.is_file() or (not path.exists() and path.suffix.lower() in PLAIN_VIDEO_SUFFIXES)


def _run_plain(args: argparse.Namespace, config, cal) -> int:
    """Real footage: probe the file, check the output folder, run the pipeline with no ground truth."""
    from harvestsim.atomic import check_writable_dir
    from harvestsim.dataset import open_plain_video
    from harvestsim.errors import UserInputError
    from perception.activity.default import make_classifier
    from perception.perceive import perceive

    make_classifier(args.classifier, cal, args.attribute_set)  # a bad --classifier / missing calibration: fail now
    config.detector.check()
    if config.detector.name == "oracle":
        raise UserInputError(f"{args.video_dir}: the oracle detector needs ground-truth masks; a plain video has "
                             "none (use --detector background)")
    video = open_plain_video(args.video_dir, fps=args.fps, plate=args.plate, plate_at_s=args.plate_at,
                             progress=not args.no_progress)
    check_writable_dir(args.out)
    lab = video.labels
    print(f"{video.video_path}: {lab.width}x{lab.height} @ {lab.fps:g} fps, {lab.n_frames} frames "
          f"({video.duration_s:.1f} s); no labels: perceiving with the {config.detector} detector and the "
          f"{args.classifier} classifier")
    if config.detector.name == "background":
        hint = "" if video.plate_path or video.plate_at_s is not None else \
            " (people who stand still for most of the clip fade into it: give --plate or --plate-at)"
        print(f"  empty-scene reference: {video.plate_source}{hint}")
    res = perceive(video, args.out, config, cal, args.attribute_set, not args.no_video, not args.no_progress,
                   classifier=args.classifier)
    import json

    summary = json.loads(res.summary_json.read_text())
    share = summary["fl_picking_share"]
    print(f"  {summary['n_tracks']} tracks in {summary['frames_with_a_track']} of {lab.n_frames} frames; FL picking "
          f"share {'-' if share is None else f'{100 * share:.1f}%'}; {res.seconds:.1f} s "
          f"({lab.n_frames / res.seconds:.1f} frames/s)")
    print(f"  timeline: {res.timeline_csv}")
    print(f"  timeline plot: {res.timeline_png}")
    print(f"  summary: {res.summary_json}")
    print(f"  features: {res.features_csv}")
    if res.video is not None:
        print(f"  annotated video: {res.video}")
    return 0
