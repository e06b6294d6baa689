"""Rendering speed: frames/s drawing 640x480 with 2 pickers and masks (goal >= 150 fps on one core), beside
the cost of encoding the same frames (mp4v, MJPG) and their masks, all measured in this run.

    .venv/bin/python -m benchmarks.render [--frames 300] [--look polytunnel]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import cv2

from harvestsim.activity import Activity, ActivitySegment
from harvestsim.dataset import MaskEncoder
from harvestsim.dataset.video_io import VideoFileWriter
from harvestsim.video import RenderConfig
from harvestsim.video.renderer import ClipRenderer, animate_clip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--look", default="polytunnel")
    args = parser.parse_args()
    cv2.setNumThreads(1)
    n = args.frames
    config = RenderConfig(look=args.look)
    third = n // 3
    timelines = [
        [ActivitySegment(0, third, Activity.PICKING), ActivitySegment(third, 2 * third, Activity.WALKING),
         ActivitySegment(2 * third, n, Activity.UNLOADING)],
        [ActivitySegment(0, third, Activity.TRANSPORT), ActivitySegment(third, n, Activity.PICKING)],
    ]
    t0 = time.perf_counter()
    animations = animate_clip(timelines, config, 0, n)
    t1 = time.perf_counter()
    renderer = ClipRenderer(config, animations, n, 0)
    t2 = time.perf_counter()
    frames, crops = [], []
    for i in range(n):
        rendered = renderer.render(i)
        frames.append(rendered.image)
        crops.append(rendered.crops)
    t3 = time.perf_counter()
    results = [
        ("animate (poses)", n / (t1 - t0)),
        ("render frame + masks", n / (t3 - t2)),
        ("render incl. setup+animate", n / (t3 - t0)),
    ]
    with tempfile.TemporaryDirectory() as tmp:
        for name, file in (("encode mp4v", "v.mp4"), ("encode MJPG", "v.avi")):
            writer = VideoFileWriter(Path(tmp) / file, config.fps, config.width, config.height)
            t = time.perf_counter()
            for frame in frames:
                writer.write(frame)
            writer.close()
            results.append((name, n / (time.perf_counter() - t)))
        encoder = MaskEncoder(config.height, config.width, len(timelines))
        t = time.perf_counter()
        for c in crops:
            encoder.add_crops(c)
        encoder.save(Path(tmp) / "masks.npz")
        results.append(("encode masks (npz)", n / (time.perf_counter() - t)))
        mask_kb = (Path(tmp) / "masks.npz").stat().st_size / 1024
    render_fps = results[1][1]
    print(f"{n} frames {config.width}x{config.height}, 2 pickers, look={config.look}, 1 OpenCV thread")
    print(f"{'stage':<28} {'frames/s':>10} {'ms/frame':>9} {'x render':>9}")
    for name, fps in results:
        print(f"{name:<28} {fps:>10.1f} {1000 / fps:>9.2f} {fps / render_fps:>9.2f}")
    print(f"masks.npz: {mask_kb:.1f} KiB for {n} frames ({mask_kb / n:.2f} KiB/frame)")
    print(f"goal >= 150 fps rendering: {'met' if render_fps >= 150 else 'NOT met'} ({render_fps:.0f} fps)")


if __name__ == "__main__":
    main()
