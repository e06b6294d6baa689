"""FL confusion per ground-truth sub-activity and per MOR-height band (a distance proxy), and balanced accuracy.

A frame is *scored* when the picker is labelled and has an FL label (detected, with flow). Per sub-activity the
table gives the share of scored frames called P and the FL accuracy (P is correct for picking, NP for every other
sub-activity). Balanced accuracy = (TPR + TNR) / 2 with picking as the positive class.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from harvestsim.activity import ACTIVITY_CODES, Activity

HEIGHT_BANDS: tuple[tuple[str, float, float], ...] = (("<40", 0.0, 40.0), ("40-100", 40.0, 100.0),
                                                      (">100", 100.0, float("inf")))
SUBACTIVITY_NAMES: tuple[str, ...] = tuple(a.value for a in Activity)
_PICKING = ACTIVITY_CODES[Activity.PICKING]


@dataclass(frozen=True)
class CellScore:
    """One sub-activity (in one band): labelled frames, scored frames, share called P, FL accuracy."""

    frames: int
    scored: int
    called_p: float
    accuracy: float

    def as_dict(self) -> dict[str, float | int | None]:
        return {"frames": self.frames, "scored": self.scored, "called_p": _num(self.called_p),
                "accuracy": _num(self.accuracy)}


@dataclass(frozen=True)
class FlConfusion:
    """FL against the ground-truth sub-activity, overall and per MOR-height band."""

    per_activity: dict[str, CellScore]
    per_band: dict[str, dict[str, CellScore]]
    band_balanced: dict[str, float]
    tpr: float
    tnr: float
    balanced_accuracy: float
    accuracy: float
    scored_share: float  # scored / labelled frames

    def as_dict(self) -> dict:
        return {"per_activity": {k: v.as_dict() for k, v in self.per_activity.items()},
                "per_band": {b: {k: v.as_dict() for k, v in cells.items()} for b, cells in self.per_band.items()},
                "band_balanced_accuracy": {b: _num(v) for b, v in self.band_balanced.items()},
                "tpr": _num(self.tpr), "tnr": _num(self.tnr), "balanced_accuracy": _num(self.balanced_accuracy),
                "accuracy": _num(self.accuracy), "scored_share": _num(self.scored_share)}


def _num(v: float) -> float | None:
    return float(v) if np.isfinite(v) else None


def _cell(codes: np.ndarray, fl: np.ndarray, code: int) -> CellScore:
    sel = codes == code
    scored = sel & (fl >= 0)
    n = int(scored.sum())
    called = float((fl[scored] == 1).mean()) if n else float("nan")
    acc = called if code == _PICKING else (1.0 - called if n else float("nan"))
    return CellScore(int(sel.sum()), n, called, acc)


def _balanced(codes: np.ndarray, fl: np.ndarray) -> tuple[float, float, float, float]:
    scored = (codes >= 0) & (fl >= 0)
    pos, neg = scored & (codes == _PICKING), scored & (codes != _PICKING)
    tpr = float((fl[pos] == 1).mean()) if pos.any() else float("nan")
    tnr = float((fl[neg] == 0).mean()) if neg.any() else float("nan")
    truth = (codes[scored] == _PICKING).astype(int)
    acc = float((fl[scored] == truth).mean()) if scored.any() else float("nan")
    return tpr, tnr, float(np.nanmean([tpr, tnr])) if np.isfinite([tpr, tnr]).any() else float("nan"), acc


def fl_confusion(gt_activity: np.ndarray, fl: np.ndarray, mor_height: np.ndarray | None = None) -> FlConfusion:
    """Score FL labels (P = 1, NP = 0, -1 missing) against activity codes (-1 unlabelled), any equal shapes;
    ``mor_height`` (px, NaN undetected) splits the table by band."""
    codes, fl = np.asarray(gt_activity).ravel(), np.asarray(fl).ravel()
    per_activity = {name: _cell(codes, fl, c) for c, name in enumerate(SUBACTIVITY_NAMES)}
    per_band: dict[str, dict[str, CellScore]] = {}
    band_bal: dict[str, float] = {}
    if mor_height is not None:
        h = np.asarray(mor_height, np.float64).ravel()
        for band, lo, hi in HEIGHT_BANDS:
            inside = (h >= lo) & (h < hi)
            c = np.where(inside, codes, -1)
            per_band[band] = {name: _cell(c, fl, k) for k, name in enumerate(SUBACTIVITY_NAMES)}
            band_bal[band] = _balanced(c, fl)[2]
    tpr, tnr, bal, acc = _balanced(codes, fl)
    labelled = codes >= 0
    scored = float(((fl >= 0) & labelled).sum() / max(int(labelled.sum()), 1))
    return FlConfusion(per_activity, per_band, band_bal, tpr, tnr, bal, acc, scored)


def _pct(v: float) -> str:
    return "  –  " if not np.isfinite(v) else f"{100 * v:5.1f}"


def format_confusion(conf: FlConfusion, title: str = "") -> str:
    """A readable table: per sub-activity (rows) the scored frames and FL accuracy, overall and per band."""
    bands = list(conf.per_band)
    head = f"{'sub-activity':<12}{'frames':>8}{'called P':>9}{'FL acc':>8}" + "".join(
        f"{'acc ' + b:>12}" for b in bands)
    lines = [title] if title else []
    lines.append(head)
    for name, cell in conf.per_activity.items():
        if cell.frames == 0:
            continue
        row = f"{name:<12}{cell.scored:>8}{_pct(cell.called_p):>9}{_pct(cell.accuracy):>8}"
        for b in bands:
            c = conf.per_band[b][name]
            row += f"{_pct(c.accuracy) + f' ({c.scored})':>12}"
        lines.append(row)
    bal = f"balanced accuracy {_pct(conf.balanced_accuracy)} % (TPR {_pct(conf.tpr)}, TNR {_pct(conf.tnr)}; " \
          f"positive = picking; scored {_pct(conf.scored_share)} % of labelled frames)"
    if bands:
        bal += "; per band " + ", ".join(f"{b}: {_pct(conf.band_balanced[b])}" for b in bands)
    lines.append(bal)
    return "\n".join(lines)


@dataclass(frozen=True)
class DetectedShares:
    """One sub-activity over the frames where the picker was detected: shares called right, undecided (P(picking)
    inside the undecided band), without a label (no flow yet), called wrong, and right had the band been off
    (an undecided frame is then NP: its P(picking) is below the threshold)."""

    detected: int
    right: float
    undecided: float
    unlabelled: float
    wrong: float
    right_without_band: float


def detected_shares(gt_activity: np.ndarray, fl: np.ndarray, detected: np.ndarray,
                    undecided: np.ndarray) -> dict[str, DetectedShares]:
    """Per sub-activity :class:`DetectedShares`: the strict reading of the FL targets ("idle frames called NP"),
    where a frame left undecided counts as not called, beside what the classifier itself says."""
    codes, fl = np.asarray(gt_activity).ravel(), np.asarray(fl).ravel()
    det, und = np.asarray(detected, bool).ravel(), np.asarray(undecided, bool).ravel() & (fl < 0)
    out = {}
    for c, name in enumerate(SUBACTIVITY_NAMES):
        sel = det & (codes == c)
        n = int(sel.sum())
        if not n:
            continue
        want = 1 if c == _PICKING else 0
        f, u = fl[sel], und[sel]
        right, wrong = float((f == want).mean()), float(((f >= 0) & (f != want)).mean())
        undecided, unlabelled = float(u.mean()), float(((f < 0) & ~u).mean())
        without = float(((f == want) | (u & (want == 0))).mean())
        out[name] = DetectedShares(n, right, undecided, unlabelled, wrong, without)
    return out


def format_detected_shares(shares: dict[str, DetectedShares], title: str = "") -> str:
    """A readable table of :func:`detected_shares` (%)."""
    lines = [title] if title else []
    lines.append(f"{'sub-activity':<12}{'detected':>9}{'right':>7}{'undecided':>10}{'no label':>9}{'wrong':>7}"
                 f"{'right without band':>20}")
    for name, s in shares.items():
        lines.append(f"{name:<12}{s.detected:>9}{_pct(s.right):>7}{_pct(s.undecided):>10}{_pct(s.unlabelled):>9}"
                     f"{_pct(s.wrong):>7}{_pct(s.right_without_band):>20}")
    return "\n".join(lines)
