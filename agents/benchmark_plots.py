"""Benchmark figures: latency CDF per agent and source, and mean latency against perception accuracy."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np


def _save(fig: Any, path: Path) -> Path:
    from harvestsim.atomic import atomic_save_figure

    atomic_save_figure(fig, path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def plot_latency_cdf(rows, path: Path) -> Path:
    """One panel per observation source, one empirical CDF per agent (all trays of all seeds)."""
    from .benchmark import latencies_of

    main = [(c, e) for c, e in rows if not c.ladder]
    labels = list(dict.fromkeys(c.label for c, _ in main))
    fig, axes = plt.subplots(1, len(labels), figsize=(5 * len(labels), 4), squeeze=False, sharey=True)
    for ax, label in zip(axes[0], labels, strict=True):
        for cond, episodes in main:
            if cond.label != label:
                continue
            lat = np.sort(latencies_of(episodes))
            if lat.size:
                ax.step(lat, np.arange(1, lat.size + 1) / lat.size, where="post", label=cond.agent)
        ax.set_title(f"observations: {label}")
        ax.set_xlabel("tray-collection latency (s)")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("share of trays")
    axes[0][-1].legend(fontsize=8, loc="lower right")
    return _save(fig, path)


def plot_latency_vs_accuracy(rows, rates: dict[str, float] | None, path: Path) -> Path:
    """Mean latency vs balanced FL accuracy (confusion ladder + oracle at 1.0); stars: the real replay pipeline."""
    from .benchmark import balanced_accuracy

    fig, ax = plt.subplots(figsize=(6, 4))
    agents = list(dict.fromkeys(c.agent for c, _ in rows if c.ladder))
    for agent in agents:
        points = []
        for cond, episodes in rows:
            if cond.agent != agent:
                continue
            mean = float(np.nanmean([e["metrics"]["latency_mean_s"] for e in episodes]))
            if cond.ladder:
                points.append((balanced_accuracy(dict(cond.obs_kwargs)), mean))
            elif cond.obs == "oracle":
                points.append((1.0, mean))
            elif cond.obs == "replay" and rates:
                ax.scatter(
                    [balanced_accuracy(rates)],
                    [mean],
                    marker="*",
                    s=160,
                    zorder=3,
                    label=f"{agent} on replay (real pipeline)",
                )
        points.sort()
        if points:
            ax.plot(*zip(*points, strict=True), marker="o", label=f"{agent} (confusion source)")
    ax.set_xlabel("FL balanced accuracy ((sensitivity + specificity) / 2)")
    ax.set_ylabel("mean tray-collection latency (s)")
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8)
    else:  # e.g. a benchmark of oracle observations only: say so instead of an empty, unexplained plot
        ax.text(0.5, 0.5, "no replay or confusion runs in this benchmark", ha="center", va="center",
                transform=ax.transAxes)
    return _save(fig, path)


def plot_sweep(result, replay_rates: dict[str, float] | None, path: Path) -> Path:
    """Heat-maps of mean latency and false dispatches over (specificity, sensitivity); a star marks the replay
    pipeline's measured rates."""
    from harvestsim.world import scenario_label

    spec = result.spec
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for ax, values, title in (
        (axes[0], result.latency, "mean latency (s)"),
        (axes[1], result.false_dispatches, "false dispatches per shift"),
    ):
        im = ax.imshow(
            values,
            origin="lower",
            cmap="viridis",
            aspect="auto",
            extent=(
                min(spec.specificities) - 0.05,
                max(spec.specificities) + 0.05,
                min(spec.sensitivities) - 0.05,
                max(spec.sensitivities) + 0.05,
            ),
        )
        fig.colorbar(im, ax=ax)
        if replay_rates:
            ax.scatter(
                [replay_rates["specificity"]],
                [replay_rates["sensitivity"]],
                marker="*",
                s=220,
                c="red",
                edgecolors="white",
                label="replay pipeline",
            )
            ax.legend(loc="lower left", fontsize=8)
        ax.set_xlabel("specificity (NP recognised)")
        ax.set_ylabel("sensitivity (P recognised)")
        ax.set_title(f"{spec.agent} on {scenario_label(spec.scenario)}: {title}")
    return _save(fig, path)
