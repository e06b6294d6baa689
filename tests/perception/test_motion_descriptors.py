"""Flow on MOR crops and descriptors on synthetic image pairs with known motion; CS on hand-made arrays."""

import cv2
import numpy as np
import pytest

from harvestsim.errors import ConfigError
from perception.descriptors import DESCRIPTOR_INDEX, correlation_sensitivity, describe, orientation_degrees
from perception.motion import FlowConfig, FlowEstimator, MorFlow, crop_window


def _texture(h: int, w: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    noise = rng.uniform(0, 255, (h // 4, w // 4)).astype(np.float32)
    return cv2.GaussianBlur(cv2.resize(noise, (w, h), interpolation=cv2.INTER_CUBIC), (0, 0), 1.5).astype(np.uint8)


def _shift(img: np.ndarray, dx: float, dy: float) -> np.ndarray:
    m = np.float32([[1, 0, dx], [0, 1, dy]])
    return cv2.warpAffine(img, m, img.shape[::-1], borderMode=cv2.BORDER_REFLECT)


BOX = np.array([40, 30, 120, 150], np.float32)


def _mask(h: int = 180, w: int = 160) -> np.ndarray:
    m = np.zeros((h, w), bool)
    m[50:130, 55:105] = True
    return m


@pytest.mark.parametrize("method", ["farneback", "dis"])
@pytest.mark.parametrize(("dx", "dy"), [(2.0, 0.0), (1.5, 1.5), (0.0, -2.5), (-2.0, 1.0)])
def test_shift_gives_magnitude_and_orientation(method: str, dx: float, dy: float) -> None:
    prev = _texture(180, 160)
    curr = _shift(prev, dx, dy)
    flow = FlowEstimator(FlowConfig(method=method, working_height=0)).mor_flow(prev, curr, BOX, _mask())
    d = describe(flow, fps=10.0)
    assert flow.n_features == int(_mask().sum())
    assert d[DESCRIPTOR_INDEX["mag_mean"]] == pytest.approx(np.hypot(dx, dy), rel=0.15)
    expected = np.degrees(np.arctan2(dy, dx)) % 180
    median_ori = np.median(orientation_degrees(flow.dx, flow.dy))
    assert min(abs(median_ori - expected), 180 - abs(median_ori - expected)) < 6


def test_downscaled_working_height_keeps_full_frame_units() -> None:
    prev = _texture(180, 160, seed=3)
    curr = _shift(prev, 3.0, 0.0)
    flow = FlowEstimator(FlowConfig(working_height=60)).mor_flow(prev, curr, BOX, _mask())
    assert np.median(flow.dx) == pytest.approx(3.0, rel=0.2)
    assert flow.n_features < int(_mask().sum())  # sampled on the downscaled crop


def test_rotation_spreads_orientation_and_translation_does_not() -> None:
    prev = _texture(180, 160, seed=1)
    rot = cv2.warpAffine(prev, cv2.getRotationMatrix2D((80, 90), 4.0, 1.0), (160, 180), borderMode=cv2.BORDER_REFLECT)
    est = FlowEstimator(FlowConfig(working_height=0))
    d_rot = describe(est.mor_flow(prev, rot, BOX, _mask()), 10.0)
    d_shift = describe(est.mor_flow(prev, _shift(prev, 0.0, 2.0), BOX, _mask()), 10.0)
    i = DESCRIPTOR_INDEX["ori_std"]
    assert d_rot[i] > 3 * d_shift[i]
    assert d_rot[DESCRIPTOR_INDEX["ori_range"]] > 90


def test_normalised_magnitude_is_per_second_and_per_mor_height() -> None:
    flow = MorFlow(np.full(10, 3.0, np.float32), np.zeros(10, np.float32), np.zeros(10), np.zeros(10), 60.0)
    d = describe(flow, fps=20.0)
    assert d[DESCRIPTOR_INDEX["nmag_mean"]] == pytest.approx(3.0 * 20 / 60)
    assert d[DESCRIPTOR_INDEX["nmag_prange"]] == pytest.approx(0.0)


def test_correlation_sensitivity_hand_computed() -> None:
    mag = np.array([1.0, 2.0, 4.0])
    ori = np.array([90.0, 45.0, 0.0])
    # (1*90 + 2*45 + 4*0) / (2 * 3) = 30
    assert correlation_sensitivity(mag, ori) == pytest.approx(30.0)
    assert np.isnan(correlation_sensitivity(np.zeros(0), np.zeros(0)))
    flow = MorFlow(np.array([0.0, 1.0], np.float32), np.array([2.0, 0.0], np.float32), np.zeros(2), np.zeros(2), 10.0)
    # vectors (0, 2) -> mag 2, ori 90; (1, 0) -> mag 1, ori 0: CS = (180 + 0) / 4
    assert describe(flow, 10.0)[DESCRIPTOR_INDEX["cs"]] == pytest.approx(45.0)


def test_empty_and_one_pixel_masks() -> None:
    prev = _texture(180, 160)
    est = FlowEstimator()
    empty = est.mor_flow(prev, prev, BOX, np.zeros((180, 160), bool))
    d = describe(empty, 10.0)
    assert empty.n_features == 0 and np.isnan(d[:-1]).all() and d[-1] == 0
    one = np.zeros((180, 160), bool)
    one[60, 60] = True
    d1 = describe(est.mor_flow(prev, prev, np.array([60, 60, 61, 61], np.float32), one), 10.0)
    assert d1[-1] == 1 and d1[DESCRIPTOR_INDEX["mag_range"]] == 0


def test_crop_window_clips_and_config_validation() -> None:
    assert crop_window(np.array([0, 0, 10, 20]), 0.5, 15, 100) == (0, 0, 15, 15)
    with pytest.raises(ConfigError, match=r"flow\.method"):
        FlowConfig(method="lk")
    with pytest.raises(ConfigError, match="working_height"):
        FlowConfig(working_height=5)
