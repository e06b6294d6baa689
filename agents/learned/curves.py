"""Learning-curve PNG: training episode return and validation latency against timesteps (matplotlib Agg)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from harvestsim.atomic import atomic_save_figure


def plot_learning_curve(history: dict[str, Any], path: Path, title: str) -> Path:
    """Two panels — raw training return per episode (with a running mean), validation mean latency with the
    rule-based references on the same validation seeds — written atomically to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_r, ax_l) = plt.subplots(1, 2, figsize=(11, 4))
    episodes = history.get("episodes", [])
    if episodes:
        x = np.array([e["timesteps"] for e in episodes], dtype=float)
        r = np.array([e["return"] for e in episodes], dtype=float)
        ax_r.plot(x, r, ".", alpha=0.35, label="episode")
        k = max(1, min(10, len(r) // 5))
        ax_r.plot(x[k - 1 :], np.convolve(r, np.ones(k) / k, mode="valid"), "-", label=f"mean of {k}")
        ax_r.legend()
    ax_r.set(xlabel="timesteps", ylabel="episode return (raw reward)", title="training")
    evaluations = [e for e in history.get("evaluations", []) if e.get("latency_mean_s") is not None]
    if evaluations:
        ax_l.plot(
            [e["timesteps"] for e in evaluations], [e["latency_mean_s"] for e in evaluations], "o-", label="policy"
        )
    for i, (name, ref) in enumerate(sorted(history.get("reference", {}).items())):
        if ref.get("latency_mean_s") is not None:
            ax_l.axhline(ref["latency_mean_s"], color=f"C{i + 1}", ls="--", label=name)
    ax_l.set(xlabel="timesteps", ylabel="mean tray-collection latency (s)", title="validation seeds")
    ax_l.legend()
    fig.suptitle(title)
    fig.tight_layout()
    atomic_save_figure(fig, path, dpi=100)
    plt.close(fig)
    return path
