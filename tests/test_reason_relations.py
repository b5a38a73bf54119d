"""The geometric relation definitions on z-up boxes, and the back-end registry."""

import pytest

from clr3d_core.errors import InputError
from clr3d_core.reason.relations import (COMPARATIVES, RELATIONS, GeometricConfig,
                                         GeometricRelations, box_distance, box_size,
                                         get_relation_backend, lateral_offset,
                                         register_relation_backend, relation_backends)
from clr3d_core.reason.sceneview import Instance


def box(i, lo, hi, label="thing"):
    return Instance(i, label, 0, tuple(map(float, lo)), tuple(map(float, hi)))


TABLE = box(1, (0, 0, 0), (1.2, 0.8, 0.75), "table")
CUP = box(2, (0.5, 0.3, 0.75), (0.6, 0.4, 0.87), "cup")
SHELF = box(3, (3, 0, 0), (3.8, 0.4, 1.8), "bookshelf")
BOOK = box(4, (3.1, 0.05, 0.9), (3.3, 0.35, 1.15), "book")
LAMP_HIGH = box(5, (0.3, 0.2, 2.0), (0.7, 0.6, 2.4), "lamp")
FAR_CHAIR = box(6, (5.0, 0, 0), (5.5, 0.5, 0.9), "chair")
G = GeometricRelations()


def holds(rel, x, *anchors):
    return G.score(rel, x, anchors) > 0


def test_the_eleven_relations_are_named():
    assert set(RELATIONS) == {"inside", "above", "below", "on_top_of", "close", "far", "large",
                              "small", "between", "left", "right"}
    assert set(COMPARATIVES) == {"close", "far", "large", "small", "left", "right"}


def test_on_top_of_needs_contact_and_footprint():
    assert holds("on_top_of", CUP, TABLE)
    assert not holds("on_top_of", TABLE, CUP)
    assert not holds("on_top_of", LAMP_HIGH, TABLE)  # above, but 1.25 m higher
    off_edge = box(7, (1.25, 0.3, 0.75), (1.35, 0.4, 0.87))
    assert not holds("on_top_of", off_edge, TABLE)
    # the score is the margin in metres: perfect contact, centre 0.35 m inside the border
    assert G.score("on_top_of", CUP, (TABLE,)) == pytest.approx(0.05)


def test_inside_allows_a_small_overhang_only():
    assert holds("inside", BOOK, SHELF)
    assert not holds("inside", SHELF, BOOK)
    assert not holds("inside", CUP, TABLE)  # on it, not in it
    sticking_out = box(8, (3.1, 0.05, 1.7), (3.3, 0.35, 1.95))
    assert not holds("inside", sticking_out, SHELF)
    assert G.score("inside", BOOK, (SHELF,)) == pytest.approx(0.05 + 0.03)


def test_above_and_below_are_converse():
    assert holds("above", LAMP_HIGH, TABLE) and holds("below", TABLE, LAMP_HIGH)
    assert holds("above", CUP, TABLE)  # resting on counts as above
    assert not holds("above", TABLE, LAMP_HIGH)
    assert not holds("above", FAR_CHAIR, TABLE)  # no footprint overlap


def test_close_and_far_thresholds_in_metres():
    assert box_distance(CUP, TABLE) == 0.0
    assert holds("close", CUP, TABLE)
    assert box_distance(FAR_CHAIR, TABLE) == pytest.approx(3.8)
    assert holds("far", FAR_CHAIR, TABLE) and not holds("close", FAR_CHAIR, TABLE)
    mid = box(9, (2.2, 0, 0), (2.6, 0.4, 0.5))  # 1.0-3.0 m away: neither close nor far
    assert not holds("close", mid, TABLE) and not holds("far", mid, TABLE)


def test_large_and_small_by_cube_root_of_volume():
    big = box(10, (0, 0, 0), (2, 2, 0.5))  # volume 2 -> size 1.26
    assert box_size(big) == pytest.approx(2 ** (1 / 3))
    assert holds("large", big) and not holds("small", big)
    assert holds("small", CUP) and not holds("large", CUP)
    chair = box(11, (0, 0, 0), (0.5, 0.5, 0.9))  # size 0.61: neither large nor small
    assert not holds("large", chair) and not holds("small", chair)
    assert holds("large", TABLE)  # 1.2 x 0.8 x 0.75: size 0.90


def test_between_on_the_segment_seen_from_above():
    a, b = box(11, (0, 0, 0), (1, 1, 1)), box(12, (4, 0, 0), (5, 1, 1))
    mid = box(13, (2.2, 0.3, 0), (2.6, 0.7, 2.0))
    beside = box(14, (2.2, 2.0, 0), (2.6, 2.4, 0.5))
    beyond = box(15, (6, 0.3, 0), (6.4, 0.7, 0.5))
    assert holds("between", mid, a, b) and holds("between", mid, b, a)
    assert not holds("between", beside, a, b) and not holds("between", beyond, a, b)


def test_left_and_right_from_a_viewpoint():
    viewer, target = box(20, (0, 0, 0), (1, 1, 1)), box(21, (0, 5, 0), (1, 6, 1))  # looking +y
    west, east = box(22, (-2, 2, 0), (-1.5, 2.5, 1)), box(23, (2, 2, 0), (2.5, 2.5, 1))
    behind = box(24, (-2, -3, 0), (-1.5, -2.5, 1))
    assert holds("left", west, target, viewer) and holds("right", east, target, viewer)
    assert not holds("left", east, target, viewer) and not holds("right", west, target, viewer)
    assert not holds("left", behind, target, viewer)  # not in front of the viewer
    left, forward = lateral_offset(west, target, viewer)
    assert left == pytest.approx(2.25) and forward == pytest.approx(1.75)
    # viewed from the other side, sides swap
    assert holds("right", west, viewer, target)
    assert G.measure("left", west, (target, viewer)) > G.measure("left", east, (target, viewer))


def test_comparative_measures_order_correctly():
    assert G.measure("close", CUP, (TABLE,)) > G.measure("close", FAR_CHAIR, (TABLE,))
    assert G.measure("far", FAR_CHAIR, (TABLE,)) > G.measure("far", CUP, (TABLE,))
    assert G.measure("large", TABLE, ()) > G.measure("large", CUP, ())
    assert G.measure("small", CUP, ()) > G.measure("small", TABLE, ())
    with pytest.raises(InputError, match="no comparative"):
        G.measure("inside", BOOK, (SHELF,))


def test_thresholds_come_from_the_config():
    loose = GeometricRelations(GeometricConfig(close_m=5.0))
    assert loose.score("close", FAR_CHAIR, (TABLE,)) > 0


def test_wrong_anchor_count_and_unknown_relation():
    with pytest.raises(InputError, match="anchor"):
        G.score("close", CUP, ())
    with pytest.raises(InputError, match="unknown relation"):
        G.score("touching", CUP, (TABLE,))


def test_backend_registry_is_open():
    class Always:
        name, metric = "always", False

        def score(self, relation, x, anchors):
            return 1.0

        def measure(self, relation, x, anchors):
            return float(x.id)

    register_relation_backend("test-always", Always, "every relation holds (test)")
    assert "test-always" in relation_backends() and "geometric" in relation_backends()
    assert isinstance(get_relation_backend("test-always"), Always)
    assert isinstance(get_relation_backend("geometric"), GeometricRelations)
    with pytest.raises(InputError, match="registered: .*geometric"):
        get_relation_backend("nope")
