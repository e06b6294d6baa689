"""MCM: frame-level (FL) P/NP labels from calibrated thresholds (the BFL rolling mode is ``harvestsim.bfl``).

Combination rule: each attribute of the set votes P when it lies on its P side of the threshold; FL = P when
more than half the attributes vote P. A tie (even-sized set, e.g. the 4-attribute *proposed* set 2-2) goes to
the sign of the summed margins, each margin being the distance to the threshold in units of the gap between
the two cluster centres. Rows with a NaN attribute get ``MISSING_LABEL``.
"""

from __future__ import annotations

import numpy as np

from harvestsim.activity import MISSING_LABEL
from harvestsim.errors import ConfigError

from .attributes import ATTRIBUTE_ROLES
from .calibration import Calibration

ATTRIBUTE_SETS: dict[str, tuple[str, ...]] = {
    "proposed": ("range_mag", "cs", "ori_max", "ori_min"),
    "i": ("range_mag", "ori_max", "ori_min"),
    "ii": ("range_mag",),
    "iii": ("ori_max", "ori_min"),
}
SET_TITLES: dict[str, str] = {
    "proposed": "Proposed (range mag, CS, max/min ori)",
    "i": "Variant (i) range mag + max/min ori",
    "ii": "Variant (ii) range mag",
    "iii": "Variant (iii) max/min ori",
}


class ThresholdClassifier:
    """FL classifier from a :class:`Calibration` over one attribute set (``ATTRIBUTE_SETS``)."""

    def __init__(self, calibration: Calibration, attribute_set: str = "proposed") -> None:
        if attribute_set not in ATTRIBUTE_SETS:
            raise ConfigError(f"unknown attribute set {attribute_set!r} (allowed: {', '.join(ATTRIBUTE_SETS)})")
        self.calibration = calibration
        self.attribute_set = attribute_set
        self._cols = [ATTRIBUTE_ROLES.index(r) for r in ATTRIBUTE_SETS[attribute_set]]

    def margins(self, attributes: np.ndarray) -> np.ndarray:
        """Per-attribute margins (n, len(set)); > 0 votes P."""
        x = np.asarray(attributes, np.float64).reshape(-1, len(ATTRIBUTE_ROLES))
        rule = self.calibration.threshold_rule
        return np.stack(
            [self.calibration.attribute(ATTRIBUTE_ROLES[c]).margin(x[:, c], rule) for c in self._cols], axis=1
        )

    def predict(self, attributes: np.ndarray) -> np.ndarray:
        """FL labels (n,) int8: 1 = P, 0 = NP, MISSING_LABEL where a used attribute is NaN."""
        return self.labels_from_margins(self.margins(attributes))

    @staticmethod
    def labels_from_margins(m: np.ndarray) -> np.ndarray:
        """The combination rule (module docstring) on per-attribute margins (n, len(set))."""
        votes = (m > 0).sum(axis=1)
        half = m.shape[1] / 2
        fl = np.where(votes > half, 1, np.where(votes < half, 0, (m.sum(axis=1) > 0).astype(int)))
        fl = fl.astype(np.int8)
        fl[~np.all(np.isfinite(m), axis=1)] = MISSING_LABEL
        return fl
