"""One object under two labels (issue 5): instances of different labels whose boxes overlap by
``label_overlap`` IoU become one, with the label of the one with more nodes; objects that only
touch stay apart."""

import numpy as np
import pytest

from clr3d_core.errors import InputError
from clr3d_core.segment import SegmentConfig, SizePrior, segment
from clr3d_core.segment.overlap import box_iou, merge_overlapping
from clr3d_core.segment.structures import Instance
from segment_scenes import box_shell, voxels_from

NAMES = ("dresser", "desk", "lamp", "nightstand", "floor")
PRIOR = SizePrior({"dresser": 0.6, "desk": 0.8, "lamp": 0.1, "nightstand": 0.2},
                  {"dresser": 1.0, "desk": 1.2, "lamp": 0.2, "nightstand": 0.3})


def _labels(seg):
    return sorted(i.label for i in seg.instances)


def test_a_dresser_read_partly_as_a_desk_is_one_dresser():
    # a solid 1.2 x 0.5 x 0.9 m dresser whose front 0.3 m, along three quarters of its width,
    # is labelled "desk" (fewer nodes than the rest): boxes at 0.46 IoU
    body = box_shell((0, 0, 0), (1.2, 0.5, 0.9), solid=True)
    front = (body[:, 0] < 0.9) & (body[:, 1] < 0.3)
    vox = voxels_from([(body[front], "desk"), (body[~front], "dresser")], NAMES)
    seg = segment(vox, SegmentConfig(), PRIOR)
    assert _labels(seg) == ["dresser"]
    assert seg.instances[0].n_voxels == len(body)
    assert seg.instances[0].box_min[0] == pytest.approx(0.0)
    off = segment(vox, SegmentConfig(label_overlap=0.0), PRIOR)
    assert _labels(off) == ["desk", "dresser"]


def test_a_lamp_on_a_nightstand_stays_a_lamp():
    stand = box_shell((0, 0, 0), (0.5, 0.4, 0.6))
    lamp = box_shell((0.1, 0.1, 0.64), (0.3, 0.3, 1.1))
    vox = voxels_from([(stand, "nightstand"), (lamp, "lamp")], NAMES)
    assert _labels(segment(vox, SegmentConfig(), PRIOR)) == ["lamp", "nightstand"]


def test_the_largest_overlap_merges_first_and_ids_are_renumbered():
    pts = np.array([[x, 0.0, 0.0] for x in np.arange(0, 1.01, 0.04)])

    def inst(i, label, lo, hi):
        nodes = np.flatnonzero((pts[:, 0] >= lo - 1e-9) & (pts[:, 0] <= hi + 1e-9))
        return Instance(i, label, nodes, (lo, 0.0, 0.0), (hi, 0.0, 0.0))

    items = [inst(0, "lamp", 0.8, 1.0), inst(1, "dresser", 0.0, 0.6), inst(2, "desk", 0.08, 0.6)]
    out, merged = merge_overlapping(items, pts, 0.04, SegmentConfig())
    assert merged == 1
    assert [(i.id, i.label) for i in out] == [(0, "lamp"), (1, "dresser")]
    assert out[1].box_min[0] == pytest.approx(0.0) and out[1].n_voxels == 16
    same, _ = merge_overlapping(items, pts, 0.04, SegmentConfig(method="dbscan"))
    assert len(same) == 3


def test_box_iou_and_validation():
    np.testing.assert_allclose(box_iou([0, 0, 0], [2, 1, 1], [1, 0, 0], [3, 1, 1]), [[1 / 3]])
    with pytest.raises(InputError, match="label_overlap"):
        SegmentConfig(label_overlap=1.5)
