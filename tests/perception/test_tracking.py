"""Tracker id stability through a crossing, short misses, entering/leaving; GT matching."""

import numpy as np

from perception.detectors.base import Detections
from perception.tracking import IouTracker, TrackerConfig, iou_matrix, match_to_ground_truth

H, W = 100, 200


def _dets(boxes: list[tuple[float, float, float, float]]) -> Detections:
    masks = np.zeros((len(boxes), H, W), bool)
    for i, (x0, y0, x1, y1) in enumerate(boxes):
        masks[i, int(y0) : int(y1), int(x0) : int(x1)] = True
    return Detections.from_masks(masks)


def test_ids_stable_through_crossing() -> None:
    tracker = IouTracker()
    ids_a, ids_b = [], []
    for t in range(30):
        xa, xb = 10 + 5 * t, 160 - 5 * t  # A moves right, B left; they cross around t = 15
        obs = tracker.update(_dets([(xa, 20, xa + 30, 80), (xb, 25, xb + 30, 85)]))
        by_y = {round(float(o.box[1])): o.track_id for o in obs}  # A's top is y=20, B's y=25
        ids_a.append(by_y.get(20))
        ids_b.append(by_y.get(25))
    assert len(set(ids_a)) == 1 and len(set(ids_b)) == 1 and ids_a[0] != ids_b[0]


def test_short_miss_keeps_id_long_absence_gets_new_id() -> None:
    tracker = IouTracker(TrackerConfig(max_misses=3))
    first = tracker.update(_dets([(50, 20, 80, 80)]))[0].track_id
    for _ in range(2):
        assert tracker.update(Detections.empty(H, W)) == []
    assert tracker.update(_dets([(52, 20, 82, 80)]))[0].track_id == first
    for _ in range(5):
        tracker.update(Detections.empty(H, W))
    assert tracker.update(_dets([(52, 20, 82, 80)]))[0].track_id != first


def test_iou_and_ground_truth_matching_ignores_invisible_pickers() -> None:
    a = np.array([[0, 0, 10, 10]], np.float32)
    b = np.array([[5, 0, 15, 10], [np.nan] * 4], np.float32)
    iou = iou_matrix(a, b)
    assert iou[0, 0] == np.float32(1 / 3) or abs(iou[0, 0] - 1 / 3) < 1e-6
    assert iou[0, 1] == 0
    assert match_to_ground_truth(a, b, min_iou=0.3) == [(0, 0)]
    assert match_to_ground_truth(a, b, min_iou=0.5) == []
