"""``detector evaluate``: a checkpoint's mask quality on its held-out videos plus the pipeline's box recall."""

from __future__ import annotations

from pathlib import Path

from harvestsim.dataset import find_videos, load_video
from harvestsim.dataset.writer import write_json_atomic
from harvestsim.errors import DatasetError

from .bundled import resolve_weights
from .data import video_names
from .detector import COCO, load_detector
from .evaluate import evaluate_masks
from .model import read_checkpoint
from .preview import mask_comparison_sheet


def held_out_videos(dataset_dir: Path, weights: str, use_all: bool) -> tuple[list[Path], str]:
    """The checkpoint's validation videos found under ``dataset_dir`` (else every video there)."""
    dirs = find_videos(dataset_dir)
    if not dirs:
        raise DatasetError(f"{dataset_dir}: no labelled videos (directories with labels.json) found")
    if use_all or weights == COCO:
        return dirs, "all videos"
    body = read_checkpoint(resolve_weights(weights))
    val = {Path(v).resolve() for v in body.get("val_videos", [])}
    names = set(body.get("val_video_names", []))  # dataset-relative: the split survives a moved dataset
    held = [d for d, name in zip(dirs, video_names(dataset_dir, dirs), strict=True)
            if d.resolve() in val or name in names]
    return (held, "held out in training") if held else (dirs, "all videos (none of the held-out ones found)")


def evaluate_checkpoint(dataset_dir: Path, weights: str, use_all: bool = False, out: Path | None = None,
                        progress: bool = True, preview: Path | None = None) -> dict:
    """Mask IoU, AP@0.5 (boxes, masks), recall / precision (IoU 0.3, as the pipeline matches) on held-out videos,
    all from one pass of the detector."""
    dirs, split = held_out_videos(Path(dataset_dir), weights, use_all)
    dirs = [d for d in dirs if load_video(d, verify_frames=False).has_masks]
    if not dirs:
        raise DatasetError(f"{dataset_dir}: no video with masks to evaluate on")
    detector = load_detector(weights)
    quality = evaluate_masks(detector, dirs, progress)
    if preview is not None:
        mask_comparison_sheet(detector, dirs, preview)
    res = {**quality.as_dict(), "videos": len(dirs), "split": split, "weights": str(weights),
           "video_dirs": [str(d) for d in dirs]}
    if out is not None:
        write_json_atomic(Path(out), res)
    return res
