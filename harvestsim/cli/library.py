"""`harvestsim library build|info|export-default`: perceive labelled videos once and cache their label streams for
replay; export-default regenerates the default streams shipped in the package."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from harvestsim.atomic import check_writable_dir, check_writable_file
from harvestsim.errors import UserInputError

from .backend_options import add_backend_options, execution_from_args
from .options import add_detector_options, detector_spec, library_name, positive_int


def add_library_arguments(parser: argparse.ArgumentParser) -> None:
    """Options naming a clip library, its cache and the detector it is built with (shared with `evaluate`,
    `benchmark`, `train`: they build the default library when it is missing)."""
    parser.add_argument("--library", type=library_name, default="default",
                        help="library name (default: the embedded default library)")
    parser.add_argument(
        "--cache-dir",
        type=Path,
        default=None,
        help="cache directory (default $HARVESTSIM_CACHE_DIR, else $XDG_CACHE_HOME/harvestsim)",
    )
    add_detector_options(parser)


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "library",
        help="build or list the clip library used by the replay source",
        description="Build or list clip libraries (perceived label streams of labelled videos).",
    )
    lib_sub = parser.add_subparsers(dest="library_command", required=True, metavar="ACTION")
    build = lib_sub.add_parser(
        "build",
        help="run the pipeline over labelled videos and cache the streams",
        description="Perceive every video not cached yet (resumable) and write the manifest. "
        "Without --videos, builds the embedded default library.",
    )
    build.add_argument("--videos", type=Path, default=None, help="directory of labelled videos (see docs)")
    build.add_argument(
        "--calibration",
        type=Path,
        default=None,
        help="calibration JSON from `harvestsim calibrate` (default: the paper-preset calibration)",
    )
    add_library_arguments(build)
    build.add_argument("--classifier", default="temporal",
                       help="FL classifier for --videos: temporal (the shipped window classifier, default), clips "
                            "(fitted on paper-preset clips), paper (the calibration's thresholds) or a model from "
                            "`harvestsim activity train`; the default library always uses temporal")
    build.add_argument("--jobs", type=positive_int, default=None, help="worker processes (default: cores, at most 4)")
    add_backend_options(build, jobs=False)
    build.add_argument("--no-progress", action="store_true")
    build.set_defaults(handler=run_build)
    info = lib_sub.add_parser("info", help="list the cached libraries", description="List cached clip libraries.")
    info.add_argument("--cache-dir", type=Path, default=None)
    info.set_defaults(handler=run_info)
    export = lib_sub.add_parser(
        "export-default",
        help="regenerate the shipped default streams from the built default library",
        description="Build (or reuse) the default library in the cache and write its per-frame streams, recipe and "
        "calibration to the package's shipped file (perception/data/default_streams.npz + .json). With --check, "
        "only report whether the shipped file matches today's code (exit 1 when stale).",
    )
    export.add_argument("--out", type=Path, default=None,
                        help="streams file to write (.npz; the .json goes beside it; default: the shipped file)")
    export.add_argument("--cache-dir", type=Path, default=None, help="cache directory (default as for `build`)")
    export.add_argument("--jobs", type=positive_int, default=None, help="worker processes (default: cores, at most 4)")
    export.add_argument("--check", action="store_true", help="only check the shipped file against today's code")
    export.add_argument("--fresh", action="store_true",
                        help="build everything in a new temporary cache (minutes) instead of reusing the cache")
    export.add_argument("--no-progress", action="store_true")
    export.set_defaults(handler=run_export_default)


def run_build(args: argparse.Namespace) -> int:
    from harvestsim.dataset import find_videos
    from harvestsim.parallel import default_jobs
    from perception.default_library import DefaultLibrarySpec, default_calibration, ensure_default_library
    from perception.library import build_library, cache_root

    detector = detector_spec(args)
    progress = not args.no_progress
    check_writable_dir(cache_root(args.cache_dir))  # the cache the library is written to, before any video
    if args.jobs is not None and args.jobs < 1:
        raise UserInputError(f"--jobs must be >= 1 (got {args.jobs})")
    execution = execution_from_args(args, default=default_jobs())
    if args.videos is None:
        if args.calibration is not None:
            raise UserInputError("--calibration applies to --videos; the default library brings its own")
        if args.classifier != "temporal":
            raise UserInputError("--classifier applies to --videos; the default library uses the temporal one")
        report = ensure_default_library(
            DefaultLibrarySpec(detector=detector), args.cache_dir, progress, name=args.library, jobs=args.jobs,
            execution=execution,
        )
    else:
        if not args.videos.is_dir():
            raise UserInputError(f"--videos {args.videos}: not a directory")
        videos = find_videos(args.videos)
        if not videos:
            raise UserInputError(f"--videos {args.videos}: no labelled videos (directories with labels.json) found")
        calibration = args.calibration
        if calibration is None:
            spec = DefaultLibrarySpec(detector=detector)
            calibration = default_calibration(spec, cache_root(args.cache_dir), progress)
            print("note: no --calibration given; using the synthetic paper-preset calibration")
        report = build_library(
            videos, calibration, detector=detector, name=args.library, root=args.cache_dir, progress=progress,
            classifier=args.classifier, execution=execution,
        )
    frames = sum(e.n_frames for e in report.entries)
    print(
        f"library {report.name!r}: {len(report.entries)} videos, {frames} frames "
        f"({report.hits} cached, {report.built} perceived now) -> {report.manifest}"
    )
    return 0


def run_export_default(args: argparse.Namespace) -> int:
    from perception.default_library import export_default_streams, shipped_differences
    from perception.shipped import SHIPPED_STREAMS

    if args.check:
        path = args.out or SHIPPED_STREAMS
        problems = shipped_differences(path)
        for line in problems:
            print(f"stale: {line}")
        print(f"{path}: {'stale, run `harvestsim library export-default`' if problems else 'matches the code'}")
        return 1 if problems else 0
    if args.jobs is not None and args.jobs < 1:
        raise UserInputError(f"--jobs must be >= 1 (got {args.jobs})")
    if args.out is not None and args.out.suffix != ".npz":
        raise UserInputError(f"--out {args.out}: the streams file must end in .npz")
    if args.out is not None:
        check_writable_file(args.out)
    report = export_default_streams(args.out, root=args.cache_dir, progress=not args.no_progress, jobs=args.jobs,
                                    fresh=args.fresh)
    size = report.streams.stat().st_size + report.meta.stat().st_size
    print(f"wrote {report.streams} and {report.meta.name} ({size / 1024:.1f} KB): {report.videos} videos, "
          f"{report.picker_frames} picker-frames, content sha256 {report.content_sha256[:16]}")
    return 0


def run_info(args: argparse.Namespace) -> int:
    from perception.library import cache_root, library_info

    rows = library_info(args.cache_dir)
    root = cache_root(args.cache_dir)
    if not rows:
        print(f"no clip libraries under {root} (and no shipped default)")
        return 0
    print(f"clip libraries under {root}")
    print(
        f"{'library':<19}{'detector':<12}{'videos':>7}{'frames':>8}{'picker-frames':>15}{'P share':>9}"
        f"{'detected':>10}{'decided':>9}{'FL acc':>8}"
    )
    for r in rows:
        name = r["library"] + (" (shipped)" if r.get("source") == "shipped" else "")
        if r["status"] != "ok":
            print(f"{name:<14}{r['status']}")
            continue
        acc = "–" if math.isnan(r["fl_accuracy"]) else f"{r['fl_accuracy']:.3f}"
        print(
            f"{name:<19}{r['detector']:<12}{r['videos']:>7}{r['frames']:>8}{r['picker_frames']:>15}"
            f"{r['p_share']:>9.3f}{r['detected']:>10.3f}{r['decided']:>9.3f}{acc:>8}"
        )
    for r in rows:  # FL confusion per ground-truth sub-activity and MOR-height band (px)
        if r["status"] == "ok" and "confusion" in r:
            from perception.activity.scores import format_confusion

            print(format_confusion(r["confusion"], f"\n{r['library']}: FL per sub-activity and MOR-height band"))
            if r.get("detected_shares"):
                from perception.activity.scores import format_detected_shares

                print(format_detected_shares(r["detected_shares"], f"\n{r['library']}: % of the detected "
                                             "picker-frames per sub-activity (undecided: inside the undecided band)"))
            print(per_video_table(r["library"], r.get("per_video", [])))
    return 0


def per_video_table(library: str, videos: list[dict]) -> str:
    """Detection and FL accuracy (%) per video: how much the library's sessions differ."""
    def pct(v: float) -> str:
        return "–" if math.isnan(v) else f"{100 * v:.1f}"

    lines = [f"\n{library}: per video (% of labelled picker-frames detected and with an FL label, i.e. decided; "
             "FL accuracy % of the decided ones)",
             f"{'video':<28}{'picker-frames':>14}{'detected':>10}{'decided':>9}{'picking':>9}{'idle':>7}{'walking':>9}"
             f"{'balanced':>10}"]
    for v in videos:
        c = v["confusion"]
        acc = {k: c.per_activity[k].accuracy for k in ("picking", "idle", "walking")}
        lines.append(f"{v['video']:<28}{v['picker_frames']:>14}{pct(v['detected']):>10}{pct(v['decided']):>9}"
                     f"{pct(acc['picking']):>9}"
                     f"{pct(acc['idle']):>7}{pct(acc['walking']):>9}{pct(c.balanced_accuracy):>10}")
    return "\n".join(lines)
