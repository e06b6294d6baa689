"""Rendering: masks are exactly the drawn picker pixels, boxes hold the masks, labels follow the timeline,
and everything is deterministic in the seed."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from harvestsim.activity import Activity, ActivitySegment
from harvestsim.dataset import load_video
from harvestsim.errors import ConfigError
from harvestsim.video import RenderConfig, render_clip, write_labelled_video

N = 16
TIMELINES = [
    [ActivitySegment(0, 6, Activity.PICKING), ActivitySegment(6, 11, Activity.WALKING),
     ActivitySegment(11, N, Activity.UNLOADING)],
    [ActivitySegment(0, 5, Activity.LOADING), ActivitySegment(5, 10, Activity.TRANSPORT),
     ActivitySegment(10, N, Activity.IDLE)],
]
DISTANCES = [np.linspace(4.0, 5.5, N), np.linspace(4.5, 3.2, N)]  # close together: they overlap on screen


def _small(look: str = "polytunnel") -> RenderConfig:
    return RenderConfig.preset(look).replace(width=160, height=120)


@pytest.mark.parametrize("look", ["polytunnel", "orchard"])
def test_masks_are_exactly_the_pixels_that_differ_from_the_background(look: str) -> None:
    config = _small(look).noiseless().replace(occlusion=1.0)  # static occluders stay in, as drawn in both
    clip = render_clip(TIMELINES, config, seed=3, distances=DISTANCES, with_background=True)
    assert clip.backgrounds is not None
    differs = (clip.frames != clip.backgrounds).any(axis=-1)
    union = clip.masks.any(axis=1)
    assert not (differs & ~union).any(), "pixels changed outside every mask"
    assert differs[union].mean() > 0.9, "most mask pixels should show the figure"
    assert not (clip.masks[:, 0] & clip.masks[:, 1]).any(), "a pixel belongs to one picker at most"
    assert union.sum(axis=(1, 2)).min() > 50


def test_occlusion_removes_pixels_from_masks() -> None:
    base = _small().noiseless()
    clear = render_clip(TIMELINES, base, seed=3, distances=DISTANCES)
    occluded = render_clip(TIMELINES, base.replace(occlusion=3.0), seed=3, distances=DISTANCES)
    assert not (occluded.masks & ~clear.masks).any()  # occluders only ever take pixels away
    assert occluded.masks.sum() < clear.masks.sum()


def test_boxes_are_tight_around_masks() -> None:
    clip = render_clip(TIMELINES, _small(), seed=5, distances=DISTANCES)
    for k, picker in enumerate(clip.pickers):
        for i in range(N):
            ys, xs = np.nonzero(clip.masks[i, k])
            box = picker.boxes[i]
            if ys.size == 0:
                assert np.isnan(box).all()
                continue
            assert (box[0], box[1], box[2], box[3]) == (xs.min(), ys.min(), xs.max() + 1, ys.max() + 1)


def test_labels_follow_the_driving_timeline(tmp_path: Path) -> None:
    config = _small()
    clip = render_clip(TIMELINES, config, seed=1, distances=DISTANCES)
    for picker, segments in zip(clip.pickers, TIMELINES, strict=True):
        assert picker.segments == tuple(segments)
    out = write_labelled_video(tmp_path / "v", TIMELINES, config, seed=1, distances=DISTANCES)
    video = load_video(out)
    assert video.labels.pickers == clip.pickers
    assert all(np.array_equal(video.masks(i), clip.masks[i]) for i in range(N))
    decoded = np.stack(list(video.frames())).astype(np.int16)
    assert np.abs(decoded - clip.frames).mean() < 8  # mp4v is lossy but close


def test_same_seed_same_clip_other_seed_other_clip() -> None:
    config = _small()
    a = render_clip(TIMELINES, config, seed=11)
    b = render_clip(TIMELINES, config, seed=11)
    c = render_clip(TIMELINES, config, seed=12)
    assert np.array_equal(a.frames, b.frames) and np.array_equal(a.masks, b.masks) and a.pickers == b.pickers
    assert not np.array_equal(a.frames, c.frames)


def test_default_challenges_disturb_the_whole_frame() -> None:
    clip = render_clip(TIMELINES, _small(), seed=2, distances=DISTANCES, with_background=True)
    clean = render_clip(TIMELINES, _small().noiseless(), seed=2, distances=DISTANCES, with_background=True)
    outside = ~clip.masks.any(axis=1)
    moving_bg = np.abs(np.diff(clip.backgrounds.astype(np.int16), axis=0)).mean()
    static_bg = np.abs(np.diff(clean.backgrounds.astype(np.int16), axis=0)).mean()
    assert static_bg == 0 and moving_bg > 1.0  # noise, flicker, shake and wind move the background
    assert (clip.frames != clip.backgrounds).any(axis=-1)[outside].mean() > 0.0


@pytest.mark.parametrize(
    ("field", "value"),
    [("width", 10), ("fps", 0.0), ("look", "desert"), ("sensor_noise", -1.0), ("motion_blur", 9.0), ("width", 3.5)],
)
def test_config_validation_names_the_field(field: str, value: object) -> None:
    with pytest.raises(ConfigError, match=field):
        RenderConfig().replace(**{field: value})


def test_unknown_preset() -> None:
    with pytest.raises(ConfigError, match="preset 'greenhouse'"):
        RenderConfig.preset("greenhouse")


def test_a_long_picking_run_keeps_picking_to_its_end() -> None:
    """The berry cycles drawn per run repeat: a 5-min run (longer than its drawn cycles) must not freeze after ~2 min
    into a picker standing still over her tray, which the camera would see as idle (it did until 2026-12-18)."""
    from harvestsim.video.animate import animate_picker
    from harvestsim.video.figure import HAND_L, HAND_R
    from harvestsim.video.scene import GEOMETRY

    fps, n = 10.0, 3000
    for side in (-1.0, 1.0):
        anim = animate_picker([ActivitySegment(0, n, Activity.PICKING)], np.full(n, 8.0), fps, GEOMETRY["polytunnel"],
                              side, np.random.default_rng(7))
        hands = anim.poses[:, np.r_[HAND_L, HAND_R]]
        spread = [float(hands[a : a + 200].std(axis=0).sum()) for a in range(0, n, 200)]
        assert min(spread) > 0.5 * spread[0], spread  # every 20 s of the run moves the hands about as much
