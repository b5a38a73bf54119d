"""The default method's fragment rules on synthetic voxel scenes (issue 5): partial fragments of
one object merge, touching objects stay apart, label noise is dropped, small categories split
into the fewest parts that fit. Each test also runs with its rule turned off, and that fails."""

import numpy as np
import pytest

from clr3d_core.segment import SegmentConfig, SizePrior, VoxelLabels, segment_instances
from clr3d_core.segment.prior import cells_extent, footprint_extent
from segment_scenes import VS, box_shell, voxels_from

NAMES = ("chair", "book", "floor")
PRIOR = SizePrior({"chair": 0.25, "book": 0.016}, {"chair": 0.3, "book": 0.034},
                  smallest={"chair": 0.2, "book": 0.006})
OFF = SegmentConfig(merge_gap=0.0)


def _chair(x, y, gap_voxels=0):
    """A chair at (x, y): a 0.48 x 0.48 m seat-and-back shell (z 0.44-0.88) over a solid
    0.28 x 0.28 m pedestal (z 0-0.44), the pedestal's top ``gap_voxels`` layers unseen."""
    top = box_shell((x, y, 0.44), (x + 0.48, y + 0.48, 0.88))
    base = box_shell((x + 0.1, y + 0.1, 0.0), (x + 0.38, y + 0.38, 0.44), solid=True)
    base = base[base[:, 2] < 0.44 - gap_voxels * VS - 1e-6]
    return [(top, "chair"), (base, "chair")]


def _count(parts, cfg, prior=PRIOR):
    inst, dropped = segment_instances(voxels_from(parts, NAMES), cfg, prior)
    return sum(i.label == "chair" for i in inst), dropped


@pytest.mark.parametrize("gap", [3, 5])
def test_a_chair_cut_by_unseen_voxels_is_counted_once(gap):
    # link_gap 1 bridges up to two empty voxels; wider strips of unseen voxels cut the chair
    assert _count(_chair(0, 0, gap), SegmentConfig())[0] == 1
    assert _count(_chair(0, 0, gap), OFF)[0] == 2


def test_a_one_voxel_gap_is_bridged_by_either_rule():
    parts = _chair(0, 0, 1)
    assert _count(parts, SegmentConfig())[0] == 1
    assert _count(parts, SegmentConfig(link_gap=1, merge_gap=0.0))[0] == 1
    assert _count(parts, SegmentConfig(link_gap=0, merge_gap=0.0))[0] == 2


def test_two_touching_chairs_stay_two_and_keep_their_pedestals():
    parts = _chair(0, 0, 3) + _chair(0.5, 0, 3)  # seats touch; pedestals cut off below
    inst, _ = segment_instances(voxels_from(parts, NAMES), SegmentConfig(), PRIOR)
    assert len(inst) == 2
    xs = sorted(float(i.center[0]) for i in inst)
    assert xs[1] - xs[0] == pytest.approx(0.5, abs=0.08)
    assert all(i.box_min[2] < 0.05 for i in inst)  # each instance reaches its pedestal's foot
    assert _count(parts, OFF)[0] == 4  # without the merge the pedestals are chairs of their own


def test_whole_objects_close_together_never_merge():
    # two chairs 0.2 m apart: neither is partial, and together they exceed one chair
    parts = [(box_shell((x, 0, 0), (x + 0.48, 0.48, 0.88)), "chair") for x in (0.0, 0.68)]
    assert _count(parts, SegmentConfig(merge_gap=0.3))[0] == 2
    # a partial chair next to a whole one: the union would not fit one chair (exact voxels,
    # so no allowance for a ring of fused labels)
    half = [(box_shell((0.68, 0, 0), (0.92, 0.48, 0.88)), "chair")]
    assert _count(parts[:1] + half, SegmentConfig(merge_gap=0.3, label_spread=0.0))[0] == 2


def test_label_noise_fragments_are_dropped_relative_to_the_category():
    rng = np.random.default_rng(0)
    specks = []
    for k in range(6):  # 3 x 3 x 3 voxel blobs of stray chair labels far from the chair
        c = np.array([3.0 + k * 0.6, 3.0, 0.4])
        blob = box_shell(c, c + 2 * VS, solid=True)
        specks.append((blob[rng.permutation(len(blob))[:20]], "chair"))
    parts = _chair(0, 0) + specks
    n, dropped = _count(parts, SegmentConfig())
    assert n == 1 and dropped == 6
    # the same blobs are a whole book: the rule is relative to the category's size
    books = [(p, "book") for p, _ in specks]
    inst, _ = segment_instances(voxels_from(books, NAMES), SegmentConfig(), PRIOR)
    assert len(inst) == 6
    # with the rule off every blob counts as a chair
    assert _count(parts, SegmentConfig(noise_area_fraction=0.0, keep_area=0.0))[0] == 7


def test_touching_books_split_into_the_fewest_parts_that_fit():
    # two 0.08 x 0.2 m books side by side, their footprint widened by a ring of fused labels:
    # 0.0768 m2 is 4.8 median books, but two parts of it each fit one book
    blob = box_shell((0, 0, 0.4), (0.2, 0.28, 0.6))
    vox = voxels_from([(blob, "book")], NAMES)
    inst, _ = segment_instances(vox, SegmentConfig(), PRIOR)
    assert len(inst) == 2
    old, _ = segment_instances(vox, SegmentConfig(small_cells=0, label_spread=0.0,
                                                  cut_fraction=0.0), PRIOR)
    assert len(old) == 5  # round(area / median): the rule for large categories


def test_footprint_extent_measures_the_long_side_at_any_orientation():
    cells = np.argwhere(np.ones((6, 20), bool))
    assert cells_extent(cells, VS) == pytest.approx(20 * VS)
    t = np.deg2rad(40)
    rot = np.rint(cells @ np.array([[np.cos(t), np.sin(t)], [-np.sin(t), np.cos(t)]]))
    assert cells_extent(rot, VS) == pytest.approx(20 * VS, rel=0.12)
    pts = box_shell((0, 0, 0), (0.48, 1.2, 0.4))
    assert footprint_extent(pts, VS) == pytest.approx(1.24, abs=VS)


def test_merge_respects_the_long_side_prior():
    # two 0.06 x 0.5 m pictures 0.2 m apart on a wall: by area they would fit one picture
    names = ("picture", "wall", "floor")
    pics = [(box_shell((0, y, 1.2), (0.04, y + 0.5, 1.6)), "picture") for y in (0.0, 0.7)]
    prior = SizePrior({"picture": 0.05}, {"picture": 0.08}, longest={"picture": 0.6})
    cfg = SegmentConfig(part_fraction=2.0)  # both count as partial: only the long side stops it
    inst, _ = segment_instances(voxels_from(pics, names), cfg, prior)
    assert len(inst) == 2
    no_side = SizePrior({"picture": 0.05}, {"picture": 0.08})
    inst, _ = segment_instances(voxels_from(pics, names), cfg, no_side)
    assert len(inst) == 1


def test_learnt_long_sides_are_saved_and_loaded(tmp_path):
    import json

    prior = SizePrior.from_instances({"chair": [0.2, 0.3]}, "test", fallback=SizePrior({}, {}),
                                     extents={"chair": [0.5, 0.62], "ghost": [1.0]})
    assert prior.longest == {"chair": 0.62}  # a side without an area is not kept
    path = tmp_path / "prior.json"
    path.write_text(json.dumps(prior.to_dict()))
    assert SizePrior.load(path) == prior


def test_two_pillows_end_to_end_split_by_the_long_side():
    # 0.36 x 0.5 m pillows touching end to end: 0.36 m2 in all fits one large pillow's area
    names = ("pillow", "bed", "floor")
    pair = [(box_shell((0, y, 0.55), (0.36, y + 0.48, 0.65)), "pillow") for y in (0.0, 0.5)]
    prior = SizePrior({"pillow": 0.2}, {"pillow": 0.32}, longest={"pillow": 0.6})
    inst, _ = segment_instances(voxels_from(pair, names), SegmentConfig(), prior)
    assert len(inst) == 2
    area_only = SizePrior({"pillow": 0.2}, {"pillow": 0.32})
    assert len(segment_instances(voxels_from(pair, names), SegmentConfig(), area_only)[0]) == 1


def test_floor_read_under_an_object_label_is_cut_off():
    # a 0.8 x 0.6 m patch of floor read as "table" (two lattice levels at the floor), a whole
    # table beside it, and a rug lying flat: the patch is no table, the rug stays a rug
    names = ("table", "rug", "floor")
    prior = SizePrior({"table": 0.8, "rug": 2.0}, {"table": 1.6, "rug": 4.0},
                      tallest={"table": 0.8, "rug": 0.04})
    floor = (box_shell((-1, -1, 0), (4, 3, 0), solid=True), "floor")
    patch = (box_shell((0, 0, 0.04), (0.8, 0.6, 0.08), solid=True), "table")
    table = (box_shell((2, 0, 0.04), (2.8, 0.8, 0.76)), "table")
    rug = (box_shell((0, 1.5, 0.04), (1.2, 2.5, 0.04), solid=True), "rug")
    vox = voxels_from([floor, patch, table, rug], names)
    inst, _ = segment_instances(vox, SegmentConfig(), prior)
    assert sorted(i.label for i in inst) == ["rug", "table"]
    assert min(i.box_min[0] for i in inst if i.label == "table") > 1.9
    # the same patch raised to a table's height is a table top seen alone: kept
    top = (patch[0] + [0, 0, 0.68], "table")
    inst, _ = segment_instances(voxels_from([floor, top, table, rug], names), SegmentConfig(),
                                prior)
    assert sum(i.label == "table" for i in inst) == 2
    # with the rule off, or without a floor to measure from, the patch is a second table
    for cfg, parts in ((SegmentConfig(floor_sheet_height=0.0), [floor, patch, table, rug]),
                       (SegmentConfig(), [patch, table, rug])):
        inst, _ = segment_instances(voxels_from(parts, names), cfg, prior)
        assert sum(i.label == "table" for i in inst) == 2


def test_a_strip_of_floor_along_a_dresser_does_not_make_two_dressers():
    # a 1.6 m dresser with a one-voxel row of floor along the wall read as "dresser" for 1.2 m
    # beyond it: linked, the two are 2.8 m long, more than one dresser, and were split in two
    names = ("dresser", "floor")
    prior = SizePrior({"dresser": 0.6}, {"dresser": 0.9}, longest={"dresser": 1.8},
                      tallest={"dresser": 1.0})
    floor = (box_shell((-1, -1, 0), (6, 4, 0), solid=True), "floor")
    dresser = (box_shell((0.0, 1.2, 0.04), (0.44, 2.8, 0.8)), "dresser")
    strip = (box_shell((0.44, 0.0, 0.04), (0.44, 1.16, 0.04), solid=True), "dresser")
    inst, _ = segment_instances(voxels_from([floor, dresser, strip], names), SegmentConfig(),
                                prior)
    assert len(inst) == 1 and inst[0].box_min[1] > 1.1
    off, _ = segment_instances(voxels_from([floor, dresser, strip], names),
                               SegmentConfig(floor_sheet_height=0.0), prior)
    assert len(off) == 2


def test_the_floor_inside_a_bin_stays_part_of_it():
    names = ("trash can", "floor")
    prior = SizePrior({"trash can": 0.1}, {"trash can": 0.16}, tallest={"trash can": 0.5})
    floor = (box_shell((-1, -1, 0), (2, 2, 0), solid=True), "floor")
    shell = box_shell((0, 0, 0.04), (0.32, 0.32, 0.44))
    walls = shell[shell[:, 2] > 0.05]  # an open bin: no bottom, the floor seen inside it
    inside = box_shell((0.04, 0.04, 0.04), (0.28, 0.28, 0.04), solid=True)
    vox = voxels_from([floor, (walls, "trash can"), (inside, "trash can")], names)
    inst, _ = segment_instances(vox, SegmentConfig(), prior)
    assert len(inst) == 1 and inst[0].n_voxels == vox.n - len(floor[0])
