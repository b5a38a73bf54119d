"""The default method's gap split (issue 5): small objects packed a voxel apart, which
link_gap joins into one fragment, are cut along their empty gaps, and their pieces are whole
instances that the partial-fragment merge does not join again; a sliver keeps k-means."""

import numpy as np

from clr3d_core.segment import SegmentConfig, SizePrior, segment_instances
from clr3d_core.segment.instances import gap_pieces, linked_clusters
from segment_scenes import VS, box_shell, voxels_from

NAMES = ("bowl", "table")
BOWLS = SizePrior({"bowl": 0.04}, {"bowl": 0.045}, smallest={"bowl": 0.01},
                  longest={"bowl": 0.24}, counts={"bowl": 20})


def _bowl(i, j, cells):
    """A solid bowl of ``cells`` x ``cells`` lattice cells, 3 voxels tall, its corner at
    lattice index (i, j) on a table top at z = 0.76."""
    lo = (i * VS, j * VS, 0.76)
    hi = ((i + cells - 1) * VS, (j + cells - 1) * VS, 0.76 + 2 * VS)
    return box_shell(lo, hi, solid=True)


def _packed():
    """Four bowls in a 2 x 2 block, one empty voxel between neighbours: two of 5 x 5 cells and
    two of 3 x 3 side by side (each smaller than the partial-fragment size, 0.6 of the median,
    and the two together no larger than one bowl)."""
    return [(_bowl(0, 0, 5), "bowl"), (_bowl(6, 0, 5), "bowl"), (_bowl(0, 6, 3), "bowl"),
            (_bowl(4, 6, 3), "bowl")]


def _bowls(parts, cfg):
    inst, _ = segment_instances(voxels_from(parts, NAMES), cfg, BOWLS)
    return [i for i in inst if i.label == "bowl"]


def test_packed_bowls_a_voxel_apart_are_one_fragment_but_four_bowls():
    vox = voxels_from(_packed(), NAMES)
    assert len(np.unique(linked_clusters(vox.ijk(), 1))) == 1  # link_gap joins them
    found = _bowls(_packed(), SegmentConfig())
    assert len(found) == 4
    sizes = sorted(i.n_voxels for i in found)
    assert sizes == sorted(len(p) for p, _ in _packed())
    # without the rule the joint footprint reads fewer bowls
    assert len(_bowls(_packed(), SegmentConfig(gap_split=False))) < 4


def test_gap_pieces_are_not_merged_back_as_partial_fragments():
    from clr3d_core.segment import instances

    vox = voxels_from(_packed(), NAMES)
    members = np.flatnonzero(vox.labels == 0)
    pieces = gap_pieces(vox, members, "bowl", BOWLS, SegmentConfig())
    assert pieces is not None and len(pieces) == 4
    # the small bowls are partial by size, and each would fit one bowl with its neighbour
    small = [p for p in pieces if len(p) < 40]
    assert len(small) == 2
    merged_plain = instances.merge_fragments(vox, pieces, "bowl", BOWLS, SegmentConfig())
    assert len(merged_plain) < 4
    whole = np.zeros(vox.n, bool)
    whole[members] = True
    kept = instances.merge_fragments(vox, pieces, "bowl", BOWLS, SegmentConfig(), whole)
    assert len(kept) == 4


def test_a_sliver_is_no_instance_so_the_gap_split_stands_aside():
    parts = _packed()[:2] + [(_bowl(12, 0, 1), "bowl")]  # a one-cell speck beside them
    vox = voxels_from(parts, NAMES)
    members = np.flatnonzero(vox.labels == 0)
    assert gap_pieces(vox, members, "bowl", BOWLS, SegmentConfig()) is None
    # and with link_gap 0 there is nothing to undo
    assert gap_pieces(vox, members, "bowl", BOWLS, SegmentConfig(link_gap=0)) is None
    # a fragment that fits one bowl is never cut, gap or not (one object seen in two pieces)
    one = [(_bowl(0, 0, 3), "bowl"), (_bowl(4, 0, 3), "bowl")]
    assert len(_bowls(one, SegmentConfig(label_spread=0.0))) == 1
