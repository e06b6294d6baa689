"""Shared fixtures: an isolated empty cache for every session, small hand-checkable scenarios, a tiny library."""

from __future__ import annotations

import os

import pytest
from hypothesis import settings

from harvestsim.world import FieldConfig, PickerClass, PickerConfig, RobotConfig, ScenarioConfig

# Property tests draw new examples on every local run (that is how they find bugs); CI (`.ci/run` sets
# HARVESTSIM_HYPOTHESIS=ci) replays a fixed, derandomized set so a green commit stays green.
settings.register_profile("ci", derandomize=True)
if os.environ.get("HARVESTSIM_HYPOTHESIS") == "ci":
    settings.load_profile("ci")

# A picker that stands still and fills a tray in exactly 100 s of picking, walking at 1 m/s.
STEADY = PickerClass(
    "steady", fill_time_mean_s=100.0, fill_time_std_s=0.0, picking_speed_mps=0.0, walking_speed_mps=1.0
)


def one_picker_scenario(n_robots: int = 1, manual_wait_s: float = float("inf")) -> ScenarioConfig:
    """One 100 m row (entrance at x = 5 m), station at x = 0, a still picker at the row entrance (tests move it)."""
    return ScenarioConfig(
        name="hand",
        field=FieldConfig(n_rows=1, row_length_m=100.0, head_lane_margin_m=5.0, station_positions_m=(0.0,)),
        pickers=PickerConfig(
            n_pickers=1,
            class_mix=(STEADY,),
            walk_rate_per_h=0.0,
            break_rate_per_h=0.0,
            turn_duration_s=0.0,
            manual_wait_s=manual_wait_s,
            start_spread=0.0,
            start_position_spread=0.0,
            exchange_time_s=10.0,
        ),
        robots=RobotConfig(n_robots=n_robots, speed_mps=1.0, capacity_trays=1, unload_time_s=10.0),
    )


@pytest.fixture(scope="session", autouse=True)
def isolated_cache(tmp_path_factory: pytest.TempPathFactory):
    """Every test runs against an empty per-session cache, never the user's (subprocesses inherit it too)."""
    root = tmp_path_factory.mktemp("cache")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("HARVESTSIM_CACHE_DIR", str(root / "harvestsim"))
        mp.setenv("XDG_CACHE_HOME", str(root / "xdg"))
        yield root


@pytest.fixture
def hand_scenario() -> ScenarioConfig:
    return one_picker_scenario()


@pytest.fixture(scope="session")
def tiny_library(tmp_path_factory: pytest.TempPathFactory):
    """(cache root, library name, video dirs, calibration) of a two-video clip library built once per session."""
    from perception.library import build_library
    from tests.library_fixtures import tiny_calibration, write_tiny_videos

    base = tmp_path_factory.mktemp("library")
    videos = write_tiny_videos(base / "videos")
    calibration = tiny_calibration(videos)
    root = base / "cache"
    build_library(videos, calibration, detector="oracle", name="tiny", root=root, progress=False)
    return root, "tiny", videos, calibration
