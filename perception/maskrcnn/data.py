"""Training samples from labelled videos: frames and ground-truth instance masks (boxes from the masks), resized
to the model's input size, a split by video, and the augmentations for the paper's challenges."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import torch

from harvestsim.dataset import find_videos, load_video
from harvestsim.errors import DatasetError
from perception.detectors.base import boxes_of_masks


@dataclass(frozen=True)
class Sample:
    """One frame (BGR uint8, model size) and its picker masks (n, h, w) bool; ``video`` is its source folder."""

    image: np.ndarray
    masks: np.ndarray
    video: str
    frame: int


def split_videos(root: Path, val_fraction: float, seed: int) -> tuple[list[Path], list[Path]]:
    """Seeded split of the labelled videos under ``root`` into (train, validation) by video."""
    dirs = find_videos(root)
    if not dirs:
        raise DatasetError(f"{root}: no labelled videos (directories with labels.json) found")
    with_masks = [d for d in dirs if load_video(d, verify_frames=False).has_masks]
    if not with_masks:
        raise DatasetError(f"{root}: no video has instance masks (masks.npz); Mask R-CNN trains from masks")
    order = np.random.default_rng(seed).permutation(len(with_masks))
    n_val = round(val_fraction * len(with_masks)) if len(with_masks) > 1 else 0
    if val_fraction > 0 and len(with_masks) > 1:
        n_val = max(1, min(n_val, len(with_masks) - 1))
    val = sorted(with_masks[i] for i in order[:n_val])
    train = sorted(with_masks[i] for i in order[n_val:])
    return train, val


def video_names(root: Path, dirs: list[Path]) -> list[str]:
    """Each video's path relative to the dataset ``root`` (POSIX), so a split survives a moved or regenerated
    dataset; a video outside ``root`` (a symlink elsewhere) keeps its absolute path."""
    root, out = Path(root), []
    for d in map(Path, dirs):
        for base, path in ((root, d), (root.resolve(), d.resolve())):
            if path.is_relative_to(base):
                out.append(path.relative_to(base).as_posix())
                break
        else:
            out.append(d.resolve().as_posix())
    return out


def load_samples(dirs: list[Path], scale: float, stride: int = 1, min_pixels: int = 20) -> list[Sample]:
    """Every ``stride``-th frame of each video, resized by ``scale``; pickers with tiny masks are dropped."""
    samples = []
    for d in dirs:
        video = load_video(d)
        for t, frame in enumerate(video.frames()):
            if t % stride:
                continue
            h, w = frame.shape[:2]
            size = (max(1, round(w * scale)), max(1, round(h * scale)))
            image = cv2.resize(frame, size, interpolation=cv2.INTER_AREA) if scale != 1 else frame
            masks = video.masks(t)
            small = np.stack([cv2.resize(m.astype(np.uint8), size, interpolation=cv2.INTER_NEAREST) > 0
                              for m in masks]) if len(masks) else np.zeros((0, size[1], size[0]), bool)
            small = small[small.reshape(len(small), -1).sum(axis=1) >= max(1, min_pixels * scale * scale)]
            samples.append(Sample(image, small, str(d), t))
    if not samples:
        raise DatasetError(f"no frames found in {len(dirs)} video(s)")
    return samples


def augment(sample: Sample, rng: np.random.Generator, hflip: float, jitter: float, blur: float) -> Sample:
    """Brightness/contrast jitter (lighting changes), Gaussian blur (motion, focus) and a horizontal flip."""
    image, masks = sample.image, sample.masks
    if rng.random() < hflip:
        image, masks = image[:, ::-1], masks[:, :, ::-1]
    if jitter > 0:
        gain = 1 + rng.uniform(-jitter, jitter)
        bias = 255 * rng.uniform(-jitter, jitter) / 2
        mean = image.mean()
        image = ((image.astype(np.float32) - mean) * gain + mean + bias).clip(0, 255).astype(np.uint8)
    if rng.random() < blur:
        k = int(rng.choice([3, 5]))
        image = cv2.GaussianBlur(np.ascontiguousarray(image), (k, k), 0)
    return Sample(np.ascontiguousarray(image), np.ascontiguousarray(masks), sample.video, sample.frame)


def to_target(sample: Sample, device: torch.device) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """(image tensor, torchvision target) for one sample; class 1 = person."""
    img = torch.from_numpy(np.ascontiguousarray(sample.image[:, :, ::-1])).permute(2, 0, 1).float().div(255)
    boxes = boxes_of_masks(sample.masks)
    target = {
        "boxes": torch.from_numpy(boxes).reshape(-1, 4).to(device),
        "labels": torch.ones(len(boxes), dtype=torch.int64, device=device),
        "masks": torch.from_numpy(sample.masks.astype(np.uint8)).to(device),
    }
    return img.to(device), target
