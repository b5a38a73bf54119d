"""Rule 1b of the default instance method: rows of objects cut at the colour seams between them."""

from dataclasses import replace

import numpy as np
import pytest

from clr3d_core.errors import InputError
from clr3d_core.segment import SegmentConfig, SizePrior, VoxelLabels, segment_instances
from clr3d_core.segment.seams import seam_scores, split_seams
from segment_scenes import VS, box_shell, voxels_from

NAMES = ("counter", "bed", "picture", "tv", "floor")
PRIOR = SizePrior(median={"counter": 1.0, "bed": 3.3, "picture": 0.04, "tv": 0.13},
                  largest={"counter": 2.0, "bed": 4.4, "picture": 0.08, "tv": 0.2},
                  smallest={"counter": 0.55, "bed": 2.0, "picture": 0.02, "tv": 0.06},
                  longest={"counter": 2.4, "bed": 2.3, "picture": 1.0, "tv": 1.4},
                  side={"counter": 1.5, "bed": 2.1, "picture": 0.6, "tv": 1.0}, voxel=VS)
BEIGE, WHITE, GREY = (0.6, 0.5, 0.4), (0.92, 0.92, 0.9), (0.3, 0.3, 0.32)


def _coloured(parts, names=NAMES, seed=0):
    """VoxelLabels of [(points, label, rgb)], each node's colour its part's plus noise of 0.02."""
    vox = voxels_from([(p, n) for p, n, _ in parts], names)
    ijk = {tuple(k): c for p, _, c in reversed(parts) for k in np.rint(p / VS).astype(int)}
    rgb = np.array([ijk[tuple(k)] for k in np.rint(vox.points / VS).astype(int)])
    noise = np.random.default_rng(seed).normal(0.0, 0.02, rgb.shape)
    return replace(vox, colours=np.clip(rgb + noise, 0.0, 1.0).astype(np.float32))


def _run(lengths, colours, depth=0.6, label="counter"):
    """Boxes ``lengths`` metres long end to end along x, ``depth`` deep, 0.9 m tall."""
    parts, x = [], 0.0
    for length, rgb in zip(lengths, colours):
        parts.append((box_shell((x, 0, 0), (x + length, depth, 0.9)), label, rgb))
        x += length
    return _coloured(parts)


def _counts(vox, cfg=SegmentConfig()):
    inst, _ = segment_instances(vox, cfg, PRIOR)
    return sorted(round(float(i.box_max[0] - i.box_min[0]), 2) for i in inst)


def test_two_counters_end_to_end_are_cut_at_their_colour_seam():
    vox = _run((1.2, 1.2), (BEIGE, WHITE))
    assert _counts(replace(vox, colours=None)) == [2.4]  # one long counter by size alone
    assert _counts(vox, SegmentConfig(seam_score=0)) == [2.4]
    lengths = _counts(vox)
    assert len(lengths) == 2 and lengths == pytest.approx([1.16, 1.2], abs=VS + 1e-9)


def test_three_counters_in_a_run_give_three():
    vox = _run((1.0, 1.1, 0.9), (BEIGE, WHITE, GREY))
    assert len(_counts(vox)) == 3


def test_a_row_of_one_colour_stays_whole():
    assert _counts(_run((2.4,), (BEIGE,))) == [2.4]


def test_no_cut_leaves_a_side_shorter_than_the_row_is_wide():
    # a grey end panel 0.3 m long on a 0.6 m deep counter is not a counter of its own
    assert len(_counts(_run((2.1, 0.3), (BEIGE, GREY)))) == 1
    # nor a side below seam_part of the smallest counter, however long
    assert len(_counts(_run((1.2, 1.2), (BEIGE, WHITE)), SegmentConfig(seam_part=1.5))) == 1


def test_a_footprint_that_is_no_row_is_never_cut():
    # a bed whose duvet and sheet differ: 2.0 x 1.6 m is not twice as long as wide
    bed = _run((1.3, 0.7), (WHITE, GREY), depth=1.6, label="bed")
    inst, _ = segment_instances(bed, SegmentConfig(), PRIOR)
    assert len(inst) == 1
    # seam_run 1.2 makes it a row, and the cut leaves a side 0.7 m long on a bed 1.6 m wide
    assert len(split_seams(bed, np.arange(bed.n), "bed", PRIOR, SegmentConfig(seam_run=1.2))) == 1


def test_small_categories_are_never_cut():
    wall = _coloured([(box_shell((0, 0, 1.0), (0.5, 0.04, 1.4)), "picture", BEIGE),
                      (box_shell((0.5, 0, 1.0), (1.0, 0.04, 1.4)), "picture", GREY)])
    assert len(split_seams(wall, np.arange(wall.n), "picture", PRIOR, SegmentConfig())) == 1


def test_thin_categories_and_unknown_depths_are_never_cut():
    # a tv 1.2 m wide, 0.12 m deep, whose screen is dark on the left and bright on the right
    tv = _coloured([(box_shell((0, 0, 0.8), (0.6, 0.12, 1.4)), "tv", GREY),
                    (box_shell((0.6, 0, 0.8), (1.2, 0.12, 1.4)), "tv", WHITE)])
    every = np.arange(tv.n)
    assert len(split_seams(tv, every, "tv", PRIOR, SegmentConfig())) == 1
    assert len(split_seams(tv, every, "tv", PRIOR, SegmentConfig(seam_depth=0.1))) == 2
    counters = _run((1.2, 1.2), (BEIGE, WHITE))
    no_side = replace(PRIOR, side={})
    assert len(split_seams(counters, np.arange(counters.n), "counter", no_side,
                           SegmentConfig())) == 1


def test_seam_scores_peak_at_the_colour_step():
    rng = np.random.default_rng(1)
    s = np.repeat(np.arange(20), 10)
    z = np.tile(np.arange(10), 20)
    rgb = np.where((s < 12)[:, None], 0.2, 0.8) + rng.normal(0.0, 0.02, (len(s), 3))
    scores = seam_scores(s, z, rgb)
    assert scores.shape == (21,) and scores[0] == scores[20] == 0.0
    assert int(np.argmax(scores)) == 12 and scores[12] > 10 * np.median(scores[1:20])
    flat = seam_scores(s, z, 0.5 + rng.normal(0.0, 0.02, (len(s), 3)))
    assert flat[3:18].max() < 1.0  # noise alone: no seam away from the ends


def test_colours_and_seam_options_are_validated():
    pts = np.zeros((2, 3))
    with pytest.raises(InputError, match="colours must be"):
        VoxelLabels(pts, VS, np.zeros(2, np.int64), ("a",), colours=np.zeros((2, 4)))
    with pytest.raises(InputError, match="colours must lie"):
        VoxelLabels(pts, VS, np.zeros(2, np.int64), ("a",), colours=np.full((2, 3), 1.5))
    for bad in ({"seam_score": -1.0}, {"seam_run": 0.5}, {"seam_part": -0.1},
                {"seam_depth": -0.2}):
        with pytest.raises(InputError, match="seam_"):
            SegmentConfig(**bad)


def test_field_voxels_carry_the_field_colour_fresh_and_reused(tiny_scene):
    from clr3d_core.field.checkpoint import checkpoint_path, load_checkpoint
    from clr3d_core.grounding.superpoints import node_colours
    from clr3d_core.scene import load_scene
    from clr3d_core.segment.sources import field_voxels

    scene = load_scene(tiny_scene(n=4, size=32))
    vox = field_voxels(scene, iterations=2, features="lseg", head="none").voxels
    field, _ = load_checkpoint(checkpoint_path(scene.root))
    g = field.geometry
    rows = np.ravel_multi_index(tuple(np.rint((vox.points - np.asarray(g.origin))
                                              / g.voxel_size).astype(np.int64).T), g.shape)
    assert vox.colours is not None and vox.colours.shape == (vox.n, 3)
    np.testing.assert_allclose(vox.colours, node_colours(field, rows), atol=1e-6)
    again = field_voxels(scene, iterations=2, features="lseg", head="none")
    assert any("reused the fused labels" in n for n in again.notes)
    np.testing.assert_array_equal(again.voxels.colours, vox.colours)
