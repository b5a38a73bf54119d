"""The 3D context head: shapes, unit norm, training on a tiny synthetic superpoint set,
save/load with weights_only, held-out refusal, cache keys, and the ``none`` switch."""

from __future__ import annotations

import json

import numpy as np
import pytest

from clr3d_core.errors import InputError, OutputExistsError
from clr3d_core.grounding.context_head import (GEOMETRY_NAMES, ContextHead, ContextHeadConfig,
                                               VoxelContext, head_key, load_context_head,
                                               resolve_head, superpoint_inputs,
                                               superpoint_pairs)
from clr3d_core.grounding.context_train import (HeadTrainConfig, SceneSample, _graph,
                                                _neighbours, corrupt_features,
                                                superpoint_labels, train_context_head,
                                                training_scene_dirs, voxel_accuracy)

D = 16


def _unit(v):
    v = np.asarray(v, np.float64)
    return (v / np.linalg.norm(v, axis=-1, keepdims=True)).astype(np.float32)


def _synthetic_scene(rng, text, name="s"):
    """A floor (label 0) of one 3x3-voxel patch per 0.12 m, and boxes of labels 1 and 2 whose
    pooled features both point at label 1's text: label 2 ('coffee table') stands low
    (z 0.2-0.4), label 1 ('table') high (z 0.7-0.8), so only geometry tells them apart."""
    v = 0.04
    pts, seg, truth, pooled = [], [], [], []
    s = 0

    def patch(origin, shape, label, feat):
        nonlocal s
        g = np.stack(np.meshgrid(*[np.arange(n) for n in shape], indexing="ij"), -1)
        p = np.asarray(origin) + g.reshape(-1, 3) * v
        pts.append(p)
        seg.append(np.full(len(p), s))
        truth.append(np.full(len(p), label))
        pooled.append(feat)
        s += 1

    for i in range(6):
        for j in range(6):
            patch((i * 0.12, j * 0.12, 0.0), (3, 3, 1), 0,
                  _unit(text[0] + 0.3 * rng.normal(size=D)))
    for k in range(8):
        low = k % 2 == 1
        x, y = rng.uniform(0.0, 0.5, 2)
        z = rng.uniform(0.2, 0.3) if low else rng.uniform(0.7, 0.8)
        patch((x, y, z), (3, 3, 2), 2 if low else 1,
              _unit(text[1] + 0.3 * rng.normal(size=D)) * 0.9)
    pts = np.concatenate(pts)
    ijk = np.rint(pts / v).astype(np.int64)
    n = len(pts)
    normals = np.tile([0.0, 0.0, 1.0], (n, 1))
    ctx = VoxelContext(pts, ijk, np.concatenate(seg).astype(np.int64), s, normals,
                       np.full((n, 3), 0.5), np.stack(pooled).astype(np.float32))
    return SceneSample(name, ctx, np.concatenate(truth).astype(np.int64),
                       ("floor", "table", "coffee table"))


@pytest.fixture
def text():
    rng = np.random.default_rng(1)
    return _unit(rng.normal(size=(3, D)))


def test_head_output_is_unit_and_starts_at_the_pooled_direction(text):
    rng = np.random.default_rng(0)
    sample = _synthetic_scene(rng, text)
    inputs = superpoint_inputs(sample.context)
    s = sample.context.count
    assert inputs.features.shape == (s, D)
    assert inputs.geometry.shape == (s, len(GEOMETRY_NAMES))
    assert inputs.pairs.ndim == 2 and inputs.pairs.shape[1] == 2
    assert (inputs.pairs[:, 0] < inputs.pairs[:, 1]).all()
    head = ContextHead(ContextHeadConfig(feature_dim=D, hidden=8))
    out = head.refine(inputs)
    assert out.shape == (s, D) and out.dtype == np.float32
    np.testing.assert_allclose(np.linalg.norm(out, axis=1), 1.0, atol=1e-5)
    # the residual starts at zero: the output is the unit pooled direction
    np.testing.assert_allclose(out, inputs.features, atol=1e-5)
    # heights above the floor level: the floor at 0, the high boxes above the low ones
    labels = superpoint_labels(sample.context.segment, sample.truth, s, 3)
    z = inputs.geometry[:, 0]
    assert z[labels == 1].min() > z[labels == 2].max() > z[labels == 0].max()


def test_superpoint_pairs_join_touching_segments_once():
    ijk = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [5, 5, 5]])
    seg = np.array([0, 0, 1, 2])
    np.testing.assert_array_equal(superpoint_pairs(ijk, seg), [[0, 1]])


def test_training_reduces_the_loss_and_separates_look_alikes(text):
    rng = np.random.default_rng(0)
    samples = [_synthetic_scene(rng, text, f"s{i}") for i in range(4)]
    held = _synthetic_scene(rng, text, "held")
    graphs = [_graph(held, held.vocabulary)]
    _, before_miou = voxel_accuracy(None, graphs, text)
    cfg = HeadTrainConfig(head=ContextHeadConfig(feature_dim=D, hidden=32), iterations=150,
                          scenes_per_step=2, lr=5e-3, val_fraction=0.0, feature_noise=0.0,
                          feature_dropout=0.0, neighbour_swap=0.0, text_mix=0.0, threads=1)
    result = train_context_head(samples, cfg, text=text)
    f = result.figures
    assert f["final_loss"] < 0.5 * f["first_loss"]
    after_acc, after_miou = voxel_accuracy(result.head, graphs, text)
    # pooled features call every box 'table' (label 1): the low half of the boxes is wrong
    assert before_miou < 0.7
    assert after_acc > 0.97 and after_miou > 0.9
    assert result.head.meta["vocabulary"] == ["floor", "table", "coffee table"]


def test_save_load_round_trip_with_weights_only(tmp_path, text):
    import torch

    rng = np.random.default_rng(0)
    inputs = superpoint_inputs(_synthetic_scene(rng, text).context)
    head = ContextHead(ContextHeadConfig(feature_dim=D, hidden=8), {"vocabulary": ["a"]})
    with torch.no_grad():
        for p in head.module.parameters():
            p.add_(0.1 * torch.randn_like(p))
    weights, meta = head.save(tmp_path / "h.pt")
    assert json.loads(meta.read_text())["config"]["hidden"] == 8
    state = torch.load(weights, weights_only=True)
    assert all(isinstance(v, torch.Tensor) for v in state.values())
    back = load_context_head(weights)
    np.testing.assert_allclose(back.refine(inputs), head.refine(inputs), atol=1e-6)
    assert back.meta["vocabulary"] == ["a"]
    with pytest.raises(OutputExistsError):
        head.save(tmp_path / "h.pt")
    with pytest.raises(InputError, match="not found"):
        load_context_head(tmp_path / "missing.pt")
    (tmp_path / "bad.pt").write_bytes(b"not a state dict")
    (tmp_path / "bad.json").write_text(meta.read_text())
    with pytest.raises(InputError, match="not a readable weights file"):
        load_context_head(tmp_path / "bad.pt")


def test_cache_key_changes_with_the_weights(tmp_path):
    import torch

    a = ContextHead(ContextHeadConfig(feature_dim=D, hidden=8))
    a.save(tmp_path / "a.pt")
    b = ContextHead(ContextHeadConfig(feature_dim=D, hidden=8))
    with torch.no_grad():
        next(b.module.parameters()).add_(1.0)
    b.save(tmp_path / "b.pt")
    ka, kb = head_key(resolve_head(tmp_path / "a.pt")), head_key(resolve_head(tmp_path / "b.pt"))
    assert ka != kb and head_key(None) == {"context_head": None}
    assert resolve_head("none") is None


def test_segment_label_cache_is_keyed_by_the_head(tmp_path):
    from clr3d_core.grounding.superpoints import SuperpointConfig
    from clr3d_core.segment import sources
    from clr3d_core.segment.structures import VoxelLabels

    ckpt = tmp_path / "field.npz"
    ckpt.write_bytes(b"x")
    vox = VoxelLabels(np.zeros((2, 3)), 0.04, np.array([0, 1]), ("a", "b"),
                      np.ones(2, np.float32))
    cache = tmp_path / "voxels_lseg.npz"
    sp = SuperpointConfig()
    sources._write_cache(cache, ckpt, 2, "lseg", sp, vox, {"context_head": "aaaa"})
    assert sources._read_cache(cache, ckpt, 2, "lseg", sp, {"context_head": "aaaa"}) is not None
    assert sources._read_cache(cache, ckpt, 2, "lseg", sp, {"context_head": "bbbb"}) is None
    assert sources._read_cache(cache, ckpt, 2, "lseg", sp, {"context_head": None}) is None


def _dataset(root, splits):
    root.mkdir(parents=True)
    (root / "splits.json").write_text(json.dumps(splits))
    for names in splits.values():
        for n in names:
            (root / "scenes" / n).mkdir(parents=True)
    return root


def test_trainer_refuses_a_held_out_scene(tmp_path):
    train = _dataset(tmp_path / "train", {"train": ["room-1", "room-2"], "test": ["room-3"]})
    held = _dataset(tmp_path / "held", {"train": ["room-9"], "test": ["room-2"]})
    with pytest.raises(InputError, match="room-2"):
        training_scene_dirs([train], [held])
    other = _dataset(tmp_path / "other", {"test": ["room-7"]})
    got = training_scene_dirs([train], [other])
    assert [p.name for p in got] == ["room-1", "room-2", "room-3"]


def test_cli_refuses_a_held_out_scene(tmp_path):
    from clr3d_core.cli.main import main

    train = _dataset(tmp_path / "train", {"train": ["room-1"]})
    held = _dataset(tmp_path / "held", {"test": ["room-1"]})
    code = main(["train", "context-head", str(train), "--held-out", str(held), "--out",
                 str(tmp_path / "h.pt")])
    assert code == 2
    assert not (tmp_path / "h.pt").exists()


def test_corruption_swaps_in_neighbour_features_and_stays_unit(text):
    feats = _unit(np.eye(4, D))
    pairs = np.array([[0, 1], [2, 3]])
    cfg = HeadTrainConfig(head=ContextHeadConfig(feature_dim=D), neighbour_swap=0.99,
                          text_mix=0.0, feature_noise=0.0, feature_dropout=0.0)
    out = corrupt_features(feats, _neighbours(pairs, 4), text, cfg, np.random.default_rng(0))
    np.testing.assert_allclose(out, feats[[1, 0, 3, 2]], atol=1e-6)
    cfg = HeadTrainConfig(head=ContextHeadConfig(feature_dim=D), text_mix=0.5,
                          feature_noise=0.1, feature_dropout=0.0)
    out = corrupt_features(feats, _neighbours(pairs, 4), text, cfg, np.random.default_rng(0))
    np.testing.assert_allclose(np.linalg.norm(out, axis=1), 1.0, atol=1e-5)


def test_trainer_writes_the_guard_of_the_prior_small_labels(text):
    from clr3d_core.segment.prior import default_prior

    rng = np.random.default_rng(0)
    samples = [_synthetic_scene(rng, text, f"s{i}") for i in range(2)]
    side = default_prior().side
    cut = (side["coffee table"] + side["table"]) / 2  # guards the coffee table, not the table
    base = dict(head=ContextHeadConfig(feature_dim=D, hidden=8), iterations=1,
                scenes_per_step=1, val_fraction=0.0, threads=1)
    head = train_context_head(samples, HeadTrainConfig(**base, guard_side=cut), text=text).head
    assert head.meta["guard"]["labels"] == ["coffee table"]
    assert head.guard.min_probability == HeadTrainConfig().guard_probability
    off = train_context_head(samples, HeadTrainConfig(**base, guard_side=0.0), text=text).head
    assert "guard" not in off.meta and off.guard is None
    with pytest.raises(InputError, match="guard_side"):
        HeadTrainConfig(guard_side=-1.0)
    with pytest.raises(InputError, match="guard_probability"):
        HeadTrainConfig(guard_probability=1.5)


def test_named_validation_scenes_are_held_back_whatever_the_sample_set(text):
    rng = np.random.default_rng(0)
    samples = [_synthetic_scene(rng, text, f"s{i}") for i in range(6)]
    cfg = HeadTrainConfig(head=ContextHeadConfig(feature_dim=D, hidden=8), iterations=2,
                          scenes_per_step=1, val_scenes=("s4", "s1"), threads=1)
    for subset in (samples, samples[1:5]):
        f = train_context_head(subset, cfg, text=text).figures
        assert f["val"]["scenes"] == ["s4", "s1"]
        assert f["val_scenes"] == 2 and f["train_scenes"] == len(subset) - 2
    with pytest.raises(InputError, match="s9"):
        train_context_head(samples, HeadTrainConfig(
            head=ContextHeadConfig(feature_dim=D, hidden=8), iterations=1,
            val_scenes=("s1", "s9")), text=text)
    with pytest.raises(InputError, match="every training scene"):
        train_context_head(samples[:2], HeadTrainConfig(
            head=ContextHeadConfig(feature_dim=D, hidden=8), iterations=1,
            val_scenes=("s0", "s1")), text=text)
