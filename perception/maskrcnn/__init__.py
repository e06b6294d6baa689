"""Mask R-CNN ODM (torchvision): model and checkpoint handling, the detector backend, training and evaluation.

Torch is imported only by the modules below, never by ``perception`` at import time.
"""

from .config import BACKBONES, MaskRcnnConfig, TrainConfig

__all__ = ["BACKBONES", "MaskRcnnConfig", "TrainConfig"]
