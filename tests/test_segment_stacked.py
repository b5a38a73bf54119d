"""The default method's height and part-size rules on synthetic voxel scenes (issue 5): a lamp
seen as a base and a shade is one lamp, books on two shelves stay two, a size-prior split that
cuts a chair in two uses one part fewer, three pillows in a row are counted by their long side.
Each test also runs with its rule turned off, and that fails."""

import json

import numpy as np
import pytest

from clr3d_core.errors import InputError
from clr3d_core.segment import SegmentConfig, SizePrior, segment_instances
from clr3d_core.segment.prior import vertical_extent
from segment_scenes import VS, box_shell, voxels_from

NAMES = ("lamp", "book", "chair", "laptop", "bookshelf", "floor")
EXACT = SegmentConfig(label_spread=0.0)


def _count(parts, cfg, prior, label):
    inst, _ = segment_instances(voxels_from(parts, NAMES), cfg, prior)
    return sum(i.label == label for i in inst)


def _floor_lamp(x, y, gap=0.32):
    """A floor lamp at (x, y): a 0.36 m square base (z 0-0.4) and a 0.44 m square, 0.6 m tall
    shade ``gap`` metres above it; its pole is too thin to be seen."""
    base = box_shell((x, y, 0.0), (x + 0.36, y + 0.36, 0.4), solid=True)
    z0 = 0.4 + gap + VS
    shade = box_shell((x - 0.04, y - 0.04, z0), (x + 0.4, y + 0.4, z0 + 0.6))
    return [(base, "lamp"), (shade, "lamp")]


LAMPS = SizePrior({"lamp": 0.16}, {"lamp": 0.22}, smallest={"lamp": 0.1},
                  longest={"lamp": 0.5}, counts={"lamp": 8}, tallest={"lamp": 1.9})


def test_a_lamp_seen_as_base_and_shade_is_one_lamp():
    parts = _floor_lamp(0, 0)
    assert _count(parts, EXACT, LAMPS, "lamp") == 1
    assert _count(parts, EXACT.replace(height_margin=0.0), LAMPS, "lamp") == 2  # rule off
    no_height = SizePrior(LAMPS.median, LAMPS.largest, smallest=LAMPS.smallest,
                          longest=LAMPS.longest, counts=LAMPS.counts)
    assert _count(parts, EXACT, no_height, "lamp") == 2  # without a height the rule is off


def test_stacked_merging_needs_overlapping_footprints_and_one_lamps_height():
    assert _count(_floor_lamp(0, 0, gap=0.9), EXACT, LAMPS, "lamp") == 1  # 1.94 m tall
    assert _count(_floor_lamp(0, 0, gap=1.6), EXACT, LAMPS, "lamp") == 2  # 2.64 m: two lamps
    base, shade = _floor_lamp(0, 0)
    beside = [base, (shade[0] + np.array([0.6, 0.0, 0.0]), "lamp")]  # shade not over the base
    assert _count(beside, EXACT, LAMPS, "lamp") == 2


def test_books_on_two_shelves_stay_two():
    # two 0.04 x 0.2 x 0.24 m books one above the other, 0.12 m of shelf between them: one
    # footprint, but together 0.6 m tall, twice any book
    books = [(box_shell((0, 0, z), (0.04, 0.2, z + 0.24), solid=True), "book")
             for z in (0.1, 0.48)]
    shelf = [(box_shell((-0.1, -0.1, 0.38), (0.3, 0.3, 0.42), solid=True), "bookshelf")]
    prior = SizePrior({"book": 0.012}, {"book": 0.03}, smallest={"book": 0.006},
                      longest={"book": 0.3}, counts={"book": 40}, tallest={"book": 0.3})
    cfg = EXACT.replace(merge_gap=0.0)  # only the stacked rule could join them
    assert _count(books + shelf, cfg, prior, "book") == 2
    tall_books = SizePrior(prior.median, prior.largest, smallest=prior.smallest,
                           longest=prior.longest, counts=prior.counts, tallest={"book": 0.7})
    assert _count(books + shelf, cfg, tall_books, "book") == 1  # a height prior that allows it


BOOKS = SizePrior({"book": 0.012}, {"book": 0.03}, smallest={"book": 0.006},
                  longest={"book": 0.3}, counts={"book": 40}, tallest={"book": 0.3})


def test_books_linked_across_a_shelf_board_are_cut_at_the_empty_layer():
    # one empty voxel layer (the board, z 0.38) between two books: link_gap joins them into one
    # fragment 0.6 m tall, twice any book
    books = [(box_shell((0, 0, z), (0.04, 0.2, z + 0.24), solid=True), "book")
             for z in (0.1, 0.42)]
    shelf = [(box_shell((-0.1, -0.1, 0.38), (0.3, 0.3, 0.38), solid=True), "bookshelf")]
    assert _count(books + shelf, EXACT, BOOKS, "book") == 2
    assert _count(books + shelf, EXACT.replace(height_margin=0.0), BOOKS, "book") == 1


def test_a_tall_column_without_an_empty_layer_is_not_cut():
    # a vase taller than any book-sized prior expects, but one column: no layer to cut at
    vase = [(box_shell((0, 0, 1.0), (0.08, 0.08, 1.44), solid=True), "book")]
    assert _count(vase, EXACT, BOOKS, "book") == 1


CHAIRS = SizePrior({"chair": 0.25}, {"chair": 0.3}, smallest={"chair": 0.2})


def test_a_split_that_cuts_a_chair_uses_one_part_fewer():
    # six 0.52 m chairs in a 3 x 2 block, 2 cm apart: the footprint reads seven median chairs,
    # and seven k-means parts cut one chair in two halves smaller than any chair
    s = 0.52
    parts = [(box_shell((i * (s + 0.02), j * (s + 0.02), 0),
                        (i * (s + 0.02) + s, j * (s + 0.02) + s, 0.88)), "chair")
             for i in range(3) for j in range(2)]
    assert _count(parts, EXACT, CHAIRS, "chair") == 6
    assert _count(parts, EXACT.replace(part_floor=0.0), CHAIRS, "chair") == 7


def test_touching_chairs_of_usual_size_are_still_split():
    parts = [(box_shell((i * 0.5, 0, 0), (i * 0.5 + 0.48, 0.48, 0.88)), "chair")
             for i in range(3)]
    assert _count(parts, EXACT, CHAIRS, "chair") == 3


def test_three_pillows_in_a_row_are_counted_by_their_long_side():
    # 0.36 x 0.6 m pillows touching end to end: 0.75 m2 is 2.3 median pillows by area, but the
    # 1.88 m row holds three median long sides
    names = ("pillow", "bed", "floor")
    row = [(box_shell((0, y, 0.55), (0.36, y + 0.6, 0.65)), "pillow") for y in (0.0, 0.64, 1.28)]
    sides = SizePrior({"pillow": 0.32}, {"pillow": 0.36}, smallest={"pillow": 0.2},
                      longest={"pillow": 0.76}, side={"pillow": 0.6})
    vox = voxels_from(row, names)
    assert len(segment_instances(vox, EXACT, sides)[0]) == 3
    no_side = SizePrior(sides.median, sides.largest, smallest=sides.smallest,
                        longest=sides.longest)
    assert len(segment_instances(vox, EXACT, no_side)[0]) == 2


def test_the_part_floor_of_a_category_seen_twice_is_below_its_median():
    # two pillows measured: their smallest is about their median, and a true third of a row of
    # three would fall below it; a category seen fewer than FEW times gets median / spread
    names = ("pillow", "bed", "floor")
    row = [(box_shell((0, y, 0.55), (0.36, y + 0.6, 0.65)), "pillow") for y in (0.0, 0.64, 1.28)]
    kw = dict(smallest={"pillow": 0.3}, longest={"pillow": 0.76}, side={"pillow": 0.6},
              spread=1.5)
    seen_twice = SizePrior({"pillow": 0.32}, {"pillow": 0.36}, counts={"pillow": 2}, **kw)
    assert seen_twice.least("pillow") == pytest.approx(0.32 / 1.5)
    vox = voxels_from(row, names)
    assert len(segment_instances(vox, EXACT, seen_twice)[0]) == 3
    seen_often = SizePrior({"pillow": 0.32}, {"pillow": 0.36}, counts={"pillow": 20}, **kw)
    assert seen_often.least("pillow") == 0.3
    assert len(segment_instances(vox, EXACT, seen_often)[0]) == 2  # the smallest seen as it is


def test_heights_are_learnt_saved_and_loaded(tmp_path):
    prior = SizePrior.from_instances({"lamp": [0.1, 0.2], "cup": [0.01] * 6}, "test",
                                     fallback=SizePrior({}, {}),
                                     heights={"lamp": [0.5, 1.6], "cup": [0.1] * 6,
                                              "ghost": [1.0]},
                                     extents={"lamp": [0.3, 0.5], "cup": [0.1] * 6})
    assert prior.tallest == {"lamp": 1.6, "cup": 0.1}  # a height without an area is not kept
    assert prior.side == {"lamp": 0.4, "cup": 0.1} and prior.longest["lamp"] == 0.5
    # a category measured fewer than FEW times gets the pooled spread on its tallest
    assert prior.tall("lamp") == pytest.approx(1.6 * prior.spread)
    assert prior.tall("cup") == pytest.approx(0.1)
    assert prior.tall("ghost") is None
    path = tmp_path / "prior.json"
    path.write_text(json.dumps(prior.to_dict()))
    assert SizePrior.load(path) == prior
    bad = prior.to_dict() | {"tallest": {"lamp": -1.0}}
    path.write_text(json.dumps(bad))
    with pytest.raises(InputError):
        SizePrior.load(path)


def test_vertical_extent_counts_the_node_cubes():
    pts = box_shell((0, 0, 0.2), (0.1, 0.1, 0.6))
    assert vertical_extent(pts, VS) == pytest.approx(0.44)
    assert vertical_extent(np.zeros((0, 3)), VS) == 0.0


def test_new_settings_are_validated():
    with pytest.raises(InputError):
        SegmentConfig(stack_overlap=0.0)
    with pytest.raises(InputError):
        SegmentConfig(part_floor=-1.0)
    with pytest.raises(InputError):
        SegmentConfig(height_margin=-0.5)
