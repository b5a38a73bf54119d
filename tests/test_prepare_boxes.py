"""Instance boxes of prepared scenes: the top face is read where nothing rests on the instance
(``clr3d_core.prepare.boxes``), so labels bleeding across a contact keep the contact relations."""

import numpy as np
import pytest

from clr3d_core.errors import InputError
from clr3d_core.prepare.boxes import BoxConfig, instance_boxes, surface_heights
from clr3d_core.reason.relations import GeometricRelations
from clr3d_core.reason.sceneview import Instance

V = 0.04  # voxel size, metres; centres at integer multiples of V


def _block(x0, x1, y0, y1, z0, z1):
    """(n, 3) voxel centres filling the lattice cells with centres in the given ranges."""
    axes = [np.arange(round(a / V), round(b / V) + 1) * V for a, b in
            ((x0, x1), (y0, y1), (z0, z1))]
    return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)


def _scene(*parts):
    """Points and instance ids from ``(instance id, points)`` pairs (later parts win a voxel)."""
    owner: dict[tuple[int, int, int], int] = {}
    for k, pts in parts:
        for p in np.rint(pts / V).astype(int):
            owner[tuple(p)] = k
    keys = np.array(list(owner), float) * V
    return keys, np.array(list(owner.values()), np.int64)


def _instance(k, label, boxes):
    lo, hi = boxes[k]
    return Instance(k, label, 0, lo, hi)


def _table_with_cup(bleed: bool):
    """A table (top slab 0.68-0.72 m, four legs) and a cup on it (0.76-0.92 m, 3x3 columns);
    with ``bleed`` the cup's middle column carries the table's instance up to 0.84 m, as fused
    labels do at a contact."""
    table = np.vstack([_block(0.0, 1.0, 0.0, 0.6, 0.68, 0.72),
                       *(_block(x, x, y, y, 0.0, 0.64) for x in (0.0, 1.0) for y in (0.0, 0.6))])
    cup = _block(0.40, 0.48, 0.20, 0.28, 0.76, 0.92)
    parts = [(0, table), (1, cup)]
    if bleed:
        parts.append((0, _block(0.44, 0.44, 0.24, 0.24, 0.76, 0.84)))
    return _scene(*parts)


def test_a_support_top_ignores_the_labels_bled_from_what_rests_on_it():
    points, inst = _table_with_cup(bleed=True)
    plain = instance_boxes(points, inst, V, BoxConfig(trim_top=False))
    boxes = instance_boxes(points, inst, V)
    assert plain[0][1][2] == pytest.approx(0.84)  # the bleed lifts the plain extent
    assert boxes[0][1][2] == pytest.approx(0.72)  # the table's own surface
    assert np.allclose(boxes[1], plain[1])  # nothing rests on the cup
    rel = GeometricRelations()
    table, cup = _instance(0, "table", boxes), _instance(1, "cup", boxes)
    assert rel.score("on_top_of", cup, (table,)) > 0
    assert rel.score("above", cup, (table,)) > 0
    old_table, old_cup = _instance(0, "table", plain), _instance(1, "cup", plain)
    assert rel.score("on_top_of", old_cup, (old_table,)) < 0  # what the plain extent said


def test_without_bleed_the_box_is_the_voxel_extent():
    points, inst = _table_with_cup(bleed=False)
    plain = instance_boxes(points, inst, V, BoxConfig(trim_top=False))
    boxes = instance_boxes(points, inst, V)
    for k in (0, 1):
        assert np.allclose(boxes[k], plain[k])
    lo, hi = boxes[0]
    assert lo == pytest.approx((0.0, 0.0, 0.0)) and hi == pytest.approx((1.0, 0.6, 0.72))


def test_an_objects_own_top_is_kept_where_it_stands_beside_or_under_another():
    # a chair whose seat (0.44 m) is pushed under a table top (0.68-0.72 m) and whose back
    # (up to 0.88 m) stands beside the table's edge
    table = _block(0.0, 1.0, 0.0, 0.6, 0.68, 0.72)
    chair = np.vstack([_block(0.2, 0.6, 0.40, 0.80, 0.40, 0.44),
                       _block(0.2, 0.6, 0.84, 0.84, 0.44, 0.88)])
    points, inst = _scene((0, table), (1, chair))
    boxes = instance_boxes(points, inst, V)
    assert boxes[1][1][2] == pytest.approx(0.88)
    assert boxes[0][1][2] == pytest.approx(0.72)


def test_an_object_covered_everywhere_keeps_its_extent():
    # a bowl on a shelf board with the next board just above it: every column is covered
    shelf = np.vstack([_block(0.0, 0.8, 0.0, 0.3, 0.40, 0.40),
                       _block(0.0, 0.8, 0.0, 0.3, 0.56, 0.56)])
    bowl = _block(0.3, 0.4, 0.1, 0.2, 0.44, 0.52)
    points, inst = _scene((0, shelf), (1, bowl))
    boxes = instance_boxes(points, inst, V)
    assert boxes[1][1][2] == pytest.approx(0.52)
    # the shelf's top board shows where the bowl is not
    assert boxes[0][1][2] == pytest.approx(0.56)


def test_voxels_without_an_instance_are_ignored_and_inputs_checked():
    points, inst = _table_with_cup(bleed=False)
    inst = inst.copy()
    inst[:5] = -1
    assert set(instance_boxes(points, inst, V)) == {0, 1}
    assert instance_boxes(points[:0], inst[:0], V) == {}
    with pytest.raises(InputError, match="instance ids"):
        instance_boxes(points, inst[:-1], V)
    with pytest.raises(InputError, match="voxel size"):
        instance_boxes(points, inst, 0.0)
    with pytest.raises(InputError, match="BoxConfig"):
        BoxConfig(contact_cells=-1)


def test_a_floor_standing_neighbour_never_lowers_a_top():
    # a floor lamp (base 0-0.08 m, pole up to 1.60 m) one cell beside a 2 m wardrobe: the
    # wardrobe touches the pole's top column but stands no higher, so the lamp keeps its height
    wardrobe = _block(0.0, 0.6, 0.0, 0.6, 0.0, 2.0)
    lamp = np.vstack([_block(0.68, 0.84, 0.0, 0.16, 0.0, 0.08),
                      _block(0.68, 0.68, 0.08, 0.08, 0.12, 1.60)])
    points, inst = _scene((0, wardrobe), (1, lamp))
    boxes = instance_boxes(points, inst, V)
    assert boxes[1][1][2] == pytest.approx(1.60)
    assert boxes[0][1][2] == pytest.approx(2.0)


def _prepared_from_voxels(tmp_path, points, inst, labels, cfg):
    from clr3d_core.prepare import LabelledMesh, PreparedScene
    from clr3d_core.reason.sceneview import Room

    boxes = instance_boxes(points, inst, V, cfg)
    names = ("table", "cup")
    instances = tuple(Instance(k, labels[k], 0, *boxes[k], points[inst == k]) for k in (0, 1))
    empty = np.zeros((0, 3))
    mesh = LabelledMesh(empty, np.zeros((0, 3), np.int64), np.zeros((0, 3), np.uint8),
                        *(np.zeros(0, np.int64) for _ in range(3)), names)
    return PreparedScene(tmp_path, "semantic", "default", points, V,
                         np.array([names.index(labels[k]) for k in inst], np.int64), names,
                         inst, instances, (Room(0, "room"),), mesh)


def test_asking_what_is_on_the_table_finds_the_cup_despite_the_bleed(tmp_path):
    from clr3d_core.prepare import PreparedView
    from clr3d_core.prepare.ask import ask_view
    from features_text_model import HashTextEncoder

    points, inst = _table_with_cup(bleed=True)
    labels = {0: "table", 1: "cup"}
    answers = {}
    for name, cfg in (("plain", BoxConfig(trim_top=False)), ("default", BoxConfig())):
        p = _prepared_from_voxels(tmp_path, points, inst, labels, cfg)
        view = PreparedView(p, embed=HashTextEncoder().encode)
        # presupposition off: the relation itself must hold ("the object on top" otherwise
        # falls back to the best-scoring candidate, the cup, whatever the boxes say)
        answers[name] = tuple(ask_view(view, q, presume=False).answer for q in (
            "What is on top of the table?", "How many objects are on top of the table?"))
    assert answers["default"] == ("cup", "1")
    assert answers["plain"] == ("unknown", "0")  # what the voxel extent answered


def test_a_surface_is_where_most_of_the_columns_end():
    # a 1.0 x 0.6 m table top (0.68-0.72 m) with two books standing on it read as "table"
    # (no instance of their own, so no column is covered): 9 of its 416 columns rise to 1.0 m
    table = np.vstack([_block(0.0, 1.0, 0.0, 0.6, 0.68, 0.72),
                       _block(0.4, 0.48, 0.2, 0.28, 0.76, 1.0)])
    cup = _block(1.4, 1.48, 0.2, 0.28, 0.0, 0.2)  # another instance, not asked for
    pts, ids = _scene((0, table), (1, cup))
    box = instance_boxes(pts, ids, V)
    assert box[0][1][2] == pytest.approx(1.0)  # the covered-column rule cannot see the books
    assert surface_heights(pts, ids, V, [0]) == {0: pytest.approx(0.72)}
    assert surface_heights(pts, ids, V, [0], BoxConfig(surface_quantile=1.0))[0] == \
        pytest.approx(1.0)
    # a cup standing on the surface is on top of the table, not on top of its box
    rel = GeometricRelations()
    cup_on = Instance(5, "cup", 0, (0.7, 0.3, 0.74), (0.78, 0.38, 0.86))
    lo, hi = box[0]
    assert rel.score("on_top_of", cup_on, (Instance(0, "table", 0, lo, hi, surface=0.72),)) > 0
    assert rel.score("on_top_of", cup_on, (Instance(0, "table", 0, lo, hi),)) < 0
    with pytest.raises(InputError, match="surface_quantile"):
        BoxConfig(surface_quantile=0.0)


def test_the_categories_with_a_top_surface_come_from_the_catalog():
    from clr3d_core.datagen.catalog import CATEGORIES, build_object, top_surface_categories

    tops = top_surface_categories()
    assert {"table", "counter", "desk", "dresser", "nightstand", "coffee table"} <= tops
    assert not tops & {"chair", "sofa", "bed", "lamp", "cup", "toilet"}
    for label in tops:  # every model of the category has one, whatever the seed
        for seed in (1, 2, 3):
            model = build_object(label, np.random.default_rng(seed), CATEGORIES[label].placement)
            assert any(s.kind == "top" for s in model.surfaces), (label, seed)


def test_flat_categories_are_those_one_level_tall():
    from clr3d_core.prepare.build import flat_categories
    from clr3d_core.segment.prior import SizePrior

    prior = SizePrior({"rug": 2.6, "chair": 0.27, "cup": 0.014}, {"rug": 4.0, "chair": 0.4,
                                                                   "cup": 0.02},
                      tallest={"rug": 0.04, "chair": 0.96, "cup": 0.16})
    assert flat_categories(prior, V) == {"rug"}
    assert flat_categories(SizePrior.typical(), V) == frozenset()


def _bled_rug():
    """A 2 x 2 m rug two levels thick whose label bleeds 0.28 m up a row of columns at y = 1.2
    (the foot end of a bed standing on it from y = 1.24)."""
    return np.vstack([_block(0.0, 2.0, 0.0, 2.0, 0.0, 0.04),
                      _block(0.4, 1.6, 1.2, 1.2, 0.08, 0.28)])


def test_a_rug_under_a_bed_keeps_its_surface_for_the_contact_relations():
    bed = _block(0.4, 1.6, 1.24, 2.4, 0.0, 0.60)
    points, inst = _scene((0, _bled_rug()), (1, bed))
    boxes = instance_boxes(points, inst, V, BoxConfig(trim_top=False))
    surface = surface_heights(points, inst, V, [0])
    assert boxes[0][1][2] == pytest.approx(0.28)  # the bleed lifts the rug's box
    assert surface[0] == pytest.approx(0.04)
    bed_i = _instance(1, "bed", boxes)
    plain = _instance(0, "rug", boxes)
    rug_i = Instance(0, "rug", 0, *boxes[0], surface=surface[0])
    rel = GeometricRelations()
    assert rel.score("on_top_of", bed_i, (plain,)) < 0
    assert rel.score("on_top_of", bed_i, (rug_i,)) > 0


def test_a_rugs_box_ends_at_its_surface():
    from clr3d_core.prepare.build import flat_boxes
    from clr3d_core.reason.relations import box_size

    stand = _block(2.2, 2.84, 0.0, 0.52, 0.0, 0.6)
    points, inst = _scene((0, _bled_rug()), (1, stand))
    boxes = instance_boxes(points, inst, V)
    surface = surface_heights(points, inst, V, [0])
    flat = flat_boxes(boxes, surface, [0])
    assert set(flat) == {0}
    assert flat[0][1][2] == pytest.approx(0.04)
    assert flat[0][0] == boxes[0][0] and flat[0][1][:2] == boxes[0][1][:2]
    # the bleed made the rug "larger" than the dresser-sized box beside it
    rug_i, stand_i = _instance(0, "rug", boxes), _instance(1, "dresser", boxes)
    assert box_size(rug_i) > box_size(stand_i)
    assert box_size(Instance(0, "rug", 0, *flat[0])) < box_size(stand_i)


def test_thin_categories_are_those_at_most_two_cells_deep():
    from clr3d_core.prepare.build import thin_categories
    from clr3d_core.segment.prior import SizePrior

    prior = SizePrior({"picture": 0.04, "tv": 0.13, "trash can": 0.1},
                      {"picture": 0.08, "tv": 0.2, "trash can": 0.14},
                      side={"picture": 0.68, "tv": 1.04, "trash can": 0.36})
    assert thin_categories(prior, V) == {"picture"}  # 0.06 m deep; a tv 0.125, a can 0.28
    assert thin_categories(SizePrior.typical(), V) == frozenset()  # no long sides: none


def test_a_pictures_box_is_one_cell_deep_and_no_longer_larger_than_a_trash_can():
    from clr3d_core.prepare.build import thin_boxes
    from clr3d_core.reason.relations import box_size

    # a 0.7 x 0.7 m picture on the wall x = 0 whose surface is three voxels thick, and a trash
    # can 0.3 x 0.3 x 0.44 m below it
    picture = _block(0.0, 0.08, 1.0, 1.72, 1.0, 1.72)
    can = _block(0.2, 0.48, 1.2, 1.48, 0.0, 0.44)
    points, inst = _scene((0, picture), (1, can))
    boxes = instance_boxes(points, inst, V)
    thin = thin_boxes(boxes, [0], V)
    assert set(thin) == {0}
    lo, hi = np.asarray(thin[0][0]), np.asarray(thin[0][1])
    assert hi[0] - lo[0] == pytest.approx(V) and (lo[0] + hi[0]) / 2 == pytest.approx(0.04)
    np.testing.assert_allclose([lo[1:], hi[1:]], [boxes[0][0][1:], boxes[0][1][1:]])
    pic, can_i = _instance(0, "picture", boxes), _instance(1, "trash can", boxes)
    assert box_size(pic) > box_size(can_i)  # three voxels deep: "larger" than the can
    assert box_size(Instance(0, "picture", 0, *thin[0])) < box_size(can_i)
    # a box already one cell deep, or thinner, keeps its depth
    np.testing.assert_allclose(thin_boxes(thin, [0], V)[0], thin[0])
    # a book lying flat on a shelf is thinnest in height: its box stays where it rests
    flat = {2: ((0.0, 0.0, 0.5), (0.2, 0.16, 0.58))}
    assert thin_boxes(flat, [2], V) == {}
