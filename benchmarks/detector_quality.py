"""Detection quality of the background ODM on rendered videos: picker-box recall and precision at IoU >= 0.3 and
at the tight IoU (a box that fits the picker's height),
share of the frame marked foreground, and detector fps (one OpenCV thread), for several BackgroundConfig presets
measured in the same run. Videos come from a dataset folder (e.g. `harvestsim generate --preset paper`), or a small
paper-preset set is generated into a temp folder.

Goals (issue 5): recall >= 0.85 and precision >= 0.8 under the default challenges.
Run: .venv/bin/python -m benchmarks.detector_quality [--data DIR] [--presets default split-columns] [--no-plate]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

# This file's folder holds perception.py, named like the package it measures: keep it off the import path.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

import cv2  # noqa: E402
from tqdm import tqdm  # noqa: E402

from harvestsim.dataset import find_videos, load_video  # noqa: E402
from perception.detection_quality import TIGHT_IOU, DetectionQuality, detection_quality  # noqa: E402
from perception.detectors import BackgroundConfig, DetectorSpec  # noqa: E402
from perception.pipeline import PipelineConfig  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=None, help="dataset folder (default: generate 1 clip per paper set)")
    ap.add_argument("--presets", nargs="+", default=["legacy", "split-columns", "default"],
                    choices=list(BackgroundConfig.PRESETS))
    ap.add_argument("--no-plate", action="store_true", help="also measure each preset without background.png")
    ap.add_argument("--max-frames", type=int, default=0, help="use only the first N frames of each video (0 = all)")
    args = ap.parse_args()
    cv2.setNumThreads(1)
    with tempfile.TemporaryDirectory() as tmp:
        root = args.data
        if root is None:
            from harvestsim.video.datasets import generate_paper_dataset

            root = Path(tmp) / "paper"
            generate_paper_dataset(root, seed=0, videos_per_dataset=1, progress=False)
        videos = [load_video(d) for d in find_videos(root)]
        variants = [(name, BackgroundConfig.preset(name)) for name in args.presets]
        if args.no_plate:
            variants += [(f"{name} (no plate)", c.replace(use_plate=False)) for name, c in variants
                         if c.use_plate]
        totals: dict[str, DetectionQuality] = {}
        for video in tqdm(videos, desc="videos", file=sys.stderr):
            frames = list(video.frames(0, min(len(video), args.max_frames or len(video))))
            for name, cfg in variants:
                q = detection_quality(video, PipelineConfig(detector=DetectorSpec("background", cfg)), frames)
                totals[name] = totals[name] + q if name in totals else q
    print(f"{len(videos)} videos under {root}, {next(iter(totals.values())).frames} frames, one OpenCV thread")
    print(f"{'config':24s} {'recall':>7s} {'precision':>9s} {'recall':>7s} {'precision':>9s} {'fg share':>8s} "
          f"{'det fps':>8s}")
    print(f"{'':24s} {'IoU >= 0.3':>17s} {f'IoU >= {TIGHT_IOU:g}':>17s}")
    for name, q in totals.items():
        print(f"{name:24s} {q.recall:7.3f} {q.precision:9.3f} {q.recall_tight:7.3f} {q.precision_tight:9.3f} "
              f"{q.foreground:8.3f} {q.fps:8.1f}")
    goal = totals.get("default")
    if goal is not None:
        ok = goal.recall >= 0.85 and goal.precision >= 0.8
        print(f"default: recall >= 0.85 and precision >= 0.8: {'yes' if ok else 'NO'}")


if __name__ == "__main__":
    main()
