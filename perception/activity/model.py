"""``ActivityClassifier``: a window classifier predicting the sub-activity, with P/NP derived from it.

scikit-learn style: ``fit(X, y)`` on window rows (``WindowConfig.feature_names()``) and ground-truth activity codes
(``harvestsim.activity.ACTIVITY_CODES``), ``predict_proba`` (distribution over ``SUBACTIVITIES``),
``predict_subactivity`` and ``predict`` (FL: P = 1 when P(picking) > ``threshold``, else NP = 0). The default
estimator is a seeded ``HistGradientBoostingClassifier`` (it takes NaN features natively).

Sample weights (``weighting``, ``perception.activity.weighting``): by default (``pnp``) picking frames together weigh
as much as all not-picking frames, and the not-picking weight is split equally over the NP sub-activities present,
so ``threshold`` = 0.5 is the balanced-accuracy point of the P/NP decision; ``subactivity`` weighs every
sub-activity the same (rare idle frames as much as the many picking ones).

Saved whole: the estimator with joblib (``PATH``) and a JSON sidecar (``PATH`` with ``.json``: feature names,
windows, version, threshold, training data description, scores). Inference never reads ground truth.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import joblib
import numpy as np
from sklearn.ensemble import HistGradientBoostingClassifier
from threadpoolctl import threadpool_limits

from harvestsim.activity import MISSING_LABEL, Activity
from harvestsim.atomic import atomic_open, atomic_write_json
from harvestsim.errors import ConfigError, UserInputError

from .weighting import PICKING_CODE, balanced_weights, check_weighting
from .windows import WindowConfig, has_flow_in_window

MODEL_VERSION = 2  # 2: the joblib file holds the estimator and our quantile bin edges
SUBACTIVITIES: tuple[str, ...] = tuple(a.value for a in Activity)  # column order of predict_proba
N_CLASSES = len(SUBACTIVITIES)


def quantile_edges(X: np.ndarray, max_bins: int) -> list[np.ndarray]:
    """Per feature, at most ``max_bins - 1`` cut points at unweighted quantiles of its finite values. We bin
    ourselves: scikit-learn's weighted binning (with sample weights) costs ~1 s per feature on 20 k rows."""
    qs = np.linspace(0.0, 1.0, max_bins + 1)[1:-1]
    edges = []
    for j in range(X.shape[1]):
        v = X[:, j][np.isfinite(X[:, j])]
        edges.append(np.unique(np.quantile(v, qs)) if v.size else np.zeros(0))  # empty: see quantise
    return edges


def pad_edges(edges: list[np.ndarray]) -> np.ndarray:
    """Cut points as one (n_features, width) array, padded with +inf."""
    padded = np.full((len(edges), max((e.size for e in edges), default=0)), np.inf)
    for j, e in enumerate(edges):
        padded[j, : e.size] = e
    return padded


def quantise(X: np.ndarray, edges: list[np.ndarray], padded: np.ndarray | None = None) -> np.ndarray:
    """Bin index per value (the number of cut points below it), NaN kept: what the estimator is fitted on."""
    out = np.empty(X.shape, np.float64)
    if X.shape[0] <= 64:  # a frame's few rows: one broadcast comparison against the padded cut points
        padded = pad_edges(edges) if padded is None else padded
        out[:] = (X[:, :, None] > padded[None]).sum(axis=2)
    else:
        for j, e in enumerate(edges):
            out[:, j] = np.searchsorted(e, X[:, j], side="left")
    out[np.isnan(X)] = np.nan
    for j, e in enumerate(edges):  # a feature never finite in training carries nothing: a constant
        if e.size == 0:
            out[:, j] = 0.0
    return out


class CompiledTrees:
    """The fitted boosting ensemble as flat arrays, evaluated for all trees at once with numpy: the same decisions
    as scikit-learn's predictor (``x <= threshold`` goes left, NaN follows ``missing_go_to_left``), several times
    faster for the few rows a frame has (scikit-learn visits its trees one by one)."""

    def __init__(self, estimator: HistGradientBoostingClassifier) -> None:
        trees = [t.nodes for it in estimator._predictors for t in it]
        if any(t["is_categorical"].any() for t in trees):  # pragma: no cover - we never fit categorical features
            raise ConfigError("compiled trees support numeric features only")
        nodes = np.concatenate(trees)
        offsets = np.cumsum([0] + [len(t) for t in trees[:-1]])
        offset = np.repeat(offsets, [len(t) for t in trees])
        here = np.arange(nodes.size)
        leaf = nodes["is_leaf"].astype(bool)
        self.feature = np.where(leaf, 0, nodes["feature_idx"]).astype(np.int64)
        self.threshold = np.where(leaf, np.inf, nodes["num_threshold"])
        self.missing_left = nodes["missing_go_to_left"].astype(bool) | leaf
        self.left = np.where(leaf, here, offset + nodes["left"]).astype(np.int64)  # leaves point to themselves
        self.right = np.where(leaf, here, offset + nodes["right"]).astype(np.int64)
        self.value = nodes["value"].astype(np.float64)
        self.roots = offsets.astype(np.int64)[None, :]
        self.depth = int(nodes["depth"].max())
        self.per_iteration = int(estimator.n_trees_per_iteration_)
        self.baseline = np.asarray(estimator._baseline_prediction, np.float64).reshape(1, -1)

    def raw(self, X: np.ndarray) -> np.ndarray:
        """Summed leaf values (n, trees per iteration) plus the baseline."""
        n, f = X.shape
        flat = np.ascontiguousarray(X, np.float64).ravel()
        base = (np.arange(n) * f)[:, None]
        node = np.repeat(self.roots, n, axis=0)
        for _ in range(self.depth):
            x = flat[base + self.feature[node]]
            left = (x <= self.threshold[node]) | (np.isnan(x) & self.missing_left[node])
            node = np.where(left, self.left[node], self.right[node])
        values = self.value[node].reshape(n, -1, self.per_iteration)
        return values.sum(axis=1) + self.baseline

    def predict_proba(self, X: np.ndarray) -> np.ndarray:
        raw = self.raw(np.asarray(X, np.float64))
        if self.per_iteration == 1:  # binary: logistic
            p = 1.0 / (1.0 + np.exp(-raw[:, 0]))
            return np.stack([1.0 - p, p], axis=1)
        z = np.exp(raw - raw.max(axis=1, keepdims=True))
        return z / z.sum(axis=1, keepdims=True)


class ActivityClassifier:
    """Sub-activity from causal window features of one track; ``predict`` gives FL P/NP from it."""

    inputs = "windows"  # what run_pipeline feeds it: window rows (not the paper's 4 attributes)

    def __init__(self, window: WindowConfig | None = None, seed: int = 0, threshold: float = 0.5,
                 max_iter: int = 80, learning_rate: float = 0.05, max_leaf_nodes: int = 8,
                 min_samples_leaf: int = 300, l2_regularization: float = 10.0, max_bins: int = 255,
                 weighting: str = "pnp", np_threshold: float | None = None) -> None:
        if not 0 < threshold < 1:
            raise ConfigError(f"activity classifier threshold must be in (0, 1), got {threshold}")
        check_np_threshold(np_threshold, threshold)
        if max_iter < 1 or max_leaf_nodes < 2 or min_samples_leaf < 1 or learning_rate <= 0 or \
                not 2 <= max_bins <= 255:
            raise ConfigError("activity classifier: max_iter >= 1, max_leaf_nodes >= 2, min_samples_leaf >= 1, "
                              "learning_rate > 0 and max_bins in [2, 255] are required")
        check_weighting(weighting)
        self.window = window or WindowConfig()
        self.seed, self.threshold, self.weighting = int(seed), float(threshold), str(weighting)
        # NP only when P(picking) <= np_threshold; above it and up to threshold the frame is undecided (None: never)
        self.np_threshold = None if np_threshold is None else float(np_threshold)
        self.params = {"max_iter": int(max_iter), "learning_rate": float(learning_rate),
                       "max_leaf_nodes": int(max_leaf_nodes), "min_samples_leaf": int(min_samples_leaf),
                       "l2_regularization": float(l2_regularization), "max_bins": int(max_bins)}
        self.feature_names: tuple[str, ...] = self.window.feature_names()
        self.estimator: HistGradientBoostingClassifier | None = None
        self.classes_: np.ndarray = np.zeros(0, np.int64)
        self.metadata: dict[str, Any] = {}
        self.edges: list[np.ndarray] = []
        self._compiled: CompiledTrees | None = None
        self._padded: np.ndarray | None = None

    # ---- fitting -------------------------------------------------------------------------------------------
    def fit(self, X: np.ndarray, y: np.ndarray, metadata: Mapping[str, Any] | None = None) -> ActivityClassifier:
        """Fit on window rows ``X`` (n, n_features) and activity codes ``y`` (n,); rows with ``y < 0`` or no flow
        in their window are left out."""
        X, y = self._check_x(X), np.asarray(y).ravel()
        if y.shape[0] != X.shape[0]:
            raise UserInputError(f"activity classifier: {X.shape[0]} rows but {y.shape[0]} labels")
        keep = (y >= 0) & (y < N_CLASSES) & has_flow_in_window(X)
        X, y = X[keep], y[keep].astype(np.int64)
        if y.size < 10 or np.unique(y).size < 2:
            raise UserInputError(f"activity classifier: need labelled rows of at least two sub-activities "
                                 f"(have {y.size} rows, {np.unique(y).size} sub-activities)")
        self.estimator = HistGradientBoostingClassifier(random_state=self.seed, early_stopping=False,
                                                        **self.params)
        self.edges = quantile_edges(X, self.params["max_bins"])
        # one OpenMP thread: on a shared 2-core machine its spinning threads made fits ~100x slower
        with threadpool_limits(1, user_api="openmp"):
            self.estimator.fit(quantise(X, self.edges), y, sample_weight=balanced_weights(y, self.weighting))
        self.classes_ = np.asarray(self.estimator.classes_, np.int64)
        self._compiled, self._padded = CompiledTrees(self.estimator), pad_edges(self.edges)
        counts = {SUBACTIVITIES[c]: int((y == c).sum()) for c in range(N_CLASSES)}
        self.metadata = {"training_rows": int(y.size), "rows_per_subactivity": counts, **(metadata or {})}
        return self

    # ---- inference -----------------------------------------------------------------------------------------
    def _check_x(self, X: np.ndarray) -> np.ndarray:
        X = np.asarray(X, np.float64)
        X = X.reshape(1, -1) if X.ndim == 1 else X.reshape(-1, X.shape[-1])
        if X.shape[1] != len(self.feature_names):
            raise UserInputError(f"activity classifier expects {len(self.feature_names)} window features, "
                                 f"got {X.shape[1]}")
        return X

    def predict_proba(self, X: np.ndarray) -> np.ndarray:
        """(n, len(SUBACTIVITIES)) sub-activity distribution; NaN rows where the window holds no flow."""
        if self.estimator is None:
            raise UserInputError("activity classifier is not fitted")
        X = self._check_x(X)
        out = np.full((X.shape[0], N_CLASSES), np.nan)
        ok = has_flow_in_window(X)
        if ok.any():
            out[ok] = 0.0
            if self._compiled is None:
                self._compiled, self._padded = CompiledTrees(self.estimator), pad_edges(self.edges)
            q = quantise(X[ok], self.edges, self._padded)
            out[np.ix_(ok, self.classes_)] = self._compiled.predict_proba(q)
        return out

    def labels_from_proba(self, proba: np.ndarray) -> np.ndarray:
        """FL (int8): P = 1 when P(picking) > threshold, NP = 0 when it is <= ``np_threshold`` (default: the same
        threshold), ``MISSING_LABEL`` for NaN rows and for the undecided ones in between: they do not vote in the
        BFL, which keeps its decision (``harvestsim.bfl`` rules 2 and 4)."""
        p = np.asarray(proba, np.float64).reshape(-1, N_CLASSES)[:, PICKING_CODE]
        out = np.where(p > self.threshold, 1, 0).astype(np.int8)
        out[~np.isfinite(p)] = MISSING_LABEL
        if self.np_threshold is not None:
            out[(p > self.np_threshold) & (p <= self.threshold)] = MISSING_LABEL
        return out

    def predict(self, X: np.ndarray) -> np.ndarray:
        """FL labels (n,) int8 derived from the sub-activity distribution (see ``labels_from_proba``)."""
        return self.labels_from_proba(self.predict_proba(X))

    def predict_subactivity(self, X: np.ndarray) -> np.ndarray:
        """Most probable activity code (n,) int8, ``MISSING_LABEL`` where the window holds no flow."""
        proba = self.predict_proba(X)
        ok = np.all(np.isfinite(proba), axis=1)
        out = np.full(proba.shape[0], MISSING_LABEL, np.int8)
        out[ok] = np.argmax(proba[ok], axis=1)
        return out

    # ---- persistence ---------------------------------------------------------------------------------------
    def describe(self) -> dict[str, Any]:
        """The JSON sidecar's content."""
        return {"kind": "harvestsim-activity-classifier", "version": MODEL_VERSION,
                "estimator": "sklearn.HistGradientBoostingClassifier", "params": self.params, "seed": self.seed,
                "threshold": self.threshold, "np_threshold": self.np_threshold, "p_rule": P_RULE,
                "weighting": self.weighting,
                "window": self.window.to_dict(), "subactivities": list(SUBACTIVITIES),
                "classes": [int(c) for c in self.classes_], "feature_names": list(self.feature_names),
                "metadata": _json_safe(self.metadata)}

    def save(self, path: str | Path) -> Path:
        """Write ``path`` (joblib estimator) and its ``.json`` sidecar atomically."""
        if self.estimator is None:
            raise UserInputError("activity classifier is not fitted: nothing to save")
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        with atomic_open(path, "wb") as fh:
            joblib.dump({"estimator": self.estimator, "edges": self.edges}, fh, compress=3)
        atomic_write_json(sidecar_path(path), self.describe())
        return path

    @classmethod
    def load(cls, path: str | Path) -> ActivityClassifier:
        """Read a model written by ``save``; a clear error when it is missing or was made for other features."""
        path = Path(path)
        side = sidecar_path(path)
        if not path.is_file() or not side.is_file():
            raise UserInputError(f"{path}: activity model or its sidecar {side.name} is missing")
        try:
            meta = json.loads(side.read_text())
            window = WindowConfig(**meta["window"])
            model = cls(window=window, seed=meta["seed"], threshold=meta["threshold"],
                        weighting=meta.get("weighting", "pnp"), np_threshold=meta.get("np_threshold"),
                        **meta["params"])
            names = tuple(meta["feature_names"])
        except (OSError, ValueError, KeyError, TypeError, ConfigError) as exc:
            raise UserInputError(f"{side}: unreadable activity model sidecar ({exc})") from None
        if meta.get("version") != MODEL_VERSION or names != window.feature_names():
            raise UserInputError(f"{path}: activity model was made for other features (version "
                                 f"{meta.get('version')}); retrain it with `harvestsim activity train`")
        try:
            saved = joblib.load(path)
            model.estimator, model.edges = saved["estimator"], [np.asarray(e, np.float64) for e in saved["edges"]]
        except Exception as exc:  # joblib raises many kinds on a truncated file
            raise UserInputError(f"{path}: unreadable activity model ({exc})") from None
        model.classes_ = np.asarray(meta["classes"], np.int64)
        model.metadata = dict(meta.get("metadata") or {})
        return model


P_RULE = ("P when P(picking) > threshold; NP when P(picking) <= np_threshold (null: the same threshold); "
          "undecided (FL missing, no BFL vote) in between")


def band_within(np_threshold: float | None, threshold: float) -> float | None:
    """``np_threshold`` clipped to ``threshold`` (a band above the P threshold is no band at all); None stays."""
    return None if np_threshold is None else min(float(np_threshold), float(threshold))


def check_np_threshold(np_threshold: float | None, threshold: float) -> None:
    """``np_threshold`` must be None or in (0, threshold]: a ConfigError naming both otherwise."""
    if np_threshold is not None and not (isinstance(np_threshold, int | float) and 0 < np_threshold <= threshold):
        raise ConfigError(f"activity classifier np_threshold must be None or in (0, threshold = {threshold}], "
                          f"got {np_threshold!r}")


def sidecar_path(path: str | Path) -> Path:
    return Path(path).with_suffix(".json")


def _json_safe(value: Any) -> Any:
    """Strict-JSON copy: NaN / inf become None, numpy scalars become Python numbers."""
    if isinstance(value, Mapping):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value
