"""The benchmark's latency-vs-accuracy plot says so when there is nothing to draw, instead of an empty legend."""

from __future__ import annotations

import warnings
from pathlib import Path

from agents.benchmark_plots import plot_latency_vs_accuracy


def test_latency_vs_accuracy_without_replay_or_confusion_runs_writes_a_labelled_png(tmp_path: Path) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # matplotlib warns "No artists with labels found" for an empty legend
        path = plot_latency_vs_accuracy([], None, tmp_path / "plot.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 5000
