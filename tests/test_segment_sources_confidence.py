"""Instance confidence (segment.confidence): lseg instances whose voxels are unsure of their
label are dropped; labels without a confidence (semantic masks, a mesh) are never touched."""

import numpy as np
import pytest

from clr3d_core.errors import InputError
from clr3d_core.grounding import Grounder
from clr3d_core.segment import SegmentConfig, SizePrior, VoxelLabels, segment
from clr3d_core.segment.confidence import drop_unsure, instance_confidence
from clr3d_core.segment.sources import _read_cache, _write_cache
from segment_scenes import VS, box_shell, voxels_from

NAMES = ("chair", "table", "floor")
PRIOR = SizePrior({"chair": 0.25, "table": 1.0}, {"chair": 0.3, "table": 1.5})


def _two_chairs_one_table(conf_a, conf_b, conf_t=0.9):
    """Two separate chairs and a table with per-node confidences conf_a / conf_b / conf_t."""
    parts = [(box_shell((0, 0, 0), (0.48, 0.48, 0.88)), "chair"),
             (box_shell((1.5, 0, 0), (1.98, 0.48, 0.88)), "chair"),
             (box_shell((0, 1.2, 0), (1.2, 2.0, 0.75)), "table")]
    vox = voxels_from(parts, NAMES)
    conf = np.where(vox.points[:, 1] > 1.0, conf_t,
                    np.where(vox.points[:, 0] < 1.0, conf_a, conf_b)).astype(np.float32)
    return VoxelLabels(vox.points, VS, vox.labels, NAMES, confidence=conf)


def test_low_confidence_instance_is_dropped_and_confident_ones_kept():
    vox = _two_chairs_one_table(0.9, 0.3)
    seg = segment(vox, SegmentConfig(min_confidence=0.5), PRIOR)
    assert sorted(i.label for i in seg.instances) == ["chair", "table"]
    chair = [i for i in seg.instances if i.label == "chair"][0]
    assert chair.center[0] < 1.0  # the confident chair, not the unsure one at x = 1.7
    assert [i.id for i in seg.instances] == list(range(len(seg.instances)))
    assert seg.dropped >= 1
    # the default threshold (0.4) drops the unsure chair too; the rule off keeps all three
    assert len(segment(vox, SegmentConfig(), PRIOR).instances) == 2
    assert len(segment(vox, SegmentConfig(min_confidence=0.0), PRIOR).instances) == 3


def test_the_most_confident_instance_of_a_label_stays_unless_asked():
    vox = _two_chairs_one_table(0.9, 0.3, conf_t=0.2)  # the only table is unsure
    kept = segment(vox, SegmentConfig(min_confidence=0.5), PRIOR)
    assert sorted(i.label for i in kept.instances) == ["chair", "table"]
    strict = segment(vox, SegmentConfig(min_confidence=0.5, keep_most_confident=False), PRIOR)
    assert [i.label for i in strict.instances] == ["chair"]
    assert strict.instances[0].center[0] < 1.0


def test_instance_confidence_is_the_mean_over_its_nodes():
    vox = _two_chairs_one_table(0.8, 0.3)
    seg = segment(vox, SegmentConfig(min_confidence=0.0), PRIOR)
    got = sorted(round(instance_confidence(vox, i), 3) for i in seg.instances)
    assert got == [0.3, 0.8, 0.9]


def test_no_confidence_or_dbscan_changes_nothing():
    vox = _two_chairs_one_table(0.9, 0.1)
    plain = VoxelLabels(vox.points, VS, vox.labels, NAMES)  # semantic / mesh labels
    cfg = SegmentConfig(min_confidence=0.5)
    a = segment(plain, cfg, PRIOR)
    b = segment(plain, SegmentConfig(), PRIOR)
    assert [i.to_dict() for i in a.instances] == [i.to_dict() for i in b.instances]
    assert len(a.instances) == 3
    dbs = segment(vox, SegmentConfig(method="dbscan", min_confidence=0.5), PRIOR)
    assert len(dbs.instances) == 3
    kept, n = drop_unsure(plain, list(b.instances), cfg)
    assert n == 0 and kept == list(b.instances)


def test_label_confidence_is_the_softmax_of_the_best_label():
    text = np.eye(3, dtype=np.float32)[:2]  # two labels along x and y

    def embed(words):
        return text[[("a", "b").index(w) for w in words]]

    feats = np.array([[0.6, 0.6, 0.0], [1.0, 0.0, 0.0], [0.3, 0.9, 0.0], [0.0, 0.0, 0.0],
                      [1.0, 0.0, 0.0]], np.float32)
    g = Grounder(feats, embed, ("a", "b"))
    c = g.label_confidence()
    logits = feats[:, :2] / 0.07
    e = np.exp(logits - logits.max(1, keepdims=True))
    want = (e / e.sum(1, keepdims=True)).max(1)
    want[3] = 0.0  # a zero feature has no label (label_voxels -1) and no confidence
    np.testing.assert_allclose(c, want, rtol=1e-6)
    assert c[0] == pytest.approx(0.5) and c[1] == pytest.approx(1.0, abs=1e-5)
    assert list(g.label_voxels()) == [0, 0, 1, -1, 0]


def test_confidence_and_threshold_are_validated():
    with pytest.raises(InputError, match=r"confidence must lie in \[0, 1\]"):
        VoxelLabels(np.zeros((2, 3)), VS, np.zeros(2, np.int64), NAMES,
                    confidence=np.array([0.5, 1.5], np.float32))
    with pytest.raises(InputError, match=r"confidence must be \(2,\)"):
        VoxelLabels(np.zeros((2, 3)), VS, np.zeros(2, np.int64), NAMES,
                    confidence=np.ones(3, np.float32))
    with pytest.raises(InputError, match="min_confidence"):
        SegmentConfig(min_confidence=1.0)
    assert "min_confidence" in SegmentConfig.help()


def test_label_cache_keeps_the_confidence(tmp_path):
    from clr3d_core.grounding.superpoints import SuperpointConfig

    ckpt = tmp_path / "field.npz"
    ckpt.write_bytes(b"x")
    conf = np.array([0.25, 0.75], np.float32)
    vox = VoxelLabels(np.zeros((2, 3)), VS, np.array([0, 1]), ("a", "b"),
                      np.ones(2, np.float32), confidence=conf)
    sp = SuperpointConfig()
    _write_cache(tmp_path / "voxels_lseg.npz", ckpt, 2, "lseg", sp, vox)
    back = _read_cache(tmp_path / "voxels_lseg.npz", ckpt, 2, "lseg", sp)
    np.testing.assert_array_equal(back.confidence, conf)
    plain = VoxelLabels(np.zeros((2, 3)), VS, np.array([0, 1]), ("a", "b"),
                        np.ones(2, np.float32))
    _write_cache(tmp_path / "voxels_semantic.npz", ckpt, 1, "semantic", sp, plain)
    assert _read_cache(tmp_path / "voxels_semantic.npz", ckpt, 1, "semantic", sp).confidence \
        is None


def test_lseg_field_voxels_carry_the_softmax_confidence(tiny_scene):
    from clr3d_core.features.extractors import get_extractor
    from clr3d_core.grounding.concepts import GroundingConfig, default_vocabulary
    from clr3d_core.grounding.scene_features import scene_features
    from clr3d_core.scene import load_scene
    from clr3d_core.segment.sources import field_voxels

    scene = load_scene(tiny_scene(n=4, size=32))
    ls = field_voxels(scene, iterations=2, features="lseg", head="none")
    vox = ls.voxels
    assert vox.confidence is not None and vox.confidence.shape == (vox.n,)
    ext = get_extractor("lseg", stride=2)
    f = scene_features(scene, ext, "lseg", 2, iterations=2, head="none").grid.features
    logits = f @ np.asarray(ext.text_embeddings(default_vocabulary())).T
    logits = logits / GroundingConfig().temperature
    e = np.exp(logits - logits.max(1, keepdims=True))
    want = np.where(vox.labels >= 0, e.max(1) / e.sum(1), 0.0)
    np.testing.assert_allclose(vox.confidence, want, rtol=1e-4, atol=1e-6)
    again = field_voxels(scene, iterations=2, features="lseg", head="none")
    assert any("reused the fused labels" in n for n in again.notes)
    np.testing.assert_array_equal(again.voxels.confidence, vox.confidence)
