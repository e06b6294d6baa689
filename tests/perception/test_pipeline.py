"""End to end on tiny generated videos with the oracle and background detectors."""

import numpy as np
import pytest

from harvestsim.activity import MISSING_LABEL
from harvestsim.dataset import load_video
from harvestsim.errors import UserInputError
from perception.calibration import fit_calibration
from perception.detectors import make_detector
from perception.mcm import ThresholdClassifier
from perception.pipeline import PipelineConfig, run_pipeline


@pytest.mark.parametrize("detector", ["oracle", "background"])
def test_pipeline_end_to_end(toy_video, detector: str) -> None:
    video = load_video(toy_video)
    result = run_pipeline(video, PipelineConfig(detector=detector), progress=False)
    n = len(video)
    assert result.descriptors.shape[:2] == (n, 2) and result.gt_class[:, 0].tolist() == [1] * n
    # Both pickers are found in most frames and keep one track id each.
    assert result.detected[1:].mean() > 0.8
    for j in range(2):
        ids = set(result.track_id[result.detected[:, j], j].tolist())
        assert len(ids) == 1
    assert np.isnan(result.descriptors[0]).all()  # no flow on frame 0
    # The walker moves ~2 px/frame to the right: its median orientation is near 0/180.
    a = result.attributes
    assert np.nanmedian(result.descriptors[2:, 1, 0]) > np.nanmedian(result.descriptors[2:, 0, 0]) * 0.5
    assert np.isfinite(a[2:, 1]).all()
    # Classify with a calibration fitted on this very video: labels come out, undetected frames stay missing.
    rows = a.reshape(-1, 4)
    ok = np.isfinite(rows).all(axis=1)
    cal = fit_calibration(rows[ok], result.attribute_form, result.gt_class.reshape(-1)[ok])
    labelled = run_pipeline(video, PipelineConfig(detector=detector), ThresholdClassifier(cal), progress=False)
    assert set(np.unique(labelled.fl)).issubset({MISSING_LABEL, 0, 1})
    assert (labelled.fl[~labelled.detected] == MISSING_LABEL).all()
    assert (labelled.fl[0] == MISSING_LABEL).all()


def test_oracle_is_exact_on_masks(toy_video) -> None:
    video = load_video(toy_video)
    det = make_detector("oracle", video=video)
    frame = next(video.frames())
    d = det.detect(frame, 0)
    assert len(d) == 2 and np.array_equal(d.boxes, np.stack([p.boxes[0] for p in video.labels.pickers]))


def test_maskrcnn_without_weights_and_unknown_detector() -> None:
    with pytest.raises(UserInputError, match="needs --weights"):
        make_detector("maskrcnn")
    with pytest.raises(UserInputError, match="allowed"):
        make_detector("yolo")


@pytest.mark.parametrize("detector", ["oracle", "background"])
def test_public_api_on_rendered_clip(tmp_path, detector: str) -> None:
    """Issue 3's renderer makes the clip; perceive_video returns the documented per-picker streams."""
    from harvestsim.activity import Activity, ActivitySegment
    from harvestsim.video import RenderConfig, write_labelled_video
    from perception import perceive_video

    timelines = [[ActivitySegment(0, 12, Activity.PICKING)],
                 [ActivitySegment(0, 6, Activity.WALKING), ActivitySegment(6, 12, Activity.PICKING)]]
    cfg = RenderConfig.preset("polytunnel").replace(width=160, height=120)
    path = write_labelled_video(tmp_path / "clip", timelines, config=cfg, seed=0)
    video = load_video(path)
    oracle = run_pipeline(video, PipelineConfig(detector="oracle"), progress=False)
    rows = oracle.attributes.reshape(-1, 4)
    ok = np.isfinite(rows).all(axis=1)
    cal = fit_calibration(rows[ok], oracle.attribute_form, oracle.gt_class.reshape(-1)[ok])
    s = perceive_video(video, cal, detector=detector)
    assert s.fl.shape == s.bfl.shape == s.detected.shape == (12, 2) and s.attributes.shape == (12, 2, 4)
    assert s.fl.dtype == np.int8 and (s.fl[~s.detected] == MISSING_LABEL).all()
    assert s.gt_class[:, 1].tolist() == [0] * 6 + [1] * 6
    if detector == "oracle":  # every frame after the first is decided, or undecided inside the model's band
        from perception.activity.default import load_activity_model

        model = load_activity_model()
        p_picking = s.activity_proba[1:, :, 0]
        undecided = s.fl[1:] < 0
        assert s.detected.all() and np.isfinite(p_picking).all()
        assert ((p_picking[undecided] > model.np_threshold) & (p_picking[undecided] <= model.threshold)).all()
