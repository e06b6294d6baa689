"""A tiny clip library (two rendered 160x120 videos, oracle detector) shared by the replay and benchmark tests."""

from __future__ import annotations

from pathlib import Path

from harvestsim.activity import Activity, ActivitySegment
from harvestsim.video import RenderConfig, write_labelled_video

TIMELINES = (
    [
        [
            ActivitySegment(0, 30, Activity.PICKING),
            ActivitySegment(30, 45, Activity.WALKING),
            ActivitySegment(45, 80, Activity.PICKING),
        ],
        [
            ActivitySegment(0, 20, Activity.IDLE),
            ActivitySegment(20, 60, Activity.PICKING),
            ActivitySegment(60, 80, Activity.UNLOADING),
        ],
    ],
    [
        [ActivitySegment(0, 25, Activity.TRANSPORT), ActivitySegment(25, 80, Activity.PICKING)],
        [ActivitySegment(0, 50, Activity.PICKING), ActivitySegment(50, 80, Activity.LOADING)],
    ],
)


def write_tiny_videos(root: Path) -> list[Path]:
    config = RenderConfig.preset("polytunnel").replace(width=160, height=120)
    return [write_labelled_video(root / f"video_{k}", t, config, seed=k, n_frames=80) for k, t in enumerate(TIMELINES)]


def tiny_calibration(videos: list[Path]):
    from harvestsim.dataset import load_video
    from perception.evaluation import calibrate
    from perception.pipeline import PipelineConfig, run_pipeline

    config = PipelineConfig(detector="oracle")
    results = [run_pipeline(load_video(v), config, progress=False) for v in videos]
    return calibrate(results, config.attribute_form)
