"""How the activity classifier's fit weighs its rows (``ActivityClassifier(weighting=...)``), numpy only so the CLI
can list the choices without importing scikit-learn."""

from __future__ import annotations

import numpy as np

from harvestsim.activity import ACTIVITY_CODES, Activity
from harvestsim.errors import ConfigError

PICKING_CODE = ACTIVITY_CODES[Activity.PICKING]
WEIGHTINGS = ("pnp", "subactivity")  # how fit balances the classes (see balanced_weights)


def check_weighting(weighting: str, owner: str = "activity classifier") -> str:
    """``weighting`` when it is one of ``WEIGHTINGS``; else ConfigError naming ``owner`` and the choices."""
    if weighting not in WEIGHTINGS:
        raise ConfigError(f"{owner} weighting {weighting!r}: one of {', '.join(WEIGHTINGS)}")
    return weighting


def balanced_weights(y: np.ndarray, weighting: str = "pnp") -> np.ndarray:
    """Per-row weights (mean 1). ``pnp`` (the shipped models'): P and NP halves equal, NP split equally over its
    sub-activities present, so 0.5 is the balanced-accuracy point of the P/NP decision. ``subactivity``: every
    sub-activity present weighs the same, picking included, so rare idle frames count as much as the many picking
    ones (it calls far more waiting NP, and more picking NP too: ``docs/perception.md``)."""
    check_weighting(weighting)
    y = np.asarray(y)
    w = np.zeros(y.size, np.float64)
    codes = np.unique(y)
    if weighting == "subactivity":
        for c in codes:
            sel = y == c
            w[sel] = 1.0 / len(codes) / sel.sum()
        return w * y.size
    is_p = y == PICKING_CODE
    np_codes = [c for c in codes if c != PICKING_CODE]
    p_share = 0.5 if is_p.any() and np_codes else 1.0
    if is_p.any():
        w[is_p] = p_share / is_p.sum()
    for c in np_codes:
        sel = y == c
        w[sel] = (1.0 - p_share) / len(np_codes) / sel.sum()
    return w * y.size  # mean weight 1
