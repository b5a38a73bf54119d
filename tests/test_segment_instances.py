"""Instance segmentation on tiny synthetic voxel sets: the paper's DBSCAN and the default."""

import numpy as np
import pytest

from clr3d_core.errors import InputError
from clr3d_core.segment import SegmentConfig, SizePrior, VoxelLabels, segment_instances, \
    split_count
from clr3d_core.segment.dbscan import dbscan_clusters
from segment_scenes import VS, box_shell, voxels_from

NAMES = ("chair", "table", "floor")
PRIOR = SizePrior({"chair": 0.25, "table": 1.0}, {"chair": 0.3, "table": 1.5})


def _chairs(n, gap=0.0):
    """``n`` 0.5 x 0.5 x 0.9 m chair boxes in a row along x, ``gap`` metres apart."""
    return [(box_shell((i * (0.5 + gap), 0, 0), (i * (0.5 + gap) + 0.48, 0.48, 0.88)), "chair")
            for i in range(n)]


def test_dbscan_is_face_connectivity_on_voxel_indices():
    ijk = np.array([[0, 0, 0], [1, 0, 0], [5, 5, 5], [6, 6, 5], [9, 9, 9]])
    c = dbscan_clusters(ijk)
    assert c[0] == c[1] >= 0
    assert c[2] == -1 and c[3] == -1 and c[4] == -1  # diagonal (L1 = 2) and isolated: noise


def test_touching_boxes_one_instance_with_dbscan_two_with_default():
    vox = voxels_from(_chairs(2), NAMES)
    dbs, _ = segment_instances(vox, SegmentConfig(method="dbscan"), PRIOR)
    default, _ = segment_instances(vox, SegmentConfig(), PRIOR)
    assert [i.label for i in dbs] == ["chair"]
    assert len(default) == 2
    # each default instance covers one chair: box centres 0.5 m apart along x
    xs = sorted(float(i.center[0]) for i in default)
    assert xs[1] - xs[0] == pytest.approx(0.5, abs=0.06)
    assert sum(i.n_voxels for i in default) == vox.n


def test_three_touching_chairs_and_separate_ones_are_counted():
    parts = _chairs(3) + [(box_shell((3, 3, 0), (3.48, 3.48, 0.88)), "chair")]
    vox = voxels_from(parts, NAMES)
    default, _ = segment_instances(vox, SegmentConfig(), PRIOR)
    dbs, _ = segment_instances(vox, SegmentConfig(method="dbscan"), PRIOR)
    assert len(default) == 4
    assert len(dbs) == 2


def test_separate_boxes_and_labels_stay_apart():
    parts = _chairs(2, gap=0.2) + [(box_shell((0, 1, 0), (1.2, 1.8, 0.75)), "table")]
    vox = voxels_from(parts, NAMES)
    for method in ("dbscan", "default"):
        inst, _ = segment_instances(vox, SegmentConfig(method=method), PRIOR)
        assert sorted(i.label for i in inst) == ["chair", "chair", "table"]
    table = [i for i in inst if i.label == "table"][0]
    np.testing.assert_allclose(table.box_min, (0, 1, 0), atol=VS)
    np.testing.assert_allclose(table.box_max, (1.2, 1.8, 0.76), atol=VS)


def test_unknown_category_is_never_split():
    vox = voxels_from([(p, "table") for p, _ in _chairs(2)], NAMES)
    inst, _ = segment_instances(vox, SegmentConfig(), SizePrior({}, {}))
    assert len(inst) == 1


def test_noise_clusters_are_dropped_by_the_documented_rule():
    specks = [(np.array([[x, 2.0, 0.4], [x + VS, 2.0, 0.4]]), "chair")
              for x in (10.0, 10.6, 11.2, 11.8)]  # 2-node clusters
    flat = [(box_shell((20, 0, 0.4), (20.12, 0.12, 0.4), solid=True), "chair")]  # 16 nodes, tiny
    vox = voxels_from(_chairs(1) + specks + flat, NAMES)
    default, dropped = segment_instances(vox, SegmentConfig(), PRIOR)
    assert len(default) == 1 and dropped == 5
    # the paper's method keeps every cluster of two or more nodes
    dbs, _ = segment_instances(vox, SegmentConfig(method="dbscan"), PRIOR)
    assert len(dbs) == 6


def test_density_threshold_removes_empty_nodes():
    parts = _chairs(1) + [(box_shell((2, 0, 0), (2.48, 0.48, 0.88)), "chair")]
    n0 = len(parts[0][0])
    density = np.r_[np.ones(n0), np.full(len(parts[1][0]), 0.2)]
    vox = voxels_from(parts, NAMES, density=density)
    inst, _ = segment_instances(vox, SegmentConfig(method="dbscan"), PRIOR)
    assert len(inst) == 1 and inst[0].box_max[0] < 1.0


def test_split_count_rule():
    cfg = SegmentConfig()
    assert split_count(0.01, "chair", PRIOR, cfg) == 0
    assert split_count(0.3, "chair", PRIOR, cfg) == 1
    assert split_count(0.5, "chair", PRIOR, cfg) == 2
    assert split_count(0.76, "chair", PRIOR, cfg) == 3
    assert split_count(5.0, "sofa", PRIOR, cfg) == 1


def test_bad_inputs_raise_input_errors():
    with pytest.raises(InputError):
        VoxelLabels(np.zeros((3, 2)), VS, np.zeros(3, np.int64), NAMES)
    with pytest.raises(InputError):
        VoxelLabels(np.zeros((3, 3)), VS, np.array([0, 1, 7]), NAMES)
    with pytest.raises(InputError):
        SegmentConfig(method="kmeans")
    scores = np.array([[0.9, 0.1, 0.0], [0.0, 0.0, 0.0]])
    vox = VoxelLabels.from_scores(np.zeros((2, 3)), VS, scores, NAMES)
    assert vox.labels.tolist() == [0, -1]


def test_size_prior_learnt_saved_and_loaded(tmp_path):
    import json

    prior = SizePrior.from_instances({"chair": [0.2, 0.25, 0.3], "plant": [0.02, 0.4]},
                                     "test", fallback=SizePrior({}, {}))
    assert prior.median["chair"] == pytest.approx(0.25)
    assert prior.largest["plant"] == 0.4 and prior.small("plant") == 0.02
    path = tmp_path / "prior.json"
    path.write_text(json.dumps(prior.to_dict()))
    assert SizePrior.load(path) == prior
    path.write_text(json.dumps({"median": {"chair": -1}, "largest": {"chair": 1}}))
    with pytest.raises(InputError, match="prior.json"):
        SizePrior.load(path)
    # a small plant on a shelf is not noise when small plants were seen in training
    cfg = SegmentConfig()
    assert split_count(0.02, "plant", prior, cfg) == 1
    assert split_count(0.004, "plant", prior, cfg) == 0
