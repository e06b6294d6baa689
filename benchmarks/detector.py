"""Mask R-CNN inference speed (frames/s) at 320x240 and 640x480 for the mobilenet_v3 and resnet50 backbones, on
CPU (and CUDA when present), beside the background detector on the same frames in the same run.

Models are randomly initialised with the score threshold at ~0, so every frame keeps ``detections_per_image``
(10) instances and pays the full mask head: a worst case for the trained model, which keeps ~2 pickers. With
``--weights ckpt.pt`` the trained checkpoint is timed too. The frames are rendered paper-preset frames, resized.

Goal (issue 7): >= 5 frames/s at 320x240 on CPU with MobileNetV3.
Run: .venv/bin/python -m benchmarks.detector [--threads 2] [--frames 20] [--weights runs/maskrcnn/ckpt.pt]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
import torch

from harvestsim.dataset import find_videos, load_video
from perception.detectors import BackgroundDetector
from perception.maskrcnn import MaskRcnnConfig
from perception.maskrcnn.detector import MaskRcnnDetector, load_detector
from perception.maskrcnn.model import build_model

SIZES = ((320, 240), (640, 480))


def _frames(n: int) -> tuple[list[np.ndarray], np.ndarray | None]:
    from harvestsim.video.datasets import generate_paper_dataset

    with tempfile.TemporaryDirectory() as tmp:
        generate_paper_dataset(Path(tmp) / "paper", seed=0, videos_per_dataset=1, progress=False)
        video = load_video(find_videos(Path(tmp) / "paper" / "mixed")[0])
        return list(video.frames(0, n)), video.background()


def _fps(detect, frames: list[np.ndarray], batch: int = 1) -> float:
    detect(frames[:batch])  # warm-up (allocations, cuDNN autotune)
    t0 = time.perf_counter()
    for start in range(0, len(frames), batch):
        detect(frames[start:start + batch])
    return len(frames) / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--threads", type=int, default=2, help="torch CPU threads (default 2)")
    ap.add_argument("--frames", type=int, default=20, help="frames timed per setting")
    ap.add_argument("--weights", default=None, help="also time this trained checkpoint (at its own input scale)")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    cv2.setNumThreads(1)
    frames, plate = _frames(args.frames)
    devices = ["cpu"] + (["cuda"] if torch.cuda.is_available() else [])
    rows = []
    for w, h in SIZES:
        sized = [cv2.resize(f, (w, h), interpolation=cv2.INTER_AREA) for f in frames]
        bg = BackgroundDetector(None)
        if plate is not None:
            bg.prime_plate(cv2.resize(plate, (w, h), interpolation=cv2.INTER_AREA))
        rows.append((f"{w}x{h}", "background", "cpu", 1, _fps(lambda fs, d=bg: [d.detect(f, 0) for f in fs], sized)))
        for backbone in ("mobilenet_v3", "resnet50"):
            for device in devices:
                cfg = MaskRcnnConfig(backbone=backbone, input_scale=1.0, score_threshold=1e-6, device=device)
                with torch.random.fork_rng():
                    torch.manual_seed(0)
                    det = MaskRcnnDetector(build_model(cfg), cfg)
                for batch in (1, 4):
                    rows.append((f"{w}x{h}", f"maskrcnn {backbone}", device, batch,
                                 _fps(det.detect_batch, sized, batch)))
                    print(f"  {rows[-1]}", file=sys.stderr)
        if args.weights:
            det = load_detector(args.weights)
            rows.append((f"{w}x{h}", f"trained ({det.config.backbone}, scale {det.config.input_scale})",
                         str(det.device), 1, _fps(det.detect_batch, sized)))
    print(f"{args.frames} rendered paper frames per setting, torch {args.threads} CPU thread(s), "
          f"one OpenCV thread; random-init Mask R-CNN keeps 10 instances per frame (worst case)")
    print(f"{'size':9s} {'detector':44s} {'device':6s} {'batch':>5s} {'fps':>7s} {'vs background':>13s}")
    base = {r[0]: r[4] for r in rows if r[1] == "background"}
    for size, name, device, batch, fps in rows:
        print(f"{size:9s} {name:44s} {device:6s} {batch:5d} {fps:7.2f} {fps / base[size]:12.3f}x")
    mob = max(r[4] for r in rows if r[0] == "320x240" and r[1] == "maskrcnn mobilenet_v3" and r[2] == "cpu")
    print(f"goal >= 5 fps at 320x240 on CPU with MobileNetV3: {mob:.2f} fps -> {'met' if mob >= 5 else 'NOT met'}")


if __name__ == "__main__":
    main()
