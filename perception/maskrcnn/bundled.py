"""Named weights that ship with the package: ``--weights synthetic`` is a MobileNetV3 Mask R-CNN trained here on
the paper-preset synthetic videos (the ``cpu`` recipe, exported to fp16), so the ``maskrcnn`` detector runs from
a fresh clone without a training run. Torch-free: the CLI and the clip library resolve names without it."""

from __future__ import annotations

from pathlib import Path

from harvestsim.errors import UserInputError

WEIGHTS_DIR = Path(__file__).resolve().parent / "weights"
BUNDLED = {"synthetic": WEIGHTS_DIR / "mobilenet_v3_synthetic.pt"}


def resolve_weights(weights: str | Path | None) -> str | Path | None:
    """The file behind a bundled name (``synthetic``); any other value (a path, ``coco``, None) unchanged."""
    if weights is None or str(weights) not in BUNDLED:
        return weights
    path = BUNDLED[str(weights)]
    if not path.is_file():
        raise UserInputError(f"--weights {weights}: the bundled checkpoint {path} is missing from this install "
                             "(reinstall harvestsim, or train one with `harvestsim detector train`)")
    return path
