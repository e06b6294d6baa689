"""Build torchvision Mask R-CNN models (ResNet-50-FPN or MobileNetV3-Large-FPN, class person) and read/write our
checkpoints. Nothing here downloads: COCO weights are used only when already in the torch hub cache."""

from __future__ import annotations

import os
from dataclasses import asdict
from pathlib import Path

import torch
from torch import nn
from torchvision.models import resnet50
from torchvision.models.detection import MaskRCNN, MaskRCNN_ResNet50_FPN_Weights
from torchvision.models.detection.backbone_utils import _resnet_fpn_extractor, mobilenet_backbone
from torchvision.models.detection.faster_rcnn import FastRCNNPredictor, TwoMLPHead
from torchvision.models.detection.mask_rcnn import MaskRCNNPredictor
from torchvision.models.detection.rpn import AnchorGenerator
from torchvision.ops import FrozenBatchNorm2d

from harvestsim.atomic import atomic_open
from harvestsim.errors import ConfigError, UserInputError

from .config import ARCHITECTURE_FIELDS, MaskRcnnConfig

CHECKPOINT_FORMAT = "harvestsim-maskrcnn-1"
PERSON_CLASSES = 2  # background + person
COCO_CLASSES = 91
COCO_PERSON = 1
COCO_WEIGHTS = MaskRCNN_ResNet50_FPN_Weights.COCO_V1


def resolve_device(name: str) -> torch.device:
    """``auto`` = CUDA when present, else CPU."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name.startswith("cuda") and not torch.cuda.is_available():
        raise ConfigError(f"maskrcnn.device {name!r}: CUDA is not available here (use auto or cpu)")
    return torch.device(name)


def coco_cache_path() -> Path:
    """Where torchvision keeps the COCO Mask R-CNN weights once downloaded (torch hub checkpoints folder)."""
    return Path(torch.hub.get_dir()) / "checkpoints" / os.path.basename(COCO_WEIGHTS.url)


def _coco_state_dict(config: MaskRcnnConfig) -> dict:
    if config.backbone != "resnet50":
        raise ConfigError(f"--weights coco needs --backbone resnet50 (torchvision has no COCO Mask R-CNN for "
                          f"{config.backbone})")
    path = coco_cache_path()
    if not path.is_file():
        raise UserInputError(
            f"COCO Mask R-CNN weights are not in the torch hub cache ({path}); nothing is downloaded here. "
            "Train a checkpoint with `harvestsim detector train DATASET_DIR --out ckpt.pt` and pass "
            "--weights ckpt.pt, or copy maskrcnn_resnet50_fpn_coco weights into that path")
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # corrupt cache file
        raise UserInputError(f"{path}: unreadable COCO weights ({type(exc).__name__}: {exc})") from None


def _common_kwargs(config: MaskRcnnConfig) -> dict:
    return {
        "min_size": 240, "max_size": 320,  # replaced per frame size by set_input_size
        "rpn_pre_nms_top_n_test": config.rpn_pre_nms_test, "rpn_post_nms_top_n_test": config.rpn_post_nms_test,
        "rpn_pre_nms_top_n_train": config.rpn_pre_nms_train, "rpn_post_nms_top_n_train": config.rpn_post_nms_train,
        "box_detections_per_img": config.detections_per_image, "box_score_thresh": config.score_threshold,
        "box_batch_size_per_image": 128,  # sampled RoIs per training image (torchvision: 512)
    }


def build_model(config: MaskRcnnConfig, num_classes: int = PERSON_CLASSES, frozen_bn: bool = False) -> MaskRCNN:
    """An untrained model; BatchNorm trains (from scratch) unless ``frozen_bn`` (pretrained weights)."""
    kw = _common_kwargs(config)
    norm = FrozenBatchNorm2d if frozen_bn else nn.BatchNorm2d
    if config.backbone == "resnet50":
        backbone = _resnet_fpn_extractor(resnet50(weights=None, norm_layer=norm), 3 if frozen_bn else 5)
        anchors = None
    else:
        backbone = mobilenet_backbone(backbone_name="mobilenet_v3_large", weights=None, fpn=True,
                                      norm_layer=norm, trainable_layers=6)
        anchors = AnchorGenerator(((32, 64, 128, 256, 512),) * 3, ((0.5, 1.0, 2.0),) * 3)
    return MaskRCNN(backbone, num_classes=None, rpn_anchor_generator=anchors,  # classes: box_predictor
                    box_head=TwoMLPHead(backbone.out_channels * 7 * 7, config.box_head_dim),
                    box_predictor=FastRCNNPredictor(config.box_head_dim, num_classes),
                    mask_predictor=MaskRCNNPredictor(256, 256, num_classes), **kw)


def build_coco_model(config: MaskRcnnConfig) -> MaskRCNN:
    """The COCO-pretrained ResNet-50 model (91 classes; keep label 1 = person), from the hub cache only."""
    state = _coco_state_dict(config)
    if config.box_head_dim != 1024:
        raise ConfigError(f"--weights coco needs maskrcnn.box_head_dim 1024 (the COCO head), got {config.box_head_dim}")
    model = build_model(config, COCO_CLASSES, frozen_bn=True)
    model.load_state_dict(state)
    return model


def coco_transfer_model(config: MaskRcnnConfig) -> MaskRCNN:
    """COCO weights with fresh 2-class box and mask predictors: the paper's transfer learning."""
    model = build_coco_model(config)
    model.roi_heads.box_predictor = FastRCNNPredictor(config.box_head_dim, PERSON_CLASSES)
    model.roi_heads.mask_predictor = MaskRCNNPredictor(256, 256, PERSON_CLASSES)
    return model


def is_frozen_bn(model: MaskRCNN) -> bool:
    return any(isinstance(m, FrozenBatchNorm2d) for m in model.modules())


def set_input_size(model: MaskRCNN, height: int, width: int, scale: float) -> None:
    """Make the model's transform resize (height, width) frames by exactly ``scale`` (not to 800 px)."""
    model.transform.min_size = (max(1, round(height * scale)),)
    model.transform.max_size = max(1, round(width * scale))


def apply_inference_settings(model: MaskRCNN, config: MaskRcnnConfig) -> None:
    """Push the config's proposal / detection / score settings into a built model."""
    model.rpn._pre_nms_top_n["testing"] = config.rpn_pre_nms_test
    model.rpn._post_nms_top_n["testing"] = config.rpn_post_nms_test
    model.roi_heads.detections_per_img = config.detections_per_image
    model.roi_heads.score_thresh = config.score_threshold


def save_checkpoint(path: Path, model: MaskRCNN, config: MaskRcnnConfig, extra: dict | None = None) -> Path:
    """Write model weights + the config that rebuilds it (+ training state) atomically."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    body = {"format": CHECKPOINT_FORMAT, "config": asdict(config), "num_classes": _num_classes(model),
            "frozen_bn": is_frozen_bn(model), "model": model.state_dict(), **(extra or {})}
    with atomic_open(path, "wb") as fh:
        torch.save(body, fh)
    return path


def _num_classes(model: MaskRCNN) -> int:
    return int(model.roi_heads.box_predictor.cls_score.out_features)


def read_checkpoint(path: str | Path) -> dict:
    """The checkpoint dict, or a one-line UserInputError for a missing, corrupt or foreign file."""
    path = Path(path)
    if not path.is_file():
        raise UserInputError(f"--weights {path}: no such checkpoint file (train one with `harvestsim detector "
                             "train`, or pass --weights coco when the COCO weights are cached)")
    try:
        body = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:
        raise UserInputError(f"--weights {path}: not a readable checkpoint ({type(exc).__name__})") from None
    if not isinstance(body, dict) or body.get("format") != CHECKPOINT_FORMAT:
        raise UserInputError(f"--weights {path}: not a harvestsim Mask R-CNN checkpoint (format "
                             f"{body.get('format') if isinstance(body, dict) else type(body).__name__!r}, "
                             f"expected {CHECKPOINT_FORMAT})")
    return body


def model_from_checkpoint(body: dict, where: str, overrides: MaskRcnnConfig | None = None
                          ) -> tuple[MaskRCNN, MaskRcnnConfig]:
    """Rebuild the stored architecture, load its weights; ``overrides`` may change inference settings only."""
    try:
        stored = MaskRcnnConfig.from_dict(dict(body["config"]))
        num_classes = int(body["num_classes"])
        frozen_bn = bool(body.get("frozen_bn", False))
        state = body["model"]
    except (KeyError, TypeError, ValueError, ConfigError) as exc:
        raise UserInputError(f"--weights {where}: checkpoint has a bad config ({exc})") from None
    config = stored
    if overrides is not None:
        for name in ARCHITECTURE_FIELDS:
            if getattr(overrides, name) != getattr(stored, name):
                raise UserInputError(f"--weights {where}: checkpoint is a {name}={getattr(stored, name)!r} model, "
                                     f"not {getattr(overrides, name)!r}")
        config = overrides
    model = build_model(config, num_classes, frozen_bn)
    try:
        model.load_state_dict(state)
    except (RuntimeError, TypeError, AttributeError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise UserInputError(f"--weights {where}: weights do not match the stored model ({first})") from None
    return model, config
