"""Objects standing on a support but read under its label become instances of their own
(``clr3d_core.prepare.resting`` and its use in ``prepare.build``)."""

import numpy as np
import pytest

from clr3d_core.errors import InputError
from clr3d_core.prepare.boxes import surface_heights
from clr3d_core.prepare.build import _split_resting
from clr3d_core.prepare.resting import RestingConfig, resting_label, resting_pieces
from clr3d_core.segment.prior import SizePrior
from clr3d_core.segment.structures import VoxelLabels

V = 0.04  # voxel size, metres; centres at integer multiples of V
NAMES = ("table", "cup", "book", "chair", "wall")


def _block(x0, x1, y0, y1, z0, z1):
    """(n, 3) voxel centres filling the lattice cells with centres in the given ranges."""
    axes = [np.arange(round(a / V), round(b / V) + 1) * V for a, b in
            ((x0, x1), (y0, y1), (z0, z1))]
    return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)


def _scene(*parts):
    """Points and instance ids from ``(instance id, points)`` pairs (-1: no instance)."""
    pts = np.vstack([p for _, p in parts])
    ids = np.concatenate([np.full(len(p), k, np.int64) for k, p in parts])
    return pts, ids


TABLE = np.vstack([_block(0.0, 1.2, 0.0, 0.8, 0.68, 0.72),
                   *(_block(x, x, y, y, 0.0, 0.64) for x in (0.0, 1.2) for y in (0.0, 0.8))])
CUP = _block(0.40, 0.48, 0.20, 0.28, 0.76, 0.84)  # 3 x 3 columns, 3 levels: 27 voxels


def _pieces(*parts, cfg=None, loose=None):
    points, inst = _scene(*parts)
    surface = surface_heights(points, inst, V, [0])
    mask = None if loose is None else loose(inst)
    return points, inst, resting_pieces(points, inst, V, surface, cfg, mask)


def _no_instance(inst):
    """The loose mask of every voxel no instance holds."""
    return inst < 0


def test_a_cup_read_under_the_tables_label_is_a_piece_of_its_own():
    points, inst, pieces = _pieces((0, TABLE), (0, CUP))
    assert len(pieces) == 1
    sid, nodes = pieces[0]
    assert sid == 0
    assert len(nodes) == len(CUP)
    assert np.allclose(np.sort(points[nodes], axis=0), np.sort(CUP, axis=0))


def test_the_surface_itself_and_a_one_voxel_rise_are_not_pieces():
    ridge = _block(0.40, 0.48, 0.20, 0.28, 0.76, 0.76)  # one level above the top: within 1.5
    _, _, pieces = _pieces((0, TABLE), (0, ridge))
    assert pieces == []


def test_a_piece_beside_another_instance_is_that_instances_bleed():
    lamp = _block(0.52, 0.60, 0.20, 0.28, 0.76, 1.00)  # one voxel from the cup-sized piece
    _, _, pieces = _pieces((0, TABLE), (0, CUP), (1, lamp))
    assert pieces == []
    _, _, pieces = _pieces((0, TABLE), (0, CUP), (1, lamp),
                           cfg=RestingConfig(clearance_voxels=0))
    assert len(pieces) == 1  # with no clearance asked, the piece stands


def test_a_far_instance_does_not_block_a_piece():
    book = _block(0.90, 1.02, 0.50, 0.60, 0.76, 0.80)
    points, inst, pieces = _pieces((0, TABLE), (0, CUP), (2, book))
    assert [len(n) for _, n in pieces] == [len(CUP)]


def test_small_pieces_and_strips_are_dropped():
    speck = _block(0.40, 0.44, 0.20, 0.20, 0.80, 0.80)  # 2 voxels
    _, _, pieces = _pieces((0, TABLE), (0, speck))
    assert pieces == []
    strip = _block(0.04, 1.16, 0.76, 0.76, 0.76, 0.80)  # a cornice 29 x 1 cells
    _, _, pieces = _pieces((0, TABLE), (0, strip))
    assert pieces == []
    _, _, pieces = _pieces((0, TABLE), (0, strip), cfg=RestingConfig(max_elongation=40))
    assert len(pieces) == 1


def test_two_objects_on_one_table_are_two_pieces():
    vase = _block(0.80, 0.88, 0.50, 0.58, 0.76, 0.96)
    _, _, pieces = _pieces((0, TABLE), (0, CUP), (0, vase))
    assert sorted(len(n) for _, n in pieces) == sorted([len(CUP), len(vase)])


def test_loose_voxels_over_the_support_are_a_piece():
    points, inst, pieces = _pieces((0, TABLE), (-1, CUP), loose=_no_instance)
    assert len(pieces) == 1
    sid, nodes = pieces[0]
    assert sid == 0
    assert np.allclose(np.sort(points[nodes], axis=0), np.sort(CUP, axis=0))
    _, _, pieces = _pieces((0, TABLE), (-1, CUP))  # no loose mask: only the table's voxels
    assert pieces == []
    _, _, pieces = _pieces((0, TABLE), (-1, CUP), loose=lambda inst: np.zeros(len(inst), bool))
    assert pieces == []


def test_loose_voxels_join_the_supports_own_rise():
    top, bottom = CUP[CUP[:, 2] > 0.78], CUP[CUP[:, 2] <= 0.78]  # a cup read half as table
    _, _, pieces = _pieces((0, TABLE), (0, bottom), (-1, top), loose=_no_instance)
    assert [len(n) for _, n in pieces] == [len(CUP)]


def test_a_piece_takes_no_loose_voxels_high_above_it_in_its_columns():
    high = CUP + np.array([0.0, 0.0, 0.8])  # loose voxels of a wall 0.8 m over the cup
    points, _, pieces = _pieces((0, TABLE), (0, CUP), (-1, high), loose=_no_instance)
    assert len(pieces) == 1  # the high voxels do not stand on the table: no piece either
    assert np.allclose(np.sort(points[pieces[0][1]], axis=0), np.sort(CUP, axis=0))


def test_loose_voxels_beside_the_support_are_not_a_piece():
    beside = CUP + np.array([1.6, 0.0, 0.0])  # as high as the cup, off the table's columns
    _, _, pieces = _pieces((0, TABLE), (-1, beside), loose=_no_instance)
    assert pieces == []


def test_resting_label_is_the_likeliest_candidate():
    probs = np.array([[0.5, 0.2, 0.3, 0.0, 0.0],
                      [0.5, 0.4, 0.1, 0.0, 0.0]])
    assert resting_label(probs, NAMES, ("cup", "book")) == 1  # mean 0.30 against 0.20
    assert resting_label(probs, NAMES, ("book",)) == 2
    assert resting_label(probs, NAMES, ("lamp",)) == -1


def test_resting_label_fits_the_pieces_height():
    probs = np.array([[0.1, 0.6, 0.3, 0.0, 0.0]])
    prior = SizePrior({"cup": 0.014, "book": 0.019}, {"cup": 0.02, "book": 0.03},
                      tallest={"cup": 0.16, "book": 0.36})
    assert resting_label(probs, NAMES, ("cup", "book"), 0.12, prior) == 1
    assert resting_label(probs, NAMES, ("cup", "book"), 0.28, prior) == 2  # no cup is that tall
    assert resting_label(probs, NAMES, ("cup", "book"), 0.60, prior) == 1  # nothing fits: all
    assert resting_label(probs, NAMES, ("cup", "book"), 0.28, SizePrior.typical()) == 1


def test_split_resting_makes_a_new_instance_and_relabels_its_voxels():
    points, inst = _scene((0, TABLE), (0, CUP), (1, _block(2.0, 2.4, 2.0, 2.4, 0.0, 0.8)))
    labels = np.where(inst == 0, 0, 3).astype(np.int64)
    vox = VoxelLabels(points, V, labels, NAMES)
    probs = np.zeros((len(points), len(NAMES)), np.float32)
    probs[:, 0] = 0.6
    probs[:, 1] = 0.3  # "cup" beats "book" among the categories that stand on furniture
    probs[:, 2] = 0.1
    members = {0: ("table", 0, np.flatnonzero(inst == 0)), 1: ("chair", 0,
                                                               np.flatnonzero(inst == 1))}
    node_instance = inst.copy()
    out = _split_resting(vox, probs, node_instance, members, [0], SizePrior.typical())
    assert sorted(members) == [0, 1, 2]
    label, room, nodes = members[2]
    assert (label, room, len(nodes)) == ("cup", 0, len(CUP))
    assert len(members[0][2]) == len(TABLE)
    assert np.array_equal(np.sort(np.flatnonzero(node_instance == 2)), np.sort(nodes))
    assert (out.labels[nodes] == 1).all()
    assert (out.labels[members[0][2]] == 0).all()
    assert (vox.labels[nodes] == 0).all()  # the input is not changed


def test_split_resting_finds_an_object_of_no_instance_labelled_as_a_small_category():
    points, inst = _scene((0, TABLE), (-1, CUP))
    labels = np.where(inst == 0, 0, 2).astype(np.int64)  # the cup's voxels read "book"
    vox = VoxelLabels(points, V, labels, NAMES)
    probs = np.zeros((len(points), len(NAMES)), np.float32)
    probs[:, 0], probs[:, 1], probs[:, 2] = 0.2, 0.5, 0.3
    members = {0: ("table", 0, np.flatnonzero(inst == 0))}
    node_instance = inst.copy()
    out = _split_resting(vox, probs, node_instance, members, [0], SizePrior.typical())
    assert sorted(members) == [0, 1]
    assert (members[1][0], len(members[1][2])) == ("cup", len(CUP))
    assert (out.labels[members[1][2]] == 1).all()
    assert len(members[0][2]) == len(TABLE)
    # voxels of no instance under a label that stands on no furniture stay where they are
    vox = VoxelLabels(points, V, np.where(inst == 0, 0, 3).astype(np.int64), NAMES)
    members = {0: ("table", 0, np.flatnonzero(inst == 0))}
    node_instance = inst.copy()
    _split_resting(vox, probs, node_instance, members, [0], SizePrior.typical())
    assert sorted(members) == [0]
    assert (node_instance[inst < 0] == -1).all()
    members = {0: ("table", 0, np.flatnonzero(inst == 0))}  # and nothing loose when asked
    vox = VoxelLabels(points, V, labels, NAMES)
    _split_resting(vox, probs, inst.copy(), members, [0], SizePrior.typical(),
                   RestingConfig(loose=False))
    assert sorted(members) == [0]


def test_config_checks():
    with pytest.raises(InputError):
        RestingConfig(min_voxels=0)
    with pytest.raises(InputError):
        RestingConfig(rise_voxels=-1)
    with pytest.raises(InputError):
        RestingConfig(max_elongation=0.5)
    with pytest.raises(InputError):
        resting_pieces(np.zeros((3, 3)), np.zeros(2, np.int64), V, {})


def test_the_prepared_cache_key_holds_the_rule(tmp_path):
    from clr3d_core.prepare.store import current_key

    key = current_key(tmp_path, "lseg", "default")
    assert key["resting"]["min_voxels"] == RestingConfig().min_voxels
    assert key["resting"]["loose"] is RestingConfig().loose
