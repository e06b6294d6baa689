"""Train a person Mask R-CNN on labelled synthetic videos: seeded, resumable, atomic checkpoints (the last one
kept), a progress bar, a validation mask IoU on held-out videos and a loss-curve PNG beside the checkpoint."""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from harvestsim.atomic import atomic_save_figure
from harvestsim.errors import UserInputError

from .bundled import resolve_weights
from .config import MaskRcnnConfig, TrainConfig
from .data import Sample, augment, load_samples, split_videos, to_target, video_names
from .evaluate import MaskQuality
from .model import (
    apply_inference_settings,
    build_model,
    coco_transfer_model,
    model_from_checkpoint,
    read_checkpoint,
    resolve_device,
    save_checkpoint,
    set_input_size,
)


@dataclass(frozen=True)
class TrainResult:
    checkpoint: Path
    loss_png: Path
    steps: int
    seconds: float  # wall time of this run (resumed runs count only their own steps)
    final_loss: float
    val_mask_iou: float
    train_videos: tuple[str, ...]
    val_videos: tuple[str, ...]


def loss_png_path(checkpoint: Path) -> Path:
    return checkpoint.with_name(checkpoint.stem + "_loss.png")


def _lr_at(step: int, cfg: TrainConfig) -> float:
    """Linear warm-up, then cosine decay to 10% of ``lr``."""
    if step < cfg.warmup_steps:
        return cfg.lr * (step + 1) / cfg.warmup_steps
    progress = (step - cfg.warmup_steps) / max(1, cfg.steps - cfg.warmup_steps)
    return cfg.lr * (0.1 + 0.9 * 0.5 * (1 + math.cos(math.pi * min(1.0, progress))))


def validation_iou(model, samples: list[Sample], config: MaskRcnnConfig, device: torch.device) -> float:
    """Mean mask IoU per ground-truth picker on ``samples`` (model-size frames, model in eval mode)."""
    if not samples:
        return float("nan")
    from .detector import MaskRcnnDetector

    was_training = model.training
    det = MaskRcnnDetector(model, config.with_inference(input_scale=1.0, device=str(device)))
    quality = MaskQuality()
    for s, d in zip(samples, det.detect_batch([s.image for s in samples]), strict=True):
        quality.add(d, s.masks)
    model.train(was_training)
    return quality.mean_iou


@torch.no_grad()
def precise_bn(model, samples: list[Sample], device: torch.device, batch: int = 2) -> None:
    """Recompute BatchNorm running statistics with the current weights (a plain average over ``samples``): the
    running averages lag a from-scratch model whose weights still move fast, and eval-mode masks suffer."""
    norms = [m for m in model.modules() if isinstance(m, torch.nn.BatchNorm2d)]
    if not norms or not samples:
        return
    was_training = model.training
    saved = [m.momentum for m in norms]
    model.eval()
    for m in norms:
        m.reset_running_stats()
        m.momentum = None  # cumulative average
        m.train()
    for start in range(0, len(samples), batch):
        images = [to_target(s, device)[0] for s in samples[start:start + batch]]
        model.backbone(model.transform(images)[0].tensors)
    for m, momentum in zip(norms, saved, strict=True):
        m.momentum = momentum
    model.train(was_training)


def _save_loss_png(path: Path, history: list[float], val: list[tuple[int, float]]) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    steps = np.arange(1, len(history) + 1)
    ax.plot(steps, history, lw=0.6, alpha=0.4, label="train loss (step)")
    if len(history) >= 10:
        k = max(5, len(history) // 30)
        ax.plot(steps[k - 1:], np.convolve(history, np.ones(k) / k, mode="valid"), lw=1.5, label=f"mean of {k}")
    ax.set_xlabel("step")
    ax.set_ylabel("Mask R-CNN loss (sum)")
    ax.set_yscale("log")
    if val:
        ax2 = ax.twinx()
        ax2.plot([v[0] for v in val], [v[1] for v in val], "o-", color="tab:green", label="val mask IoU")
        ax2.set_ylabel("validation mask IoU")
        ax2.set_ylim(0, 1)
        ax2.legend(loc="upper right")
    ax.legend(loc="upper left")
    fig.tight_layout()
    atomic_save_figure(fig, path, dpi=100)
    plt.close(fig)
    return path


def _initial_model(config: MaskRcnnConfig, weights: str | None):
    if weights is None:
        return build_model(config)
    if weights == "coco":
        return coco_transfer_model(config)
    path = resolve_weights(weights)  # fine-tune our own (or the bundled) checkpoint
    model, _ = model_from_checkpoint(read_checkpoint(path), weights, config)
    return model


def train(dataset_dir: Path, out: Path, config: MaskRcnnConfig | None = None, recipe: TrainConfig | None = None,
          weights: str | None = None, resume: bool = False, progress: bool = True) -> TrainResult:
    """Train from the dataset's ground-truth masks and write ``out`` (plus ``<out stem>_loss.png``). With
    ``resume`` the stored config and recipe continue; only ``recipe.steps`` (when given) changes the end."""
    cfg = config or MaskRcnnConfig()
    rc = recipe or TrainConfig()
    out = Path(out)
    state = None
    if resume:
        if not out.is_file():
            raise UserInputError(f"--resume: {out} does not exist yet (drop --resume to start a new run)")
        state = read_checkpoint(out)
        if "optimizer" not in state:
            raise UserInputError(f"--resume: {out} has no training state (an exported model)")
        cfg = MaskRcnnConfig.from_dict(dict(state["config"]))
        stored = TrainConfig(**state["train"])
        rc = TrainConfig(**{**state["train"], "steps": max(recipe.steps if recipe else stored.steps,
                                                           int(state["step"]))})
    train_dirs, val_dirs = split_videos(Path(dataset_dir), rc.val_fraction, rc.seed)
    train_set = load_samples(train_dirs, cfg.input_scale, rc.frame_stride, cfg.min_mask_pixels)
    val_all = load_samples(val_dirs, cfg.input_scale, rc.frame_stride, cfg.min_mask_pixels) if val_dirs else []
    pick = np.random.default_rng([rc.seed, 1]).permutation(len(val_all))[:rc.val_frames]
    val_set = [val_all[i] for i in sorted(pick)]
    device = resolve_device(cfg.device)
    with torch.random.fork_rng(devices=[device] if device.type == "cuda" else []):
        torch.manual_seed(rc.seed)
        if state is None:
            model = _initial_model(cfg, weights)
        else:
            model, _ = model_from_checkpoint(state, str(out), cfg)
            torch.set_rng_state(state["torch_rng"])
        h, w = train_set[0].image.shape[:2]
        model.to(device)
        apply_inference_settings(model, cfg)
        set_input_size(model, h, w, 1.0)  # samples are already at model size
        params = [p for p in model.parameters() if p.requires_grad]
        optim = torch.optim.AdamW(params, lr=rc.lr, weight_decay=rc.weight_decay)
        rng = np.random.default_rng([rc.seed, 0])
        step, history, val_hist = 0, [], []
        if state is not None:
            optim.load_state_dict(state["optimizer"])
            rng.bit_generator.state = state["np_rng"]
            step, history = int(state["step"]), list(state["history"])
            val_hist = [(int(a), float(b)) for a, b in state["val_history"]]
        t_start = time.perf_counter()
        seconds_before = float(state.get("seconds", 0.0)) if state is not None else 0.0
        start_step = step
        bar = tqdm(total=rc.steps, initial=step, desc="train maskrcnn", unit="step", disable=not progress)

        bn_set = [train_set[i] for i in np.random.default_rng([rc.seed, 2]).permutation(len(train_set))[:32]]

        def checkpoint() -> None:
            precise_bn(model, bn_set, device)
            model.eval()
            val_hist.append((step, validation_iou(model, val_set, cfg, device)))
            model.train()
            save_checkpoint(out, model, cfg, {
                "train": asdict(rc), "step": step, "optimizer": optim.state_dict(), "history": history,
                "val_history": val_hist, "torch_rng": torch.get_rng_state(), "np_rng": rng.bit_generator.state,
                "train_videos": [str(d) for d in train_dirs], "val_videos": [str(d) for d in val_dirs],
                "train_video_names": video_names(dataset_dir, train_dirs),
                "val_video_names": video_names(dataset_dir, val_dirs),
                "seconds": seconds_before + time.perf_counter() - t_start,
            })
            _save_loss_png(loss_png_path(out), history, val_hist)

        model.train()
        while step < rc.steps:
            for group in optim.param_groups:
                group["lr"] = _lr_at(step, rc)
            batch = [augment(train_set[i], rng, rc.hflip, rc.jitter, rc.blur)
                     for i in rng.integers(0, len(train_set), rc.batch_size)]
            images, targets = zip(*(to_target(s, device) for s in batch), strict=True)
            losses = model(list(images), list(targets))
            loss = sum(losses.values())
            if not torch.isfinite(loss):
                raise UserInputError(f"training diverged at step {step} (loss {float(loss)}); lower --lr")
            optim.zero_grad(set_to_none=True)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(params, rc.grad_clip)
            optim.step()
            step += 1
            history.append(float(loss.detach()))
            bar.update(1)
            bar.set_postfix(loss=f"{np.mean(history[-20:]):.3f}")
            if step % rc.checkpoint_every == 0 or step == rc.steps:
                checkpoint()
        bar.close()
        if step == start_step and not val_hist:
            checkpoint()
    seconds = time.perf_counter() - t_start
    return TrainResult(out, loss_png_path(out), step, seconds, float(np.mean(history[-20:])) if history else math.nan,
                       val_hist[-1][1] if val_hist else math.nan, tuple(map(str, train_dirs)),
                       tuple(map(str, val_dirs)))
