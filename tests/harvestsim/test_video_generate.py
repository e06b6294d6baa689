"""`harvestsim generate`: CI-sized paper and library presets, the preview PNG, the summary and determinism."""

from __future__ import annotations

import csv
import itertools
import json
from pathlib import Path

import cv2
import numpy as np

from harvestsim.activity import Activity, ActivityClass
from harvestsim.cli import main
from harvestsim.dataset import find_videos, load_video
from harvestsim.video import RenderConfig
from harvestsim.video.datasets import generate_library_dataset, generate_paper_dataset
from harvestsim.video.timelines import DATASET_KINDS, paper_timeline

SMALL = ["--width", "160", "--height", "120", "--no-progress"]


def test_paper_preset_cli(tmp_path: Path, capsys) -> None:
    out = tmp_path / "paper"
    code = main(["generate", "--preset", "paper", "--out", str(out), "--videos-per-dataset", "1",
                 "--frames", "10", "12", "--preview", *SMALL])
    printed = capsys.readouterr().out
    assert code == 0 and "preview:" in printed and "mixed" in printed
    dirs = find_videos(out)
    assert [d.parent.name for d in dirs] == ["mixed", "picking", "unloading"]
    for d in dirs:
        video = load_video(d)
        assert 10 <= len(video) <= 12 and len(video.labels.pickers) == 2 and video.has_masks
        assert (video.labels.width, video.labels.height) == (160, 120)
    unloading = load_video(out / "unloading" / "unloading_01").labels
    assert all(p.class_labels(unloading.n_frames).max() == ActivityClass.NOT_PICKING for p in unloading.pickers)
    with open(out / "summary.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["dataset"] for r in rows] == ["picking", "unloading", "mixed"]
    preview = cv2.imread(str(out / "preview.png"))
    assert preview is not None and preview.shape[0] >= 3 * 100


def test_paper_layout_counts_and_timelines() -> None:
    rng = np.random.default_rng(0)
    for kind in DATASET_KINDS:
        for _ in range(20):
            n = int(rng.integers(40, 61))
            segs = paper_timeline(kind, n, rng)
            assert segs[0].start == 0 and segs[-1].end == n
            assert all(a.end == b.start for a, b in itertools.pairwise(segs))
            picking = sum(s.length for s in segs if s.activity is Activity.PICKING) / n
            if kind == "picking":
                assert picking >= 0.75
            elif kind == "unloading":
                assert picking == 0
            else:  # one or two switches, every activity lasting seconds, not a flicker
                assert 0 < picking < 1 and 2 <= len(segs) <= 3
                assert min(s.length for s in segs) >= min(15, n // 3)
                assert all(s.activity is not Activity.UNLOADING for s in segs)  # it follows transport or idle


def test_paper_preset_is_deterministic(tmp_path: Path) -> None:
    config = RenderConfig().replace(width=160, height=120)
    kwargs = dict(config=config, videos_per_dataset=1, frame_range=(10, 10), datasets=("mixed",), progress=False)
    rows_a = generate_paper_dataset(tmp_path / "a", seed=4, **kwargs)
    rows_b = generate_paper_dataset(tmp_path / "b", seed=4, **kwargs)
    assert rows_a == rows_b
    a = load_video(tmp_path / "a" / "mixed" / "mixed_01")
    b = load_video(tmp_path / "b" / "mixed" / "mixed_01")
    labels_a, labels_b = (json.loads((v.directory / "labels.json").read_text()) for v in (a, b))
    assert labels_a == labels_b
    assert all(np.array_equal(a.masks(i), b.masks(i)) for i in range(len(a)))
    assert (a.video_path.read_bytes() == b.video_path.read_bytes())


def test_library_preset_from_the_world_model(tmp_path: Path, capsys) -> None:
    out = tmp_path / "library"
    code = main(["generate", "--preset", "library", "--minutes", "0.03", "--out", str(out), "--seed", "2", *SMALL])
    assert code == 0, capsys.readouterr().err
    dirs = find_videos(out)
    assert dirs
    from harvestsim.world import simulate_activity_timelines

    world = simulate_activity_timelines("paper", duration_s=0.03 * 60, seed=2, fps=10.0)
    video = load_video(dirs[0])
    assert len(video) == 18
    for picker in video.labels.pickers:
        expected = world[picker.track_id].segments
        assert picker.activity_codes(18).tolist() == [
            c for c in _codes(expected, 18)
        ]


def _codes(segments, n: int) -> list[int]:
    from harvestsim.activity import segments_to_frames

    return segments_to_frames(segments, n).tolist()


class _Timeline:
    def __init__(self, segments, distance_m) -> None:
        self.segments, self.distance_m = segments, distance_m


def test_library_preset_with_given_timelines_streams_long_sessions(tmp_path: Path) -> None:
    from harvestsim.activity import ActivitySegment

    n = 30
    timelines = [
        _Timeline((ActivitySegment(0, 12, Activity.PICKING), ActivitySegment(12, n, Activity.TRANSPORT)),
                  np.linspace(40.0, 30.0, n).astype(np.float32)),  # beyond the visible range: clamped
        _Timeline((ActivitySegment(0, n, Activity.PICKING),), np.full(n, 6.0, np.float32)),
        _Timeline((ActivitySegment(0, n, Activity.IDLE),), np.full(n, 9.0, np.float32)),
    ]
    rows = generate_library_dataset(tmp_path, n / 600, seed=1, config=RenderConfig().replace(width=160, height=120),
                                    timelines=timelines, progress=False)
    assert [r.video for r in rows] == ["session_00", "session_01"] and [r.pickers for r in rows] == [2, 1]
    first = load_video(tmp_path / "session_00")
    assert [p.track_id for p in first.labels.pickers] == [0, 1]
    assert first.labels.pickers[0].segments == timelines[0].segments
    assert load_video(tmp_path / "session_01").labels.pickers[0].track_id == 2
