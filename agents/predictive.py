"""Predictive dispatch: send a robot so it arrives about when the tray fills (UC Davis: beats reactive).

The fill estimate uses only perception: each picker's perceived Picking time per tray, learnt online from
the ``picked`` feature at every collection, shrunk towards a prior. ``prior="medium"`` (agent ``predictive``) is
the literature's medium picker (692 s) for everyone; ``prior="roster"`` (agent ``predictive:roster``) is each
picker's own class mean from the scenario's crew (``PickerConfig.picker_class``), as a farm knows its pickers.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from envs.layout import TIME_SCALE_S, DecodedObservation
from harvestsim.errors import ConfigError

from .base import Dispatcher, assign_fcfs, free_robots, nearest_robot


class PredictiveDispatcher(Dispatcher):
    """Dispatch when ``estimated remaining picking time <= travel time + margin``, or on a confirmed NP call.

    A confirmed call is a BFL "Call a robot" lasting ``confirm_s`` once the tray is at least ``min_fill`` of
    its estimate — which filters the NP interruptions that need no robot (walking, turning, breaks) — or any
    "Call a robot" lasting ``fallback_s`` (so a wrong estimate never leaves a full tray unserved).
    """

    name = "predictive"
    PRIORS = ("medium", "roster")

    def __init__(
        self,
        env: Any,
        prior_fill_s: float = 692.1,
        prior_weight: float = 1.0,
        margin_s: float = 15.0,
        confirm_s: float = 10.0,
        min_fill: float = 0.6,
        fallback_s: float = 60.0,
        prior: str = "medium",
    ) -> None:
        super().__init__(env)
        if prior not in self.PRIORS:
            raise ConfigError(f"PredictiveDispatcher prior = {prior!r} (allowed: {', '.join(self.PRIORS)})")
        scenario = self.env.scenario
        self.speed = scenario.robots.speed_mps
        self.step_s = self.env.decision_interval_s
        self.prior = prior
        if prior == "roster":
            prior_fill_s = np.array(scenario.pickers.mean_fill_times_s())
        self.prior_fill_s = prior_fill_s
        self.prior_weight = prior_weight
        self.margin_s = margin_s
        self.confirm_s = confirm_s
        self.min_fill = min_fill
        self.fallback_s = fallback_s

    def new_memory(self) -> dict[str, Any]:
        n = self.n_pickers
        return {
            "sum": np.zeros(n),
            "count": np.zeros(n),
            "prev_picked": np.zeros(n),
            "prev_since": np.zeros(n),
        }

    def estimate_fill_s(self, memory: dict[str, Any]) -> np.ndarray:
        """Per-picker perceived picking seconds per tray (posterior mean with the prior as pseudo-count)."""
        w = self.prior_weight
        return (memory["sum"] + w * self.prior_fill_s) / (memory["count"] + w)

    def act(self, obs: DecodedObservation, memory: dict[str, Any]) -> np.ndarray:
        picked = obs.picker("picked") * TIME_SCALE_S
        since = obs.picker("since_collection") * TIME_SCALE_S
        collected = since < memory["prev_since"]  # the clock restarted: a tray was just taken away
        learn = collected & (memory["prev_picked"] > 60.0)
        memory["sum"][learn] += memory["prev_picked"][learn]
        memory["count"][learn] += 1
        memory["prev_picked"], memory["prev_since"] = picked, since

        estimate = self.estimate_fill_s(memory)
        remaining = estimate - picked
        free = free_robots(obs)
        distances = self.layout.route_distances(obs)
        travel = distances[free].min(axis=0) / self.speed if free.any() else np.full(self.n_pickers, np.inf)
        due = remaining <= travel + self.margin_s + self.step_s
        confirmed = (obs.picker("bfl_np") > 0.75) & (obs.picker("np_run") * TIME_SCALE_S >= self.confirm_s)
        confirmed &= picked >= self.min_fill * estimate
        confirmed |= (obs.picker("bfl_np") > 0.75) & (obs.picker("np_run") * TIME_SCALE_S >= self.fallback_s)
        wanted = (due | confirmed) & (obs.picker("assigned") < 0.5)
        order = [int(i) for i in np.argsort(remaining, kind="stable") if wanted[i]]  # most urgent first
        return assign_fcfs(order, obs, self.layout, nearest_robot)
