"""The paper-style Markdown report: Tables I–III beside the paper's numbers, Fig. 5 (KDEs), Fig. 6 (timelines)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from harvestsim.atomic import atomic_save_figure, atomic_write_text

from .attributes import ATTRIBUTE_ROLES, ROLE_UNITS
from .calibration import K_VALUES, Calibration
from .evaluation import Score
from .mcm import ATTRIBUTE_SETS, SET_TITLES, ThresholdClassifier
from .pipeline import VideoPerception

ROLE_TITLES = {"range_mag": "Range of magnitude", "cs": "Mean CS", "ori_max": "Max orientation",
               "ori_min": "Min orientation"}
# The seed paper's own numbers (their data, their camera), quoted for comparison only.
PAPER_SILHOUETTE_K2 = {"range_mag": 0.65, "cs": 0.90, "ori_max": 0.87, "ori_min": 0.87}
PAPER_CENTRES = {"NP": (1550.49, 3433.18, 176.55, 3.47), "P": (708.78, 675.95, 104.82, 79.65)}
PAPER_TABLE_III = {"proposed": (84.18, 89.06, 75.00), "i": (50.51, 90.23, 40.12), "ii": (66.33, 94.52, 49.59),
                   "iii": (60.20, 82.72, 44.35)}
LEARNED_TITLES = {"logreg": "Learned: logistic regression (all descriptors)",
                  "gboost": "Learned: gradient boosting (all descriptors)",
                  "gru": "Learned: GRU over 8-frame windows (torch)",
                  "activity": "Shipped activity model (temporal windows, sub-activities; never fitted on these clips)",
                  "activity-lag": "Shipped activity model, each label decided half a short window later (offline)",
                  "activity-clips": "Activity model fitted on paper-preset clips of other seeds (`clips`; causal)"}


def _pct(x: float) -> str:
    return "n/a" if not np.isfinite(x) else f"{100 * x:.2f}"


def _num(x: float) -> str:
    return "n/a" if x is None or not np.isfinite(x) else f"{x:.3g}" if abs(x) < 1000 else f"{x:.1f}"


def table_i(cal: Calibration) -> str:
    head = "| Attribute | " + " | ".join(f"k={k}" for k in K_VALUES) + " | best k | paper k=2 |\n"
    head += "|---|" + "---|" * (len(K_VALUES) + 2) + "\n"
    for a in cal.attributes:
        sil = " | ".join(_num(a.silhouettes[k]) for k in K_VALUES)
        head += f"| {ROLE_TITLES[a.role]} | {sil} | {a.best_k or 'n/a'} | {PAPER_SILHOUETTE_K2[a.role]:.2f} |\n"
    return head


def table_ii(cal: Calibration) -> str:
    units = ROLE_UNITS[cal.form]
    s = "| Attribute (unit) | NP centre | P centre | threshold (" + cal.threshold_rule + ") | P side | " \
        "paper NP | paper P |\n|---|---|---|---|---|---|---|\n"
    for i, a in enumerate(cal.attributes):
        side = ("below" if a.p_below else "above") + f" ({a.p_side_from})"
        s += (f"| {ROLE_TITLES[a.role]} ({units[a.role]}) | {_num(a.centre_np)} | {_num(a.centre_p)} | "
              f"{_num(a.threshold(cal.threshold_rule))} | {side} | {PAPER_CENTRES['NP'][i]} | "
              f"{PAPER_CENTRES['P'][i]} |\n")
    return s


def table_iii(scores: dict[str, Score]) -> str:
    s = ("| Classifier | ACC | TNR | TPR | BFL ACC | frames | paper ACC / TNR / TPR |\n"
         "|---|---|---|---|---|---|---|\n")
    for name, sc in scores.items():
        title = SET_TITLES.get(name) or LEARNED_TITLES.get(name, name)
        paper = " / ".join(f"{v:.2f}" for v in PAPER_TABLE_III[name]) if name in PAPER_TABLE_III else "—"
        s += (f"| {title} | {_pct(sc.fl.accuracy)} | {_pct(sc.fl.tnr)} | {_pct(sc.fl.tpr)} | "
              f"{_pct(sc.bfl.accuracy)} | {sc.fl.n} | {paper} |\n")
    return s


def table_votes(classifier: ThresholdClassifier, results: list[VideoPerception]) -> str:
    """Where a threshold set goes wrong: per ground-truth sub-activity, the share of scored frames called P and the
    share on the P side of each attribute's threshold (needs the videos' sub-activity labels)."""
    from harvestsim.activity import ACTIVITY_BY_CODE

    labelled = [r for r in results if r.gt_activity is not None]
    roles = ATTRIBUTE_SETS[classifier.attribute_set]
    head = ("| Sub-activity | frames | called P | " + " | ".join(f"{ROLE_TITLES[r]} votes P" for r in roles) + " |\n"
            + "|---" * (3 + len(roles)) + "|\n")
    if not labelled:
        return head + "| (no sub-activity labels) |" + " |" * (2 + len(roles)) + "\n"
    codes = np.concatenate([r.gt_activity[r.detected] for r in labelled])
    attributes = np.concatenate([r.attributes[r.detected] for r in labelled])
    margins = classifier.margins(attributes)
    scored = np.all(np.isfinite(margins), axis=1) & (codes >= 0)
    called = classifier.labels_from_margins(margins)
    rows = []
    for code, activity in enumerate(ACTIVITY_BY_CODE):
        sel = scored & (codes == code)
        if sel.any():
            votes = " | ".join(_pct(float(v)) for v in (margins[sel] > 0).mean(axis=0))
            rows.append(f"| {activity.value} | {int(sel.sum())} | {_pct(float((called[sel] == 1).mean()))} | {votes} |")
    return head + "\n".join(rows) + "\n"


FAITHFULNESS_TOLERANCE = 5.0  # percentage points: synthetic clips neither much harder nor much easier than real footage


def faithfulness_check(scores: dict[str, Score], tolerance: float = FAITHFULNESS_TOLERANCE) -> tuple[str, bool]:
    """The paper's classifier (proposed set) on our mixed set against the paper's Table III, metric by metric:
    (text table, True when ACC, TNR and TPR are all within ``tolerance`` points)."""
    sc = scores["proposed"].fl
    ours = {"ACC": sc.accuracy, "TNR": sc.tnr, "TPR": sc.tpr}
    lines = [f"| Metric | paper | ours | difference | within ±{tolerance:g} |", "|---|---|---|---|---|"]
    ok_all = True
    for (name, value), paper in zip(ours.items(), PAPER_TABLE_III["proposed"], strict=True):
        diff = 100 * value - paper if np.isfinite(value) else float("nan")
        ok = bool(np.isfinite(diff) and abs(diff) <= tolerance)
        ok_all &= ok
        lines.append(f"| {name} | {paper:.2f} | {_pct(value)} | {diff:+.2f} | {'yes' if ok else 'no'} |")
    return "\n".join(lines) + "\n", ok_all


def _save(fig, path: Path) -> Path:
    atomic_save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path


def figure_kde(cal: Calibration, attributes: np.ndarray, labels: np.ndarray, path: Path) -> Path:
    """Fig. 5: per attribute the ISJ KDE, per-class histograms, the two centres and the threshold."""
    fig, axes = plt.subplots(1, 4, figsize=(16, 3.6))
    units = ROLE_UNITS[cal.form]
    for j, (ax, a) in enumerate(zip(axes, cal.attributes, strict=True)):
        x = attributes[:, j]
        ok = np.isfinite(x)
        for cls, color, name in ((1, "tab:green", "P"), (0, "tab:red", "NP")):
            sel = ok & (labels == cls)
            if sel.any():
                ax.hist(x[sel], bins=40, density=True, alpha=0.35, color=color, label=f"{name} frames")
        if cal.kdes:
            kde = cal.kdes[j]
            ax.plot(kde.grid, kde.density, "k-", lw=1.2, label=f"KDE ({kde.method}, bw={kde.bandwidth:.3g})")
        ax.axvline(a.centre_p, color="tab:green", ls="--", lw=1)
        ax.axvline(a.centre_np, color="tab:red", ls="--", lw=1)
        ax.axvline(a.threshold(cal.threshold_rule), color="k", ls=":", lw=1.5, label="threshold")
        ax.set_title(ROLE_TITLES[a.role])
        ax.set_xlabel(units[a.role])
        ax.legend(fontsize=6)
    fig.suptitle(f"Fig. 5 — attribute densities ({cal.form} form)")
    fig.tight_layout()
    return _save(fig, path)


def figure_timelines(results: list[VideoPerception], path: Path, max_videos: int = 3) -> Path:
    """Fig. 6: per picker the ground truth, FL and BFL labels over frames (P=1, NP=0, gap = missing)."""
    rows = [(r, j) for r in results[:max_videos] for j in range(r.fl.shape[1])]
    fig, axes = plt.subplots(len(rows), 1, figsize=(12, 1.4 * len(rows) + 0.6), squeeze=False)
    tracks = ((2, "k", "truth"), (1, "tab:blue", "FL"), (0, "tab:orange", "BFL"))  # (row from the bottom, ...)
    for k, (ax, (r, j)) in enumerate(zip(axes[:, 0], rows, strict=True)):
        t = np.arange(r.fl.shape[0])
        for (level, color, name), series in zip(tracks, (r.gt_class[:, j], r.fl[:, j], r.bfl[:, j]), strict=True):
            y = np.where(series >= 0, series + 1.6 * level, np.nan).astype(float)
            ax.step(t, y, where="post", color=color, label=name)
        ax.set_yticks([1.6 * lv + v for lv in (0, 1, 2) for v in (0, 1)], ["NP", "P"] * 3, fontsize=6)
        ax.set_ylim(-0.3, 1.6 * 2 + 1.3)
        ax.set_ylabel(f"{r.name}\npicker {j}", fontsize=7)
        if k == 0:  # one legend, above the first panel, covering no line
            ax.legend(fontsize=7, loc="lower right", bbox_to_anchor=(1.0, 1.0), ncol=3, frameon=False)
    axes[-1, 0].set_xlabel("frame")
    fig.suptitle("Fig. 6 — FL / BFL timelines (proposed thresholds)")
    fig.tight_layout()
    return _save(fig, path)


def write_markdown(path: Path, sections: list[str]) -> Path:
    return atomic_write_text(path, "\n\n".join(sections) + "\n")


__all__ = ["ATTRIBUTE_ROLES", "faithfulness_check", "figure_kde", "figure_timelines", "table_i", "table_ii",
           "table_iii", "write_markdown"]
