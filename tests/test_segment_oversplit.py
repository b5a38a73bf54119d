"""Over-splitting by the size-prior split on fused-label voxels (issue 5), in tiny synthetic
voxel sets: a ring of chairs round a table, a thin object widened by a ring of fused labels,
the two halves of one compact object, a category seen once. Each test also runs with its rule
turned off (or shows the old measure), and that gives the old, wrong count."""

import numpy as np
import pytest

from clr3d_core.errors import InputError
from clr3d_core.segment import SegmentConfig, SizePrior, segment_instances
from clr3d_core.segment.instances import rejoin_cut
from clr3d_core.segment.prior import footprint_cells, grown_area
from segment_scenes import VS, box_shell, voxels_from

EXACT = SegmentConfig(label_spread=0.0)


def _count(parts, names, cfg, prior, label):
    inst, _ = segment_instances(voxels_from(parts, names), cfg, prior)
    return sum(i.label == label for i in inst)


def test_floor_enclosed_by_a_ring_of_chairs_is_not_their_footprint():
    # ten 0.48 m chairs touching in a closed 4 x 3 ring round a 1.0 x 0.5 m patch of floor (the
    # table above it carries another label): the enclosed floor is no chair's inside
    names = ("chair", "floor")
    cells = [(i, j) for i in range(4) for j in range(3) if i in (0, 3) or j in (0, 2)]
    parts = [(box_shell((i * 0.5, j * 0.5, 0), (i * 0.5 + 0.48, j * 0.5 + 0.48, 0.88)), "chair")
             for i, j in cells]
    prior = SizePrior({"chair": 0.25}, {"chair": 0.3})
    assert len(cells) == 10
    assert _count(parts, names, EXACT, prior, "chair") == 10
    pts = np.concatenate([p for p, _ in parts])
    filled = len(footprint_cells(pts, VS)) * VS * VS
    kept = len(footprint_cells(pts, VS, max_hole=0.25)) * VS * VS
    assert filled - kept > 0.4  # the old measure counted the enclosed floor: 12 chairs' worth
    assert round(filled / 0.25) == 12


def test_a_small_hole_inside_one_object_is_still_filled():
    ring = box_shell((0, 0, 0), (0.36, 0.36, 0.4))  # a hollow trash can seen from all sides
    full = footprint_cells(ring, VS)
    assert len(footprint_cells(ring, VS, max_hole=0.1)) == len(full) == 10 * 10


def test_a_thin_object_widened_by_fused_labels_is_one_instance():
    # a 0.8 m mirror, one voxel thick in the mesh the prior was learnt from (21 cells, 0.034
    # m²); fused labels widen it by one voxel: twice the area of any mirror seen
    names = ("mirror", "wall")
    mirror = [(box_shell((0, 0, 1.0), (0.04, 0.8, 1.8), solid=True), "mirror")]
    prior = SizePrior({"mirror": 0.034}, {"mirror": 0.036}, longest={"mirror": 0.84})
    assert _count(mirror, names, SegmentConfig(), prior, "mirror") == 1
    assert _count(mirror, names, EXACT, prior, "mirror") == 2  # the rule off: split in two


def test_grown_area_models_a_ring_round_a_rectangle():
    assert grown_area(0.08, 0.8, 0.02) == pytest.approx(0.84 * 0.14)
    assert grown_area(0.25, None, 0.02) == pytest.approx(0.54 ** 2)  # a square without a side
    assert grown_area(0.25, 0.1, 0.02) == pytest.approx(0.54 ** 2)  # a side below the square's
    assert grown_area(0.25, 0.6, 0.0) == 0.25


def test_the_halves_of_one_compact_object_join_again():
    # a solid 0.36 m trash can, larger than any seen: the size prior splits it in two halves
    # that share its whole cross-section
    names = ("trash can", "floor")
    can = [(box_shell((0, 0, 0), (0.36, 0.36, 0.36), solid=True), "trash can")]
    prior = SizePrior({"trash can": 0.085}, {"trash can": 0.09})
    assert _count(can, names, SegmentConfig(), prior, "trash can") == 1
    assert _count(can, names, SegmentConfig(cut_fraction=0.0), prior, "trash can") == 2


def test_touching_objects_meet_along_a_small_contact_and_stay_apart():
    # two solid 0.36 m cans touching along one edge of their bases only
    names = ("trash can", "floor")
    a = box_shell((0, 0, 0), (0.36, 0.36, 0.36), solid=True)
    b = box_shell((0.40, 0, 0), (0.76, 0.36, 0.36), solid=True)
    bridge = box_shell((0.36, 0.16, 0), (0.40, 0.2, 0.04), solid=True)
    vox = voxels_from([(a, "trash can"), (b, "trash can"), (bridge, "trash can")], names)
    prior = SizePrior({"trash can": 0.15}, {"trash can": 0.17})
    inst, _ = segment_instances(vox, SegmentConfig(), prior)
    assert len(inst) == 2
    xs = sorted(float(i.center[0]) for i in inst)
    assert xs[1] - xs[0] == pytest.approx(0.4, abs=0.06)


def test_rejoin_cut_joins_by_the_share_of_touching_nodes():
    ijk = np.stack(np.meshgrid(np.arange(4), np.arange(4), np.arange(4), indexing="ij"),
                   -1).reshape(-1, 3)
    left, right = np.flatnonzero(ijk[:, 0] < 2), np.flatnonzero(ijk[:, 0] >= 2)
    # every node of a 2 x 4 x 4 half touches the other half: 64 touching nodes of 32 each
    assert len(rejoin_cut(ijk, [left, right], 0.35)) == 1
    assert len(rejoin_cut(ijk, [left, right], 2.5)) == 2
    far = np.flatnonzero(ijk[:, 0] == 0), np.flatnonzero(ijk[:, 0] == 3)
    assert len(rejoin_cut(ijk, list(far), 0.01)) == 2  # not touching at all


def test_a_category_seen_once_gets_the_pooled_spread_of_sizes():
    chairs = [0.2, 0.22, 0.25, 0.28, 0.3]
    prior = SizePrior.from_instances({"chair": chairs, "bed": [2.5, 3.0, 3.0, 3.2, 3.6],
                                      "monitor": [0.08]}, "test", fallback=SizePrior({}, {}))
    assert prior.counts == {"chair": 5, "bed": 5, "monitor": 1}
    assert prior.spread == pytest.approx(np.median([0.3 / 0.25, 3.6 / 3.0]))
    assert prior.big("monitor") == pytest.approx(0.08 * prior.spread)
    assert prior.big("chair") == pytest.approx(0.3)  # measured often: its own largest
    # a monitor 35 % larger than the only one seen fits one instance now
    names = ("monitor", "wall")
    mon = [(box_shell((0, 0, 0.8), (0.12, 0.64, 1.2)), "monitor")]
    one = SizePrior({"monitor": 0.08}, {"monitor": 0.08}, longest={"monitor": 0.8})
    seen = SizePrior(one.median, one.largest, "test", longest=one.longest,
                     counts={"monitor": 1}, spread=prior.spread)
    assert _count(mon, names, EXACT, seen, "monitor") == 1
    assert _count(mon, names, EXACT, one, "monitor") == 2


def test_counts_and_spread_are_saved_and_checked(tmp_path):
    import json

    prior = SizePrior.from_instances({"chair": [0.2, 0.25, 0.3, 0.3, 0.35]}, "test",
                                     fallback=SizePrior({}, {}))
    path = tmp_path / "prior.json"
    path.write_text(json.dumps(prior.to_dict()))
    assert SizePrior.load(path) == prior
    bad = dict(prior.to_dict(), spread=0.5)
    path.write_text(json.dumps(bad))
    with pytest.raises(InputError, match="spread"):
        SizePrior.load(path)


def test_a_rug_cut_by_a_gap_hidden_under_a_table_is_one_rug():
    # a 2.0 x 1.2 m rug seen in two pieces: the middle 0.48 m lies under a table top
    names = ("rug", "table", "floor")
    pieces = [(box_shell((x0, 0, 0), (x1, 1.2, 0), solid=True), "rug")
              for x0, x1 in ((0.0, 0.76), (1.24, 2.0))]
    table = [(box_shell((0.6, -0.2, 0.72), (1.4, 1.4, 0.76), solid=True), "table")]
    prior = SizePrior({"rug": 2.5, "table": 1.3}, {"rug": 3.5, "table": 2.0})
    assert _count(pieces + table, names, EXACT, prior, "rug") == 1
    assert _count(pieces + table, names, SegmentConfig(label_spread=0.0, hidden_gap=0.0),
                  prior, "rug") == 2  # the rule off
    # the same gap seen as free floor: two rugs
    floor = [(box_shell((0.8, 0, 0), (1.2, 1.2, 0), solid=True), "floor")]
    assert _count(pieces + floor, names, EXACT, prior, "rug") == 2
