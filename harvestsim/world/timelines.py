"""Ground-truth activity timelines from the world model, at video rate, to drive synthetic videos."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from harvestsim.activity import ActivitySegment, frames_to_segments

from .config import ScenarioConfig
from .entities import PickerState
from .simulation import World


@dataclass(frozen=True)
class PickerTimeline:
    """One picker's activity segments (in frames at ``fps``) and distance along the row per frame (m)."""

    picker: int
    fps: float
    segments: tuple[ActivitySegment, ...]
    distance_m: np.ndarray  # (n_frames,) float32, metres from the row head (where the camera stands)

    @property
    def n_frames(self) -> int:
        return int(self.distance_m.shape[0])


def dispatch_nearest_idle(world: World) -> None:
    """A plain reactive rule used only to keep synthetic sessions realistic: nearest free robot to each full tray."""
    for p in world.pickers:
        if p.state is not PickerState.TRAY_FULL or p.assigned_robot >= 0:
            continue
        free = [r for r in world.robots if r.target_picker < 0 and world.can_dispatch(r.index, p.index)]
        if free:
            best = min(free, key=lambda r: world.field.distance(r.position, p.position))
            world.dispatch(best.index, p.index)


def simulate_activity_timelines(
    scenario: str | ScenarioConfig = "paper",
    duration_s: float = 600.0,
    seed: int = 0,
    fps: float = 10.0,
    start_within_m: float | None = 4.0,
) -> list[PickerTimeline]:
    """Run the world for ``duration_s`` and return each picker's ground-truth timeline at ``fps``.

    ``start_within_m`` starts every picker within that many metres of the row head, where the headland camera
    stands, so a session of minutes stays in its view (None keeps the scenario's mid-shift start).
    """
    config = ScenarioConfig.preset(scenario) if isinstance(scenario, str) else scenario
    config = config.replace(fps=fps) if config.fps != fps else config
    if start_within_m is not None:
        half = config.field.row_length_m / 2
        spread = min(max(start_within_m, 0.0) / half, 1.0)
        config = config.replace(pickers=config.pickers.replace(start_position_spread=spread))
    world = World(config, np.random.default_rng(seed), record_events=False)
    n_ticks = round(duration_s / config.tick_s)
    per_tick = config.frames_per_tick
    codes = np.empty((len(world.pickers), n_ticks * per_tick), dtype=np.int8)
    dist = np.empty((len(world.pickers), n_ticks * per_tick + 1), dtype=np.float32)
    dist[:, 0] = [p.position.y for p in world.pickers]
    for k in range(n_ticks):
        codes[:, k * per_tick : (k + 1) * per_tick] = world.activity_codes()[:, None]
        dispatch_nearest_idle(world)
        world.step()
        end = (k + 1) * per_tick
        dist[:, end] = [p.position.y for p in world.pickers]
        frac = np.arange(1, per_tick + 1, dtype=np.float32) / per_tick
        start = dist[:, k * per_tick][:, None]
        dist[:, k * per_tick + 1 : end + 1] = start + (dist[:, end][:, None] - start) * frac
    return [
        PickerTimeline(i, fps, tuple(frames_to_segments(codes[i])), dist[i, :-1].copy())
        for i in range(len(world.pickers))
    ]
