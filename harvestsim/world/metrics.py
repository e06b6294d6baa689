"""Per-episode logistics metrics, tray-collection latency first (tray full → robot at the picker)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np


@dataclass(frozen=True)
class EpisodeMetrics:
    """Summary of one simulated shift. Latency statistics are NaN when no tray was collected."""

    duration_s: float
    n_pickers: int
    n_robots: int
    latency_mean_s: float
    latency_p50_s: float
    latency_p95_s: float
    latency_max_s: float
    trays_filled: int
    robot_trays: int  # trays taken by a robot at the picker
    manual_trays: int  # trays the picker carried to a station herself
    trays_per_hour: float  # trays filled per hour, all pickers together
    picker_efficiency: float  # share of picker time spent picking
    robot_distance_m: float  # all robots together
    robot_utilisation: float  # share of robot time not idle
    dispatches: int
    false_dispatches: int  # dispatches that ended without collecting a tray
    early_arrivals: int  # robot reached the picker before the tray was full
    open_calls: int  # full trays still waiting (or being carried) at the end

    KEYS = (
        "latency_mean_s",
        "latency_p50_s",
        "latency_p95_s",
        "latency_max_s",
        "picker_efficiency",
        "trays_per_hour",
        "false_dispatches",
        "open_calls",
        "manual_trays",
        "robot_distance_m",
        "robot_utilisation",
    )

    def as_dict(self) -> dict[str, float | int]:
        return asdict(self)

    @staticmethod
    def latency_stats(latencies: list[float]) -> tuple[float, float, float, float]:
        """(mean, p50, p95, max) of the given latencies, NaN for an empty list."""
        if not latencies:
            return (math.nan,) * 4
        arr = np.asarray(latencies, dtype=np.float64)
        p50, p95 = np.percentile(arr, [50, 95])
        return float(arr.mean()), float(p50), float(p95), float(arr.max())
