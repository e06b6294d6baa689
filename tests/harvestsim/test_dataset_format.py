"""The labelled-video directory format: writer/reader round trip and a clear DatasetError for each bad input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from harvestsim.activity import Activity, ActivitySegment
from harvestsim.dataset import (
    LabelledVideoWriter,
    MaskEncoder,
    PickerLabels,
    find_videos,
    load_video,
    read_labels,
)
from harvestsim.dataset.masks import crop_rect
from harvestsim.errors import DatasetError

W, H, N = 160, 120, 12


def _masks(i: int) -> np.ndarray:
    m = np.zeros((2, H, W), bool)
    m[0, 10 : 40 + i, 20 + i : 45 + i] = True
    m[0, 12, 60] = True  # a stray pixel: crops must keep it
    m[1, 60:90, 100:130] = (np.arange(30)[:, None] + np.arange(30)[None, :] + i) % 3 == 0
    if i == 5:
        m[1] = False  # fully hidden this frame
    return m


def _write(directory: Path, *, with_masks: bool = True, video_file: str = "video.mp4") -> Path:
    rng = np.random.default_rng(0)
    boxes = np.full((N, 2, 4), np.nan, np.float32)
    with LabelledVideoWriter(directory, width=W, height=H, fps=10, n_pickers=2, video_file=video_file,
                             with_masks=with_masks) as writer:
        for i in range(N):
            frame = rng.integers(0, 255, (H, W, 3), dtype=np.uint8)
            masks = _masks(i)
            crops = []
            for k, m in enumerate(masks):
                y0, x0, h, w = crop_rect(m)
                crops.append(((y0, x0), m[y0 : y0 + h, x0 : x0 + w]))
                if h:
                    boxes[i, k] = (x0, y0, x0 + w, y0 + h)
            writer.add(frame, crops if with_masks else None)
        segs0 = (ActivitySegment(0, 7, Activity.PICKING), ActivitySegment(7, N, Activity.TRANSPORT))
        segs1 = (ActivitySegment(2, 9, Activity.IDLE),)
        return writer.finish((PickerLabels(3, segs0, boxes[:, 0]), PickerLabels(8, segs1, boxes[:, 1])))


def _longer_labels(obj: dict) -> None:
    obj["n_frames"] = N + 3
    for picker in obj["pickers"]:
        picker["boxes"] += [None] * 3


@pytest.fixture()
def video_dir(tmp_path: Path) -> Path:
    return _write(tmp_path / "clip")


def _edit_labels(directory: Path, edit) -> None:
    path = directory / "labels.json"
    obj = json.loads(path.read_text())
    edit(obj)
    path.write_text(json.dumps(obj))


def test_round_trip_labels_masks_and_frames(video_dir: Path) -> None:
    video = load_video(video_dir)
    assert len(video) == N and video.has_masks and video.labels.source == "synthetic"
    assert [p.track_id for p in video.labels.pickers] == [3, 8]
    for i in range(N):
        assert np.array_equal(video.masks(i), _masks(i)), i
    first = video.labels.pickers[0]
    assert first.class_labels(N).tolist() == [1] * 7 + [0] * 5
    second = video.labels.pickers[1]
    assert second.activity_codes(N).tolist()[:3] == [-1, -1, 1]
    assert np.isnan(second.boxes[5]).all() and not np.isnan(second.boxes[4]).any()
    frames = list(video.frames())
    assert len(frames) == N and frames[0].shape == (H, W, 3) and frames[0].dtype == np.uint8
    tail = list(video.frames(6, 9))
    assert len(tail) == 3 and all(np.array_equal(a, b) for a, b in zip(frames[6:9], tail, strict=True))
    assert read_labels(video_dir / "labels.json") == video.labels


def test_find_videos_lists_complete_directories_only(tmp_path: Path) -> None:
    _write(tmp_path / "b")
    _write(tmp_path / "a" / "deep")
    (tmp_path / "c").mkdir()  # no labels.json: not a video
    assert find_videos(tmp_path) == [tmp_path / "a" / "deep", tmp_path / "b"]


def test_avi_and_real_videos_without_masks_load(tmp_path: Path) -> None:
    directory = _write(tmp_path / "real", with_masks=False, video_file="video.avi")
    _edit_labels(directory, lambda o: o.update(source="real"))
    video = load_video(directory)
    assert not video.has_masks and video.video_path.suffix == ".avi" and len(list(video.frames())) == N
    with pytest.raises(DatasetError, match="no masks"):
        video.masks(0)


def test_masks_file_is_compact(video_dir: Path) -> None:
    raw_bits = N * 2 * H * W / 8
    assert (video_dir / "masks.npz").stat().st_size < raw_bits / 4


@pytest.mark.parametrize(
    ("damage", "message"),
    [
        (lambda d: (d / "labels.json").unlink(), "labels file is missing"),
        (lambda d: (d / "video.mp4").unlink(), "video.mp4: video file is missing"),
        (lambda d: (d / "masks.npz").unlink(), "masks.npz: masks file is missing"),
        (lambda d: (d / "labels.json").write_text("{not json"), "not valid JSON"),
        (lambda d: (d / "video.mp4").write_bytes(b"\x00garbage" * 300), "video.mp4: video file"),
        (lambda d: (d / "masks.npz").write_bytes(b"PK\x03\x04broken"), "masks.npz: masks file is unreadable"),
    ],
    ids=["no-labels", "no-video", "no-masks", "bad-json", "corrupt-video", "corrupt-masks"],
)
def test_missing_or_corrupt_files(video_dir: Path, damage, message: str) -> None:
    damage(video_dir)
    with pytest.raises(DatasetError, match=message):
        load_video(video_dir)


def test_truncated_video_is_reported(video_dir: Path) -> None:
    path = video_dir / "video.mp4"
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(DatasetError, match=r"video\.mp4"):
        load_video(video_dir)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (_longer_labels, f"video has {N} frames but labels say n_frames={N + 3}"),
        (lambda o: o["pickers"][0]["segments"][0].update(activity="dancing"), "unknown activity 'dancing'"),
        (lambda o: o["pickers"][0]["segments"][1].update(start=5), "overlaps"),
        (lambda o: o["pickers"][0]["segments"][1].update(end=N + 1), "ends past the last frame"),
        (lambda o: o["pickers"][1]["segments"][0].update(start=-2), "0 <= start < end"),
        (lambda o: o.update(schema_version=99), "schema_version 99 is not supported"),
        (lambda o: o["pickers"][0]["boxes"].pop(), f"boxes must have {N} rows"),
        (lambda o: o["pickers"][0].update(track_id=8), "duplicate track_id 8"),
        (lambda o: o["pickers"][0]["boxes"].__setitem__(0, [50, 10, 20, 30]), "box at frame 0"),
        (lambda o: o.update(width=W * 2), "frames are 160x120 but labels say 320x120"),
        (lambda o: o.pop("fps"), "missing field 'fps'"),
    ],
    ids=["frame-count", "unknown-activity", "overlap", "past-end", "negative", "version", "box-rows",
         "dup-track", "bad-box", "frame-size", "no-fps"],
)
def test_inconsistent_labels(video_dir: Path, edit, message: str) -> None:
    _edit_labels(video_dir, edit)
    with pytest.raises(DatasetError, match=message) as info:
        load_video(video_dir)
    assert str(video_dir) in str(info.value)


def test_masks_of_the_wrong_size(video_dir: Path) -> None:
    encoder = MaskEncoder(H // 2, W // 2, 2)
    for _ in range(N):
        encoder.add_frame(np.zeros((2, H // 2, W // 2), bool))
    encoder.save(video_dir / "masks.npz")
    with pytest.raises(DatasetError, match="masks are 80x60 but the labels' frame size is 160x120"):
        load_video(video_dir)


def test_masks_with_too_few_frames(video_dir: Path) -> None:
    encoder = MaskEncoder(H, W, 2)
    encoder.add_frame(np.zeros((2, H, W), bool))
    encoder.save(video_dir / "masks.npz")
    with pytest.raises(DatasetError, match="masks cover"):
        load_video(video_dir)


def test_cli_reports_a_bad_dataset_in_one_line(video_dir: Path, capsys) -> None:
    from harvestsim.cli import main

    _edit_labels(video_dir, lambda o: o["pickers"][0]["segments"][0].update(activity="dancing"))
    code = main(["generate", "--preset", "library", "--out", str(video_dir), "--minutes", "-1", "--no-progress"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and err.count("\n") == 0 and "minutes" in err
