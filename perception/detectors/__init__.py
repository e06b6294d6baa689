"""ODM backends behind one interface, chosen by name from a registry."""

from __future__ import annotations

from harvestsim.errors import ConfigError, UserInputError

from .background import BackgroundConfig, BackgroundDetector
from .base import Detections, Detector, boxes_of_masks
from .oracle import OracleDetector

DETECTOR_NAMES: tuple[str, ...] = ("background", "oracle", "maskrcnn")


def make_detector(name: str, video=None, background: BackgroundConfig | None = None,
                  weights: str | None = None) -> Detector:
    """Build the detector called ``name``; ``video`` is needed by ``oracle`` (its masks) and for priming;
    ``weights`` by ``maskrcnn`` (a checkpoint path or ``coco``)."""
    if name == "background":
        return BackgroundDetector(background)
    if name == "oracle":
        if video is None:
            raise UserInputError("the oracle detector needs a labelled video")
        return OracleDetector(video)
    if name == "maskrcnn":
        from perception.maskrcnn.detector import load_detector  # torch only when asked for

        return load_detector(weights)
    raise ConfigError(f"unknown detector {name!r} (allowed: {', '.join(DETECTOR_NAMES)})")


__all__ = [
    "DETECTOR_NAMES",
    "BackgroundConfig",
    "BackgroundDetector",
    "Detections",
    "Detector",
    "OracleDetector",
    "boxes_of_masks",
    "make_detector",
]
