"""The optional empty-scene plate ``background.png``: written by the writer and the renderer, read back exactly,
absent -> None, wrong size or unreadable -> DatasetError naming the file."""

from __future__ import annotations

import numpy as np
import pytest

from harvestsim.activity import Activity, ActivitySegment
from harvestsim.dataset import BACKGROUND_FILE, LabelledVideoWriter, PickerLabels, load_video, write_background
from harvestsim.errors import DatasetError

W, H, N = 64, 48, 4


def _write(tmp_path, background=None):
    rng = np.random.default_rng(1)
    boxes = np.tile(np.array([10, 10, 20, 30], np.float32), (N, 1))
    with LabelledVideoWriter(tmp_path / "clip", width=W, height=H, fps=10.0, n_pickers=1) as writer:
        for _ in range(N):
            writer.add(rng.integers(0, 255, (H, W, 3), dtype=np.uint8), [((10, 10), np.ones((20, 10), bool))])
        labels = (PickerLabels(0, (ActivitySegment(0, N, Activity.PICKING),), boxes),)
        return writer.finish(labels, background=background)


def test_plate_round_trip_and_absence(tmp_path) -> None:
    plate = np.random.default_rng(0).integers(0, 255, (H, W, 3), dtype=np.uint8)
    video = load_video(_write(tmp_path, plate))
    assert (video.directory / BACKGROUND_FILE).is_file()
    assert np.array_equal(video.background(), plate)  # PNG is lossless
    again = load_video(_write(tmp_path, None))  # rewriting without a plate removes the stale one
    assert again.background() is None and not again.background_path.exists()


def test_plate_of_wrong_size_or_unreadable_is_a_dataset_error(tmp_path) -> None:
    directory = _write(tmp_path)
    write_background(directory, np.zeros((H + 2, W, 3), np.uint8))
    with pytest.raises(DatasetError, match=rf"{BACKGROUND_FILE}.*{W}x{H + 2}.*{W}x{H}"):
        load_video(directory)
    (directory / BACKGROUND_FILE).write_bytes(b"not a png")
    with pytest.raises(DatasetError, match=f"{BACKGROUND_FILE}: background plate is not a readable image"):
        load_video(directory)


def test_writer_rejects_a_plate_of_another_size(tmp_path) -> None:
    with pytest.raises(ValueError, match="background plate"):
        _write(tmp_path, np.zeros((H, W + 1, 3), np.uint8))
    assert not (tmp_path / "clip" / "labels.json").exists()


def test_rendered_videos_ship_an_empty_scene_plate(tmp_path) -> None:
    from harvestsim.video import RenderConfig, render_clip, write_labelled_video

    cfg = RenderConfig.preset("polytunnel").replace(width=80, height=60)
    timelines = [[ActivitySegment(0, 6, Activity.PICKING)]]
    video = load_video(write_labelled_video(tmp_path / "r", timelines, cfg, seed=2, n_frames=6))
    plate = video.background()
    assert plate is not None and plate.shape == (60, 80, 3)
    clip = render_clip(timelines, cfg, seed=2, n_frames=6, with_background=True)
    person = clip.masks[0, 0]
    assert person.sum() > 20
    to_empty = np.abs(plate.astype(int) - clip.backgrounds[0].astype(int)).max(axis=2)
    to_frame = np.abs(plate.astype(int) - clip.frames[0].astype(int)).max(axis=2)
    assert to_empty.mean() < 15 and to_empty[person].mean() < 0.5 * to_frame[person].mean()  # no picker in it
    none = load_video(write_labelled_video(tmp_path / "n", timelines, cfg, seed=2, n_frames=6, background_plate=False))
    assert none.background() is None
