"""Mask quality of a detector on labelled videos: mean mask IoU per ground-truth picker and AP@0.5 of boxes and
masks (COCO-style 101-point interpolation, one class), pooled over frames."""

from __future__ import annotations

import time
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.optimize import linear_sum_assignment
from tqdm import tqdm

from harvestsim.dataset import load_video
from perception.detection_quality import frame_box_matches
from perception.detectors.base import Detections, boxes_of_masks


def mask_iou(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """(n_pred, n_gt) IoU of boolean masks (n, H, W)."""
    if len(pred) == 0 or len(gt) == 0:
        return np.zeros((len(pred), len(gt)), np.float32)
    p = pred.reshape(len(pred), -1).astype(np.float32)
    g = gt.reshape(len(gt), -1).astype(np.float32)
    inter = p @ g.T
    union = p.sum(1)[:, None] + g.sum(1)[None, :] - inter
    return (inter / np.maximum(union, 1)).astype(np.float32)


def box_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(n_a, n_b) IoU of x0, y0, x1, y1 boxes."""
    if len(a) == 0 or len(b) == 0:
        return np.zeros((len(a), len(b)), np.float32)
    lt = np.maximum(a[:, None, :2], b[None, :, :2])
    rb = np.minimum(a[:, None, 2:], b[None, :, 2:])
    inter = np.prod(np.clip(rb - lt, 0, None), axis=2)
    area_a = np.prod(a[:, 2:] - a[:, :2], axis=1)
    area_b = np.prod(b[:, 2:] - b[:, :2], axis=1)
    return (inter / np.maximum(area_a[:, None] + area_b[None, :] - inter, 1e-9)).astype(np.float32)


def greedy_true_positives(iou: np.ndarray, scores: np.ndarray, min_iou: float) -> np.ndarray:
    """Per prediction (any order), whether it matches a not-yet-taken ground truth, taken in score order."""
    tp = np.zeros(iou.shape[0], bool)
    taken = np.zeros(iou.shape[1], bool)
    for i in np.argsort(-scores, kind="stable"):
        if iou.shape[1] == 0:
            break
        cand = np.where(taken, -1.0, iou[i])
        j = int(np.argmax(cand))
        if cand[j] >= min_iou:
            tp[i], taken[j] = True, True
    return tp


def average_precision(scores: np.ndarray, tp: np.ndarray, n_gt: int) -> float:
    """Area under the interpolated precision-recall curve at 101 recall points (COCO style)."""
    if n_gt == 0:
        return float("nan")
    if scores.size == 0:
        return 0.0
    order = np.argsort(-scores, kind="stable")
    hits = tp[order].astype(np.float64)
    recall = np.cumsum(hits) / n_gt
    precision = np.cumsum(hits) / np.arange(1, len(hits) + 1)
    precision = np.maximum.accumulate(precision[::-1])[::-1]
    points = np.linspace(0, 1, 101)
    idx = np.searchsorted(recall, points, side="left")
    return float(np.mean(np.where(idx < len(precision), precision[np.minimum(idx, len(precision) - 1)], 0.0)))


@dataclass
class MaskQuality:
    """Pooled counts; ``ious`` holds one value per ground-truth picker (0 when missed)."""

    ious: list[float] = field(default_factory=list)
    scores: list[np.ndarray] = field(default_factory=list)
    box_tp: list[np.ndarray] = field(default_factory=list)
    mask_tp: list[np.ndarray] = field(default_factory=list)
    frames: int = 0
    seconds: float = 0.0
    # box recall / precision as the pipeline matches (IoU 0.3 to the labelled boxes), from the same detections
    visible: int = 0
    found: int = 0

    def add(self, dets: Detections, gt_masks: np.ndarray, min_iou: float = 0.5) -> None:
        gt_boxes = boxes_of_masks(gt_masks)
        m_iou = mask_iou(dets.masks, gt_masks)
        if m_iou.size:
            rows, cols = linear_sum_assignment(-m_iou)
            best = np.zeros(len(gt_masks), np.float32)
            best[cols] = m_iou[rows, cols]
        else:
            best = np.zeros(len(gt_masks), np.float32)
        self.ious.extend(best.tolist())
        self.scores.append(dets.scores)
        self.box_tp.append(greedy_true_positives(box_iou(dets.boxes, gt_boxes), dets.scores, min_iou))
        self.mask_tp.append(greedy_true_positives(m_iou, dets.scores, min_iou))
        self.frames += 1

    def add_box_matches(self, visible: int, found: int) -> None:
        self.visible += visible
        self.found += found

    @property
    def n_detections(self) -> int:
        return int(sum(len(s) for s in self.scores))

    @property
    def recall(self) -> float:
        return self.found / self.visible if self.visible else float("nan")

    @property
    def precision(self) -> float:
        return self.found / self.n_detections if self.n_detections else float("nan")

    @property
    def n_gt(self) -> int:
        return len(self.ious)

    @property
    def mean_iou(self) -> float:
        return float(np.mean(self.ious)) if self.ious else float("nan")

    def _ap(self, tps: list[np.ndarray]) -> float:
        s = np.concatenate(self.scores) if self.scores else np.zeros(0)
        t = np.concatenate(tps) if tps else np.zeros(0, bool)
        return average_precision(s, t, self.n_gt)

    @property
    def box_ap50(self) -> float:
        return self._ap(self.box_tp)

    @property
    def mask_ap50(self) -> float:
        return self._ap(self.mask_tp)

    def as_dict(self) -> dict[str, float]:
        return {"mask_iou": self.mean_iou, "box_ap50": self.box_ap50, "mask_ap50": self.mask_ap50,
                "gt_pickers": self.n_gt, "detections": self.n_detections, "frames": self.frames,
                "fps": self.frames / self.seconds if self.seconds > 0 else float("nan"),
                "recall": self.recall, "precision": self.precision}


def gt_instance_masks(video, t: int, min_pixels: int = 20) -> np.ndarray:
    """The labelled pickers' masks in frame ``t`` that have at least ``min_pixels`` pixels."""
    masks = video.masks(t)
    return masks[masks.reshape(len(masks), -1).sum(axis=1) >= min_pixels] if len(masks) else masks


def evaluate_masks(detector, video_dirs: Iterable[Path], progress: bool = True, min_iou: float = 0.5,
                   chunk: int = 8, box_min_iou: float = 0.3) -> MaskQuality:
    """Run ``detector`` (with ``detect_batch``) over the videos once and pool mask IoU / AP@``min_iou`` and the
    pipeline's box recall / precision at ``box_min_iou``."""
    quality = MaskQuality()
    dirs = list(video_dirs)
    for d in tqdm(dirs, desc="evaluate masks", unit="video", disable=not progress):
        video = load_video(d)
        frames = list(video.frames())
        for start in range(0, len(frames), chunk):
            batch = frames[start:start + chunk]
            t0 = time.perf_counter()
            dets = detector.detect_batch(batch)
            quality.seconds += time.perf_counter() - t0
            for k, det in enumerate(dets):
                quality.add(det, gt_instance_masks(video, start + k), min_iou)
                visible, found, _ = frame_box_matches(video, start + k, det, box_min_iou)
                quality.add_box_matches(visible, found)
    return quality
