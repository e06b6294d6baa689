"""The shipped default activity model and the choice of FL classifier by name.

``classifier="temporal"`` (the default for library builds and ``perceive``) is the window classifier shipped as
package data (``perception/activity/weights/default.joblib`` + ``.json``, made by ``harvestsim activity train``);
a path to another such model file works the same. ``classifier="clips"`` is the same method fitted on paper-preset
clips (``weights/paper-clips.joblib``, made by ``harvestsim activity train-clips``): the domain of
``reproduce-paper``'s mixed set, not of the library. ``classifier="paper"`` is the paper's threshold rule on a
calibration (``reproduce-paper`` and ``--classifier paper`` stay exactly as before).
"""

from __future__ import annotations

import hashlib
from functools import lru_cache
from pathlib import Path

from harvestsim.errors import UserInputError

DEFAULT_MODEL = Path(__file__).with_name("weights") / "default.joblib"
CLIP_MODEL = Path(__file__).with_name("weights") / "paper-clips.joblib"
SHIPPED_MODELS = {"temporal": DEFAULT_MODEL, "clips": CLIP_MODEL}  # name -> shipped model file
CLASSIFIERS = (*SHIPPED_MODELS, "paper")


@lru_cache(maxsize=8)
def _load(path: str, stamp: float):
    from .model import ActivityClassifier

    del stamp  # part of the cache key only: a retrained file at the same path is read again
    return ActivityClassifier.load(path)


def model_path(classifier: str | Path = "temporal") -> Path:
    """The model file a temporal classifier name stands for (``temporal`` = the shipped default, ``clips`` = the
    paper-preset clip model) or a path."""
    path = SHIPPED_MODELS.get(str(classifier), Path(classifier))
    if not path.is_file():
        hint = " (a shipped model is missing: reinstall, or train one with `harvestsim activity train`)" \
            if path in SHIPPED_MODELS.values() else ""
        raise UserInputError(f"activity model {path} not found{hint}")
    return path


def load_activity_model(classifier: str | Path = "temporal"):
    """The ``ActivityClassifier`` for a shipped model's name (``temporal``, ``clips``) or a model path; loaded once
    per file."""
    path = model_path(classifier).resolve()
    return _load(str(path), path.stat().st_mtime)


def is_paper(classifier: str | Path) -> bool:
    return str(classifier) == "paper"


def classifier_fingerprint(classifier: str | Path) -> str:
    """What identifies a classifier choice in cache keys: ``paper``, or the model file's content hash."""
    if is_paper(classifier):
        return "paper"
    path = model_path(classifier)
    h = hashlib.sha256()
    for p in (path, path.with_suffix(".json")):
        h.update(p.read_bytes())
    return "temporal-" + h.hexdigest()[:16]


def make_classifier(classifier: str | Path, calibration=None, attribute_set: str = "proposed"):
    """The object ``run_pipeline`` takes: a ThresholdClassifier (``paper``, needs ``calibration``) or the window
    classifier (``temporal``, ``clips`` or a model path)."""
    if is_paper(classifier):
        if calibration is None:
            raise UserInputError("classifier 'paper' needs a calibration (e.g. --calibration from "
                                 "`harvestsim calibrate`)")
        from ..mcm import ThresholdClassifier

        return ThresholdClassifier(calibration, attribute_set)
    return load_activity_model(classifier)
