"""The segment benchmark's scores: box IoU, AP, touching boxes, room IoU, aggregation."""

import numpy as np
import pytest

from clr3d_core.eval.segment_bench import aggregate
from clr3d_core.eval.segment_metrics import average_precision, box_iou, boxes_touch, \
    match_detections, room_ious
from clr3d_core.scene.structures import RoomRecord
from clr3d_core.segment import FloorPlan


def test_box_iou_of_known_boxes():
    a_min, a_max = np.array([[0, 0, 0]]), np.array([[2, 1, 1]])
    b_min, b_max = np.array([[1, 0, 0], [5, 5, 5]]), np.array([[3, 1, 1], [6, 6, 6]])
    np.testing.assert_allclose(box_iou(a_min, a_max, b_min, b_max), [[1 / 3, 0.0]])


def test_average_precision_and_matching():
    iou = np.array([[0.9, 0.0], [0.6, 0.0], [0.0, 0.7]])
    tp = match_detections(iou, np.array([0, 1, 2]))
    assert tp.tolist() == [True, False, True]  # the second box duplicates the first
    assert average_precision(np.array([3.0, 2.0, 1.0]), tp, 2) == pytest.approx(
        0.5 + 0.5 * 2 / 3)
    assert average_precision(np.array([3.0, 1.0]), np.array([True, True]), 2) == 1.0
    assert average_precision(np.zeros(0), np.zeros(0, bool), 3) == 0.0
    assert average_precision(np.zeros(0), np.zeros(0, bool), 0) is None


def test_boxes_touch():
    lo = np.array([[0, 0, 0], [0.5, 0, 0]])
    assert boxes_touch(lo, lo + 0.5, 0.01)
    assert not boxes_touch(lo * 2, lo * 2 + 0.5, 0.01)


def test_room_iou_on_a_raster():
    rooms = -np.ones((40, 20), np.int32)
    rooms[0:20, :] = 0
    rooms[20:40, :] = 1
    plan = FloorPlan((0.05, 0.05), 0.1, rooms, np.zeros_like(rooms, bool))
    gt = [RoomRecord(7, "a", ((0, 0), (2, 0), (2, 2), (0, 2))),
          RoomRecord(8, "b", ((2, 0), (3, 0), (3, 2), (2, 2)))]
    iou, per_gt = room_ious(plan, gt)
    assert per_gt[0] == pytest.approx(1.0)
    assert per_gt[1] == pytest.approx(0.5)


def test_aggregate_counts_and_touching_subset():
    det = {"scores": [1.0], "tp": [True], "n_gt": 1}
    scenes = [{"level": "multi-room", "counts": {"chair": [2, 2], "bed": [1, 1]},
               "touching": ["chair"], "rooms_gt": 2, "rooms_pred": 2, "room_iou": [1.0, 0.8],
               "room_assign": [1, 1],
               "detections": {"chair": {"scores": [2.0, 1.0], "tp": [True, True], "n_gt": 2},
                              "bed": det}},
              {"level": "multi-room", "counts": {"chair": [3, 1], "bed": [1, 1]},
               "touching": ["chair"], "rooms_gt": 3, "rooms_pred": 2, "room_iou": [1.0, 0.6, 0],
               "room_assign": [0, 1],
               "detections": {"chair": {"scores": [5.0], "tp": [False], "n_gt": 3},
                              "bed": det}}]
    r = aggregate(scenes)
    assert r["count_acc"] == 0.75 and r["count_acc_touching"] == 0.5
    assert r["room_count_acc"] == 0.5 and r["room_miou"] == pytest.approx(0.68)
    assert r["room_assign_acc"] == 0.5
    assert r["count_acc_per_category"] == {"bed": 1.0, "chair": 0.5}
    # chairs: ranked F, T, T against 5 instances -> AP 0.4 * 2/3; beds: AP 1
    assert r["ap50_touching"] == pytest.approx(0.4 * 2 / 3, abs=1e-3)
    assert r["ap50"] == pytest.approx((1 + 0.4 * 2 / 3) / 2, abs=1e-3)


def test_objects_the_capture_did_not_see_are_not_counted():
    from clr3d_core.eval.segment_bench import score_scene
    from clr3d_core.scene.structures import GroundTruth, ObjectRecord
    from clr3d_core.segment import Segmentation
    from clr3d_core.segment.structures import Instance

    def chair(i, x, seen):
        return ObjectRecord(i, "chair", 0, (x, 0.0, 0.0), (x + 0.5, 0.5, 0.9), seen=seen)

    gt = GroundTruth("s", "single-room", rooms=(), objects=(
        chair(1, 0.0, 0.2), chair(2, 3.0, 0.0)), structures=())
    seg = Segmentation("default", (Instance(1, "chair", np.arange(5), (0.0, 0.0, 0.0),
                                            (0.5, 0.5, 0.9)),), ())
    assert score_scene(seg, gt, 0.04)["counts"]["chair"] == [1, 1]
    assert score_scene(seg, gt, 0.04, seen_only=False)["counts"]["chair"] == [2, 1]  # mesh
    unrecorded = GroundTruth("s", "single-room", rooms=(), objects=(
        chair(1, 0.0, None), chair(2, 3.0, None)), structures=())
    assert score_scene(seg, unrecorded, 0.04)["counts"]["chair"] == [2, 1]


def test_mesh_voxels_are_segmented_without_label_spread():
    from clr3d_core.segment import SegmentConfig

    assert SegmentConfig.for_source("mesh", method="dbscan").label_spread == 0.0
    assert SegmentConfig.for_source("mesh").method == SegmentConfig().method
    assert SegmentConfig.for_source("field") == SegmentConfig()
