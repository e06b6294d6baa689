"""Classification metrics. The positive class is Picking (P = 1); NP = 0 is negative.

Frames where either the ground truth or the prediction is ``MISSING_LABEL`` are left out of the rates and
counted in ``n_missing`` so coverage is visible.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from harvestsim.activity import MISSING_LABEL


@dataclass(frozen=True)
class BinaryMetrics:
    """Confusion counts (P positive) and the derived rates in [0, 1] (NaN when undefined)."""

    tp: int
    tn: int
    fp: int
    fn: int
    n_missing: int

    @property
    def n(self) -> int:
        return self.tp + self.tn + self.fp + self.fn

    @property
    def tpr(self) -> float:
        """Sensitivity: P frames labelled P."""
        return self.tp / (self.tp + self.fn) if self.tp + self.fn else float("nan")

    @property
    def tnr(self) -> float:
        """Specificity: NP frames labelled NP."""
        return self.tn / (self.tn + self.fp) if self.tn + self.fp else float("nan")

    @property
    def accuracy(self) -> float:
        return (self.tp + self.tn) / self.n if self.n else float("nan")

    @property
    def confusion(self) -> np.ndarray:
        """2x2 counts, rows = truth (NP, P), columns = prediction (NP, P)."""
        return np.array([[self.tn, self.fp], [self.fn, self.tp]], np.int64)

    def as_dict(self) -> dict:
        return {"tp": self.tp, "tn": self.tn, "fp": self.fp, "fn": self.fn, "n": self.n,
                "n_missing": self.n_missing, "tpr": self.tpr, "tnr": self.tnr, "accuracy": self.accuracy}


def binary_metrics(truth: np.ndarray, predicted: np.ndarray) -> BinaryMetrics:
    """Metrics over frames where both labels are present (P = 1 positive)."""
    t = np.asarray(truth).ravel()
    p = np.asarray(predicted).ravel()
    if t.shape != p.shape:
        raise ValueError(f"truth {t.shape} and prediction {p.shape} differ in shape")
    ok = (t != MISSING_LABEL) & (p != MISSING_LABEL)
    t, p = t[ok], p[ok]
    return BinaryMetrics(
        tp=int(np.sum((t == 1) & (p == 1))),
        tn=int(np.sum((t == 0) & (p == 0))),
        fp=int(np.sum((t == 0) & (p == 1))),
        fn=int(np.sum((t == 1) & (p == 0))),
        n_missing=int(np.sum(~ok)),
    )
