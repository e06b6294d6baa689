"""The paper's attribute vector, in its raw form and in a camera-transferable normalised form.

Both forms have the same four roles, in the paper's Table II order: range of flow magnitude, Correlation
Sensitivity, max and min of orientation. ``paper``: px/frame, raw min/max. ``normalised``: MOR heights per second
and 5th/95th percentiles (orientation needs no scaling).
"""

from __future__ import annotations

import numpy as np

from harvestsim.errors import ConfigError

from .descriptors import DESCRIPTOR_INDEX

ATTRIBUTE_ROLES: tuple[str, ...] = ("range_mag", "cs", "ori_max", "ori_min")
ATTRIBUTE_FORMS: dict[str, tuple[str, ...]] = {
    "paper": ("mag_range", "cs", "ori_max", "ori_min"),
    "normalised": ("nmag_prange", "ncs", "ori_p95", "ori_p5"),
}
DEFAULT_FORM = "normalised"
ROLE_UNITS: dict[str, dict[str, str]] = {
    "paper": {"range_mag": "px/frame", "cs": "px·deg/frame", "ori_max": "deg", "ori_min": "deg"},
    "normalised": {"range_mag": "MOR h/s", "cs": "MOR h·deg/s", "ori_max": "deg", "ori_min": "deg"},
}


def check_form(form: str) -> str:
    if form not in ATTRIBUTE_FORMS:
        raise ConfigError(f"unknown attribute form {form!r} (allowed: {', '.join(ATTRIBUTE_FORMS)})")
    return form


def attributes_of(descriptors: np.ndarray, form: str = DEFAULT_FORM) -> np.ndarray:
    """Select the four attributes (..., 4) from descriptor vectors (..., n_descriptors)."""
    cols = [DESCRIPTOR_INDEX[name] for name in ATTRIBUTE_FORMS[check_form(form)]]
    return np.asarray(descriptors)[..., cols]
