"""The background ODM: priming from the empty-scene plate, photometric normalisation, and finding both pickers on a
rendered clip under the default challenges."""

from __future__ import annotations

import numpy as np
import pytest

from harvestsim.activity import Activity, ActivitySegment
from harvestsim.dataset import load_video
from harvestsim.errors import ConfigError
from perception.detection_quality import detection_quality
from perception.detectors import BackgroundConfig, BackgroundDetector, DetectorSpec
from perception.pipeline import PipelineConfig


def _scene(h: int = 120, w: int = 160) -> np.ndarray:
    rng = np.random.default_rng(0)
    import cv2

    small = rng.uniform(40, 180, (h // 8, w // 8, 3)).astype(np.float32)
    return cv2.resize(small, (w, h), interpolation=cv2.INTER_CUBIC).clip(0, 255).astype(np.uint8)


def _with_person(plate: np.ndarray) -> np.ndarray:
    frame = plate.copy()
    frame[30:100, 70:92] = (30, 200, 240)
    return frame


def test_primes_from_the_plate_and_finds_a_still_person_from_the_first_frame() -> None:
    plate = _scene()
    det = BackgroundDetector()
    det.prime_plate(plate)
    assert det.primed_from == "plate"
    for t in range(30):  # a person who never moves stays foreground (selective update)
        d = det.detect(_with_person(plate), t)
    assert len(d) == 1
    x0, y0, x1, y1 = d.boxes[0]
    assert abs(x0 - 70) <= 2 and abs(y0 - 30) <= 2 and abs(x1 - 92) <= 2 and abs(y1 - 100) <= 2


def test_median_priming_absorbs_a_person_who_never_moves() -> None:
    """Without a plate the median of the clip contains the still person: why the plate matters."""
    plate = _scene()
    det = BackgroundDetector()
    det.prime([_with_person(plate)] * 5)
    assert det.primed_from == "median" and len(det.detect(_with_person(plate), 0)) == 0


@pytest.mark.parametrize("gain", [1.25, 0.8])
def test_normalisation_cancels_a_global_brightness_change(gain: float) -> None:
    plate = _scene()
    changed = np.clip(plate.astype(np.float32) * gain, 0, 255).astype(np.uint8)
    on = BackgroundDetector()
    on.prime_plate(plate)
    off = BackgroundDetector(BackgroundConfig(normalise=False))
    off.prime_plate(plate)
    assert (on.foreground(changed) > 0).mean() < 0.01
    assert (off.foreground(changed) > 0).mean() > 0.2  # the change itself is large


def test_two_side_by_side_people_are_split() -> None:
    plate = _scene()
    frame = plate.copy()
    for x0, colour in ((60, (30, 200, 240)), (82, (240, 60, 30))):  # touching bodies, a head each
        frame[40:100, x0 : x0 + 22] = colour
        frame[28:40, x0 + 6 : x0 + 16] = colour
    det = BackgroundDetector()
    det.prime_plate(plate)
    d = det.detect(frame, 0)
    assert len(d) == 2
    left, right = sorted(d.boxes.tolist())
    assert abs(left[0] - 60) <= 2 and abs(right[2] - 104) <= 2 and abs(left[2] - 82) <= 4 and abs(right[0] - 82) <= 4


def test_a_split_side_keeps_its_own_rows_not_the_neighbours_shadow_past_the_cut() -> None:
    """A far picker beside a near one whose shadow reaches under her: her box must end at her own feet (the
    shadow's tip used to double her height)."""
    plate = _scene()
    frame = plate.copy()
    frame[40:70, 50:64] = (30, 200, 240)  # far picker, 36 px tall with her head
    frame[34:40, 54:60] = (30, 200, 240)
    frame[20:110, 66:96] = (240, 60, 30)  # near picker
    frame[50:54, 64:66] = (240, 60, 30)  # her hand touches the far picker
    frame[104:110, 52:66] = (20, 20, 20)  # her shadow's tip, under the far picker's column
    boxes = {}
    for name in ("default", "split-columns"):  # the latter: every row of a side's columns, the default until 12-18
        det = BackgroundDetector(BackgroundConfig.preset(name))
        det.prime_plate(plate)
        d = det.detect(frame, 0)
        assert len(d) == 2
        boxes[name] = sorted(d.boxes.tolist())
    far, near = boxes["default"]
    assert abs(far[1] - 34) <= 2 and abs(far[3] - 70) <= 3, far  # not down to the shadow at row 110
    assert abs(near[1] - 20) <= 2 and abs(near[3] - 110) <= 2 and abs(near[2] - 96) <= 2, near
    assert boxes["split-columns"][0][3] >= 108 and boxes["split-columns"][1] == near


def test_rendered_clip_with_plate_finds_both_pickers(tmp_path) -> None:
    from harvestsim.video import RenderConfig, write_labelled_video

    n = 16
    timelines = [[ActivitySegment(0, n, Activity.PICKING)],
                 [ActivitySegment(0, n // 2, Activity.WALKING), ActivitySegment(n // 2, n, Activity.PICKING)]]
    cfg = RenderConfig.preset("polytunnel").replace(width=160, height=120)
    distances = [np.full(n, 4.0), np.linspace(6.0, 7.5, n)]  # side by side in the image, touching
    video = load_video(write_labelled_video(tmp_path / "clip", timelines, cfg, seed=3, n_frames=n,
                                            distances=distances))
    # the shipped settings, which every video gets: a 160x120 video is modelled at its own size (working_height
    # 240 never enlarges) with a 2-pixel sway tolerance; modelled at half size (80x60, the default until 2026-12-17)
    # the far picker is lost more often (recall 0.62-0.88 on seeds 3-5)
    config = PipelineConfig(detector=DetectorSpec("background", BackgroundConfig()))
    det = config.detector.build(video)
    det.prepare(video)
    assert det.primed_from == "plate"
    q = detection_quality(video, config)
    assert q.visible >= 2 * n - 2 and q.recall >= 0.85 and q.precision >= 0.9, q
    assert 0 < q.found_tight <= q.found and q.recall_tight <= q.recall
    legacy = detection_quality(video, PipelineConfig(detector=DetectorSpec("background",
                                                                           BackgroundConfig.preset("legacy"))))
    assert legacy.recall < q.recall


def test_small_videos_are_modelled_at_their_own_size_so_a_far_picker_survives_the_opening() -> None:
    for rows, expected in ((480, 0.5), (240, 1.0), (120, 1.0), (960, 0.25)):
        assert BackgroundDetector().model_scale(rows) == expected
    assert BackgroundDetector(BackgroundConfig.preset("full-resolution")).model_scale(480) == 1.0
    plate = _scene()
    frame = plate.copy()
    frame[40:50, 100:104] = (30, 200, 240)  # a picker far down the row: 4 x 10 px of a 160x120 frame
    found = {}
    for name, config in (("default", BackgroundConfig()), ("half size", BackgroundConfig(working_height=0))):
        det = BackgroundDetector(config)
        det.prime_plate(plate)
        found[name] = det.detect(frame, 0)
    assert len(found["default"]) == 1 and len(found["half size"]) == 0  # 2 x 5 px at half size: opened away
    x0, y0, x1, y1 = found["default"].boxes[0]
    assert abs(x0 - 100) <= 1 and abs(y0 - 40) <= 1 and abs(x1 - 104) <= 1 and abs(y1 - 50) <= 1


def test_config_validation_names_the_field() -> None:
    with pytest.raises(ConfigError, match=r"background\.method"):
        BackgroundConfig(method="vibe")
    with pytest.raises(ConfigError, match=r"background\.shadow_ratio"):
        BackgroundConfig(shadow_ratio=(0.9, 0.5))
    with pytest.raises(ConfigError, match="allowed"):
        BackgroundConfig.preset("nope")
    assert BackgroundConfig.preset("legacy").method == "mog2"
    with pytest.raises(ConfigError, match=r"background\.working_height"):
        BackgroundConfig(working_height=8)
