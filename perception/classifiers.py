"""Learned FL classifiers (the paper's named future work) on the same per-frame descriptors.

``FrameClassifier``: scikit-learn logistic regression or gradient boosting on one frame's descriptors.
``TemporalClassifier``: a tiny seeded torch GRU over the last ``window`` frames of a picker's descriptors
(missing frames are zeros plus a missing flag). Both predict ``MISSING_LABEL`` where the frame has no flow.
"""

from __future__ import annotations

import numpy as np
import torch
from sklearn.ensemble import GradientBoostingClassifier
from sklearn.linear_model import LogisticRegression
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler
from torch import nn

from harvestsim.activity import MISSING_LABEL
from harvestsim.errors import ConfigError, UserInputError

from .descriptors import DESCRIPTOR_NAMES

FEATURE_NAMES: tuple[str, ...] = tuple(n for n in DESCRIPTOR_NAMES if n != "n_features")
_FEATURE_COLS = [DESCRIPTOR_NAMES.index(n) for n in FEATURE_NAMES]
LEARNED_KINDS = ("logreg", "gboost")


def features_of(descriptors: np.ndarray) -> np.ndarray:
    """Learned-classifier inputs (..., len(FEATURE_NAMES)) from descriptor vectors."""
    return np.asarray(descriptors, np.float64)[..., _FEATURE_COLS]


def _check_training(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    ok = np.all(np.isfinite(x), axis=1) & (y >= 0)
    if ok.sum() < 4 or np.unique(y[ok]).size < 2:
        raise UserInputError(f"need labelled frames of both classes to train a classifier (have {int(ok.sum())})")
    return x[ok], y[ok]


class FrameClassifier:
    """Per-frame P/NP from descriptor rows; ``kind`` is ``logreg`` or ``gboost``."""

    def __init__(self, kind: str = "logreg", seed: int = 0) -> None:
        if kind not in LEARNED_KINDS:
            raise ConfigError(f"unknown classifier {kind!r} (allowed: {', '.join(LEARNED_KINDS)})")
        self.kind = kind
        if kind == "logreg":
            self.model = make_pipeline(StandardScaler(), LogisticRegression(max_iter=2000, random_state=seed))
        else:
            self.model = GradientBoostingClassifier(n_estimators=100, max_depth=3, random_state=seed)

    def fit(self, descriptors: np.ndarray, labels: np.ndarray) -> FrameClassifier:
        x, y = _check_training(features_of(descriptors).reshape(-1, len(FEATURE_NAMES)), np.asarray(labels).ravel())
        self.model.fit(x, y)
        return self

    def predict(self, descriptors: np.ndarray) -> np.ndarray:
        x = features_of(descriptors).reshape(-1, len(FEATURE_NAMES))
        out = np.full(x.shape[0], MISSING_LABEL, np.int8)
        ok = np.all(np.isfinite(x), axis=1)
        if ok.any():
            out[ok] = self.model.predict(x[ok]).astype(np.int8)
        return out


class _Gru(nn.Module):
    def __init__(self, n_in: int, hidden: int) -> None:
        super().__init__()
        self.gru = nn.GRU(n_in, hidden, batch_first=True)
        self.head = nn.Linear(hidden, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out, _ = self.gru(x)
        return self.head(out[:, -1]).squeeze(-1)


class TemporalClassifier:
    """Tiny GRU over windows of per-frame descriptors of one picker (CPU, seeded, a few seconds to train)."""

    def __init__(self, window: int = 8, hidden: int = 16, epochs: int = 40, seed: int = 0) -> None:
        if window < 1 or hidden < 1 or epochs < 1:
            raise ConfigError("temporal classifier window, hidden and epochs must be >= 1")
        self.window, self.hidden, self.epochs, self.seed = window, hidden, epochs, seed
        self._mean = self._std = None
        self._net: _Gru | None = None

    def _windows(self, stream: np.ndarray) -> np.ndarray:
        """(T, window, F + 1) standardised windows ending at each frame; NaN frames → zeros, flag 1."""
        x = features_of(stream)
        missing = ~np.all(np.isfinite(x), axis=1)
        z = np.where(missing[:, None], 0.0, (np.nan_to_num(x) - self._mean) / self._std)
        z = np.concatenate([z, missing[:, None].astype(np.float64)], axis=1)
        padded = np.concatenate([np.zeros((self.window - 1, z.shape[1])), z])
        padded[: self.window - 1, -1] = 1.0
        idx = np.arange(z.shape[0])[:, None] + np.arange(self.window)[None, :]
        return padded[idx].astype(np.float32)

    def fit(self, streams: list[np.ndarray], labels: list[np.ndarray]) -> TemporalClassifier:
        """``streams``: per-picker descriptor sequences (T, n_descriptors); ``labels``: (T,) classes."""
        allx = np.concatenate([features_of(s) for s in streams])
        ally = np.concatenate(labels)
        _check_training(allx, ally)
        finite = allx[np.all(np.isfinite(allx), axis=1)]
        self._mean, self._std = finite.mean(axis=0), finite.std(axis=0) + 1e-9
        xs, ys = [], []
        for s, y in zip(streams, labels, strict=True):
            w = self._windows(s)
            ok = (np.asarray(y) >= 0) & (w[:, -1, -1] == 0)
            xs.append(w[ok])
            ys.append(np.asarray(y)[ok])
        x = torch.from_numpy(np.concatenate(xs))
        y = torch.from_numpy(np.concatenate(ys).astype(np.float32))
        gen = torch.Generator().manual_seed(self.seed)
        torch.manual_seed(self.seed)
        self._net = _Gru(x.shape[2], self.hidden)
        opt = torch.optim.Adam(self._net.parameters(), lr=1e-2)
        loss_fn = nn.BCEWithLogitsLoss()
        for _ in range(self.epochs):
            for batch in torch.randperm(len(x), generator=gen).split(64):
                opt.zero_grad()
                loss = loss_fn(self._net(x[batch]), y[batch])
                loss.backward()
                opt.step()
        return self

    def predict(self, stream: np.ndarray) -> np.ndarray:
        """(T,) int8 labels for one picker's descriptor sequence."""
        if self._net is None:
            raise UserInputError("temporal classifier is not fitted")
        w = self._windows(stream)
        with torch.no_grad():
            p = (self._net(torch.from_numpy(w)) > 0).numpy().astype(np.int8)
        p[w[:, -1, -1] == 1] = MISSING_LABEL
        return p
