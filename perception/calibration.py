"""Calibration: per attribute a Gaussian KDE (ISJ bandwidth), K-means with silhouette for k = 2, 3, 4, the two
k=2 cluster centres and a threshold between them (midpoint or KDE antimode). Saved as versioned JSON.

Which k=2 cluster is Picking: from labels when given (the cluster holding the larger share of P frames), else the
paper's prior (Table II): P has the *lower* range of magnitude, CS and max orientation and the *higher* min
orientation. Thresholds always come from the k=2 centres, whatever k has the best silhouette.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

import numpy as np

from harvestsim.atomic import atomic_write_json
from harvestsim.errors import ConfigError, UserInputError

from .attributes import ATTRIBUTE_FORMS, ATTRIBUTE_ROLES, check_form

CALIBRATION_VERSION = 1
THRESHOLD_RULES = ("midpoint", "antimode")
K_VALUES = (2, 3, 4)
# Paper prior for "which side is P" when no labels are given: True = P lies below the threshold.
P_BELOW_PRIOR: dict[str, bool] = {"range_mag": True, "cs": True, "ori_max": True, "ori_min": False}


@dataclass(frozen=True)
class Kde:
    """A univariate density estimate on a grid, with the bandwidth and how it was chosen."""

    grid: np.ndarray
    density: np.ndarray
    bandwidth: float
    method: str  # "ISJ", or the fallback used: "silverman" or "constant"


def fit_kde(values: np.ndarray, n_grid: int = 512) -> Kde:
    """ISJ (Botev et al. 2010) KDE; falls back to Silverman's rule when ISJ fails, and to a narrow fixed
    bandwidth (1e-3 of the value's magnitude, at least 1e-6) for constant data."""
    from KDEpy import FFTKDE  # imported when fitting: loading scipy.signal costs every importer of perception ~1 s

    x = np.asarray(values, np.float64)
    x = x[np.isfinite(x)]
    if x.size == 0:
        raise UserInputError("cannot fit a KDE: no finite values")
    if np.ptp(x) == 0:
        bw, method = max(1e-6, 1e-3 * abs(float(x[0]))), "constant"
    else:
        method = "ISJ"
        try:
            with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
                bw = float(FFTKDE(bw="ISJ").fit(x).bw)
            if not np.isfinite(bw) or bw <= 0:
                raise ValueError("non-positive ISJ bandwidth")
        except (ValueError, ArithmeticError):
            bw, method = float(FFTKDE(bw="silverman").fit(x).bw), "silverman"
    pad = 3 * bw
    grid = np.linspace(x.min() - pad, x.max() + pad, n_grid)
    density = FFTKDE(bw=bw).fit(x).evaluate(grid)
    return Kde(grid, np.asarray(density, np.float64), bw, method)


def kmeans_silhouettes(
    values: np.ndarray, k_values: tuple[int, ...] = K_VALUES, seed: int = 0, sample: int = 2000
) -> dict[int, float]:
    """Silhouette of a 1-D K-means per k (NaN where there are fewer distinct values than k)."""
    from sklearn.cluster import KMeans
    from sklearn.metrics import silhouette_score

    x = np.asarray(values, np.float64).reshape(-1, 1)
    out: dict[int, float] = {}
    n_unique = np.unique(x).size
    for k in k_values:
        if n_unique <= k - 1 or n_unique < 2 or x.shape[0] <= k:
            out[k] = float("nan")
            continue
        labels = KMeans(k, n_init=10, random_state=seed).fit_predict(x)
        if np.unique(labels).size < 2:
            out[k] = float("nan")
            continue
        out[k] = float(silhouette_score(x, labels, sample_size=min(sample, x.shape[0]), random_state=seed))
    return out


def best_k(silhouettes: dict[int, float]) -> int | None:
    finite = {k: s for k, s in silhouettes.items() if np.isfinite(s)}
    return max(finite, key=finite.__getitem__) if finite else None


def antimode(kde: Kde, a: float, b: float) -> float | None:
    """The lowest-density grid point strictly between ``a`` and ``b``; None if there is no interior dip."""
    lo, hi = min(a, b), max(a, b)
    inside = (kde.grid > lo) & (kde.grid < hi)
    if inside.sum() < 3:
        return None
    i = int(np.argmin(np.where(inside, kde.density, np.inf)))
    if kde.density[i] >= min(np.interp(lo, kde.grid, kde.density), np.interp(hi, kde.grid, kde.density)):
        return None
    return float(kde.grid[i])


@dataclass(frozen=True)
class AttributeCalibration:
    """One attribute's calibration (all numbers in the attribute form's units)."""

    role: str
    column: str
    n_values: int
    bandwidth: float
    kde_method: str
    silhouettes: dict[int, float]
    best_k: int | None
    centre_p: float
    centre_np: float
    threshold_midpoint: float
    threshold_antimode: float  # equals the midpoint when the KDE has no dip between the centres
    p_below: bool
    p_side_from: str  # "labels" or "prior"

    def threshold(self, rule: str) -> float:
        return self.threshold_midpoint if rule == "midpoint" else self.threshold_antimode

    def margin(self, x: np.ndarray, rule: str) -> np.ndarray:
        """Signed distance to the threshold towards P, in units of the centre gap (> 0 votes P)."""
        gap = max(abs(self.centre_p - self.centre_np), 1e-12)
        d = (self.threshold(rule) - x) if self.p_below else (x - self.threshold(rule))
        return d / gap


def _fit_attribute(role: str, column: str, x: np.ndarray, y: np.ndarray | None, seed: int) -> tuple:
    ok = np.isfinite(x)
    xv = x[ok]
    if xv.size < 2:
        raise UserInputError(f"attribute {role} ({column}) has {xv.size} finite values; need at least 2 to calibrate")
    notes: list[str] = []
    kde = fit_kde(xv)
    if kde.method != "ISJ":
        notes.append(f"{role}: KDE bandwidth by {kde.method} fallback (ISJ failed or data constant)")
    sil = kmeans_silhouettes(xv, seed=seed)
    if np.unique(xv).size < 2:
        c0 = c1 = float(xv[0])
        member = np.zeros(xv.size, int)
        notes.append(f"{role}: constant values; threshold at the constant, attribute cannot separate classes")
    else:
        from sklearn.cluster import KMeans

        km = KMeans(2, n_init=10, random_state=seed).fit(xv.reshape(-1, 1))
        c0, c1 = (float(c) for c in km.cluster_centers_[:, 0])
        member = km.labels_
    low, high = (0, 1) if c0 <= c1 else (1, 0)
    centres = {0: c0, 1: c1}
    p_below, side_from = P_BELOW_PRIOR[role], "prior"
    if y is not None:
        yv = y[ok]
        share = [float(np.mean(yv[member == c] == 1)) if np.any(member == c) else np.nan for c in (low, high)]
        if np.all(np.isfinite(share)) and share[0] != share[1]:
            p_below, side_from = share[0] > share[1], "labels"
    centre_p, centre_np = (centres[low], centres[high]) if p_below else (centres[high], centres[low])
    mid = 0.5 * (centre_p + centre_np)
    anti = antimode(kde, centre_p, centre_np)
    cal = AttributeCalibration(
        role, column, int(xv.size), kde.bandwidth, kde.method, sil, best_k(sil), centre_p, centre_np,
        mid, mid if anti is None else anti, bool(p_below), side_from,
    )
    return cal, kde, notes


@dataclass(frozen=True)
class Calibration:
    """The fitted thresholds for one attribute form; ``threshold_rule`` picks midpoint or antimode."""

    form: str
    threshold_rule: str
    attributes: tuple[AttributeCalibration, ...]
    notes: tuple[str, ...] = ()
    version: int = CALIBRATION_VERSION
    kdes: tuple[Kde, ...] = field(default=(), compare=False, repr=False)  # not saved

    def attribute(self, role: str) -> AttributeCalibration:
        for a in self.attributes:
            if a.role == role:
                return a
        raise ConfigError(f"calibration has no attribute {role!r}")

    def with_rule(self, rule: str) -> Calibration:
        if rule not in THRESHOLD_RULES:
            raise ConfigError(f"threshold rule must be one of {', '.join(THRESHOLD_RULES)}, got {rule!r}")
        return Calibration(self.form, rule, self.attributes, self.notes, self.version, self.kdes)

    def to_dict(self) -> dict:
        d = {"kind": "harvestsim-perception-calibration", "version": self.version, "attribute_form": self.form,
             "columns": list(ATTRIBUTE_FORMS[self.form]), "threshold_rule": self.threshold_rule,
             "notes": list(self.notes), "attributes": []}
        for a in self.attributes:
            ad = asdict(a)
            ad["silhouettes"] = {str(k): (None if not np.isfinite(v) else v) for k, v in a.silhouettes.items()}
            d["attributes"].append(ad)
        return d

    def save(self, path: str | Path) -> Path:
        """Write the calibration JSON atomically."""
        return atomic_write_json(path, self.to_dict())


def fit_calibration(
    attributes: np.ndarray, form: str, labels: np.ndarray | None = None, rule: str = "midpoint", seed: int = 0
) -> Calibration:
    """Fit a :class:`Calibration` from attribute rows (n, 4) in ``ATTRIBUTE_ROLES`` order (NaN rows skipped per
    attribute); ``labels`` (n,) ActivityClass values decide which cluster is P."""
    check_form(form)
    x = np.asarray(attributes, np.float64)
    if x.ndim != 2 or x.shape[1] != len(ATTRIBUTE_ROLES):
        raise UserInputError(f"attributes must be (n, {len(ATTRIBUTE_ROLES)}), got {x.shape}")
    y = None if labels is None else np.asarray(labels)
    fitted, kdes, notes = [], [], []
    for j, (role, column) in enumerate(zip(ATTRIBUTE_ROLES, ATTRIBUTE_FORMS[form], strict=True)):
        cal, kde, n = _fit_attribute(role, column, x[:, j], y, seed)
        fitted.append(cal)
        kdes.append(kde)
        notes.extend(n)
    return Calibration(form, "midpoint", tuple(fitted), tuple(notes), kdes=tuple(kdes)).with_rule(rule)


def load_calibration(path: str | Path, expected_form: str | None = None) -> Calibration:
    """Read a calibration JSON, checking its kind, version and (if given) attribute form."""
    path = Path(path)
    try:
        d = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise UserInputError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno})") from None
    except UnicodeDecodeError:
        raise UserInputError(f"{path}: not a text (JSON) file") from None
    if not isinstance(d, dict) or d.get("kind") != "harvestsim-perception-calibration":
        raise UserInputError(f"{path}: not a harvestsim perception calibration file")
    if d.get("version") != CALIBRATION_VERSION:
        raise UserInputError(f"{path}: calibration version {d.get('version')} (this build reads {CALIBRATION_VERSION})")
    form = d.get("attribute_form")
    if not isinstance(form, str) or form not in ATTRIBUTE_FORMS or d.get("columns") != list(ATTRIBUTE_FORMS[form]):
        raise UserInputError(f"{path}: unknown attribute_form {form!r} or columns {d.get('columns')}")
    if expected_form is not None and form != expected_form:
        raise UserInputError(f"{path}: calibrated for attributes {form!r}, but {expected_form!r} was requested")
    entries = d.get("attributes")
    if not isinstance(entries, list):
        raise UserInputError(f"{path}: 'attributes' must be a list, got {type(entries).__name__}")
    attrs = tuple(_attribute_from_json(a, f"{path}: attributes[{i}]") for i, a in enumerate(entries))
    if tuple(a.role for a in attrs) != ATTRIBUTE_ROLES:
        raise UserInputError(f"{path}: attributes must be {ATTRIBUTE_ROLES}, got {tuple(a.role for a in attrs)}")
    notes = d.get("notes", [])
    if not isinstance(notes, list) or not all(isinstance(n, str) for n in notes):
        raise UserInputError(f"{path}: 'notes' must be a list of strings")
    rule = d.get("threshold_rule")
    if rule not in THRESHOLD_RULES:
        raise UserInputError(f"{path}: threshold_rule = {rule!r}: expected one of {', '.join(THRESHOLD_RULES)}")
    return Calibration(form, "midpoint", attrs, tuple(notes)).with_rule(rule)


_NUMBER_FIELDS = ("bandwidth", "centre_p", "centre_np", "threshold_midpoint", "threshold_antimode")
_TEXT_FIELDS = ("role", "column", "kde_method", "p_side_from")


def _finite_number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and bool(np.isfinite(value))


def _attribute_from_json(a: object, where: str) -> AttributeCalibration:
    """One attribute entry, every field type-checked: a string, null or NaN threshold, a ``"yes"`` p_below or a
    silhouette that is not a number is one line naming the field (a wrong value would silently miss every frame)."""
    if not isinstance(a, dict):
        raise UserInputError(f"{where}: expected an object, got {type(a).__name__}")
    wanted = {f.name for f in fields(AttributeCalibration)}
    missing, extra = sorted(wanted - set(a)), sorted(set(a) - wanted)
    if missing or extra:
        raise UserInputError(f"{where}: {'missing ' + ', '.join(missing) if missing else ''}"
                             f"{'; ' if missing and extra else ''}{'unknown ' + ', '.join(extra) if extra else ''}")

    def bad(name: str, expected: str) -> UserInputError:
        return UserInputError(f"{where}.{name} = {a[name]!r}: expected {expected}")

    for name in _TEXT_FIELDS:
        if not isinstance(a[name], str):
            raise bad(name, "a string")
    for name in _NUMBER_FIELDS:
        if not _finite_number(a[name]):
            raise bad(name, "a finite number")
    if a["bandwidth"] <= 0:
        raise bad("bandwidth", "a number > 0")
    if not isinstance(a["n_values"], int) or isinstance(a["n_values"], bool) or a["n_values"] < 0:
        raise bad("n_values", "an integer >= 0")
    if not isinstance(a["p_below"], bool):
        raise bad("p_below", "true or false")
    if a["best_k"] is not None and (not isinstance(a["best_k"], int) or a["best_k"] not in K_VALUES):
        raise bad("best_k", f"null or one of {', '.join(map(str, K_VALUES))}")
    sil = a["silhouettes"]
    if not isinstance(sil, dict):
        raise bad("silhouettes", "an object of k: silhouette")
    silhouettes: dict[int, float] = {}
    for k, v in sil.items():
        if not (isinstance(k, str) and k.isdigit() and int(k) in K_VALUES):
            raise UserInputError(f"{where}.silhouettes: key {k!r}: expected one of {', '.join(map(str, K_VALUES))}")
        if v is not None and not (_finite_number(v) and -1.0 <= v <= 1.0):
            raise UserInputError(f"{where}.silhouettes[{k!r}] = {v!r}: expected null or a number in [-1, 1]")
        silhouettes[int(k)] = np.nan if v is None else float(v)
    values = {name: float(a[name]) for name in _NUMBER_FIELDS}
    return AttributeCalibration(**{**a, **values, "silhouettes": silhouettes})
