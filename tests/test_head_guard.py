"""The context head's small-object guard: which superpoints keep their pooled feature, how a
head's metadata carries the guard into refinement and cache keys, and what the trainer writes."""

from __future__ import annotations

import json

import numpy as np
import pytest

from clr3d_core.datagen.catalog import categories_for
from clr3d_core.errors import InputError
from clr3d_core.grounding.context_head import (ContextHead, ContextHeadConfig, VoxelContext,
                                               default_head_key, head_key, load_context_head,
                                               refine_voxel_features, resolve_head)
from clr3d_core.grounding.head_guard import SmallObjectGuard, guard_from_prior

D = 8
VOCAB = ("table", "cup", "floor")


def _text():
    return np.eye(3, D, dtype=np.float32)  # orthogonal unit embeddings of VOCAB


def _embed(words):
    return _text()[[VOCAB.index(w) for w in words]]


def _mix(weights):
    v = np.asarray(weights, np.float32) @ _text()
    return v / np.linalg.norm(v)


def test_only_a_confident_small_label_the_head_would_change_is_kept():
    guard = SmallObjectGuard(("cup",), min_probability=0.3)
    pooled = np.stack([
        _mix([0.0, 1.0, 0.0]),   # a clear cup the head calls table: kept
        _mix([0.9, 1.0, 0.9]),   # cup by a hair (probability 0.55 at T 0.07): kept
        _mix([1.0, 0.0, 0.0]),   # a table the head calls cup: not protected
        _mix([0.0, 1.0, 0.0]),   # a cup the head keeps as cup: nothing to undo
        np.zeros(D, np.float32),  # no pixel reached it
    ])
    refined = np.stack([_text()[0], _text()[0], _text()[1], _text()[1], _text()[0]])
    kept = guard.keep(pooled, refined, VOCAB, _embed)
    np.testing.assert_array_equal(kept, [True, True, False, False, False])
    strict = SmallObjectGuard(("cup",), min_probability=0.9)
    np.testing.assert_array_equal(strict.keep(pooled, refined, VOCAB, _embed),
                                  [True, False, False, False, False])
    assert not SmallObjectGuard(()).keep(pooled, refined, VOCAB, _embed).any()


def test_a_voxel_keeps_its_own_confident_small_label_only_under_a_voxel_guard():
    fused = np.stack([
        _mix([0.0, 1.0, 0.0]),         # a clear cup voxel that its superpoint calls table
        0.03 * _mix([0.0, 1.0, 0.0]),  # its pixels disagree: a short mean, a flat softmax
        _mix([1.0, 0.0, 0.0]),         # a table voxel
        np.zeros(D, np.float32),       # no pixel reached it
    ])
    refined = np.stack([_text()[0]] * 4)
    assert not SmallObjectGuard(("cup",)).keep_voxels(fused, refined, VOCAB, _embed).any()
    guard = SmallObjectGuard(("cup",), voxel_labels=("cup",), voxel_min_probability=0.5)
    np.testing.assert_array_equal(guard.keep_voxels(fused, refined, VOCAB, _embed),
                                  [True, False, False, False])
    loose = SmallObjectGuard(("cup",), voxel_labels=("cup",), voxel_min_probability=0.0)
    np.testing.assert_array_equal(loose.keep_voxels(fused, refined, VOCAB, _embed),
                                  [True, True, False, False])


def test_guard_labels_come_from_the_prior_side_and_round_trip_through_metadata():
    side = {"cup": 0.16, "laptop": 0.4, "plant": 0.36, "table": 1.28}
    guard = guard_from_prior(("table", "cup", "laptop", "plant", "floor"), side, side_m=0.4)
    assert set(guard.labels) == {"cup", "laptop", "plant"}
    assert set(guard.voxel_labels) == {"cup", "laptop"}  # a plant also stands on the floor
    assert SmallObjectGuard.from_meta(guard.to_meta()) == SmallObjectGuard(
        ("cup", "laptop", "plant"), guard.min_probability, guard.temperature,
        ("cup", "laptop"), guard.voxel_min_probability)
    superpoints_only = SmallObjectGuard(("cup",))
    assert "voxel_labels" not in superpoints_only.to_meta()
    assert SmallObjectGuard.from_meta(superpoints_only.to_meta()) == superpoints_only
    assert SmallObjectGuard.from_meta(None) is None
    with pytest.raises(InputError, match="labels"):
        SmallObjectGuard.from_meta({"min_probability": 0.3})
    with pytest.raises(InputError, match="min_probability"):
        SmallObjectGuard(("cup",), min_probability=1.5)
    with pytest.raises(InputError, match="voxel_min_probability"):
        SmallObjectGuard(("cup",), voxel_min_probability=-0.1)
    with pytest.raises(InputError, match="voxel_labels"):
        SmallObjectGuard.from_meta({"labels": ["cup"], "voxel_labels": "cup"})


def _table_head(guard: SmallObjectGuard | None) -> ContextHead:
    """A head whose output is the 'table' direction for every superpoint."""
    import torch

    meta = {"vocabulary": list(VOCAB)}
    if guard is not None:
        meta["guard"] = guard.to_meta()
    head = ContextHead(ContextHeadConfig(feature_dim=D, hidden=4), meta)
    with torch.no_grad():
        head.module.out[1].bias.copy_(torch.from_numpy(100.0 * _text()[0]))
    return head


def _context():
    """Two superpoints of two voxels each: a cup (pooled 'cup') and a table."""
    pts = np.array([[0, 0, 0.8], [0.04, 0, 0.8], [0, 0, 0.72], [0.04, 0, 0.72]])
    pooled = np.stack([_text()[1], _text()[0]])
    return VoxelContext(pts, np.rint(pts / 0.04).astype(np.int64), np.array([0, 0, 1, 1]), 2,
                        np.tile([0.0, 0.0, 1.0], (4, 1)), np.full((4, 3), 0.5), pooled)


def test_refinement_keeps_the_cup_only_under_a_guard():
    ctx = _context()
    plain = refine_voxel_features(_table_head(None), ctx, _embed)
    assert ((plain @ _text().T).argmax(1) == 0).all()  # the head calls the cup table
    guarded = refine_voxel_features(_table_head(SmallObjectGuard(("cup",))), ctx, _embed)
    np.testing.assert_array_equal((guarded @ _text().T).argmax(1), [1, 1, 0, 0])
    np.testing.assert_allclose(guarded[:2], np.stack([_text()[1]] * 2), atol=1e-6)


def test_refinement_keeps_a_cup_voxel_pooled_into_its_table_only_under_a_voxel_guard():
    ctx = _context()
    ctx = VoxelContext(ctx.points, ctx.ijk, np.array([1, 1, 1, 1]), 2, ctx.normals,
                       ctx.colours, ctx.pooled)  # the cup's voxels pooled with the table
    fused = np.stack([0.8 * _mix([0.0, 1.0, 0.0]), _mix([0.0, 1.0, 0.0]),
                      _text()[0], _text()[0]])
    head = _table_head(SmallObjectGuard(("cup",)))
    plain = refine_voxel_features(head, ctx, _embed, fused)
    assert ((plain @ _text().T).argmax(1) == 0).all()  # no voxel guard: all table
    head = _table_head(SmallObjectGuard(("cup",), voxel_labels=("cup",)))
    assert ((refine_voxel_features(head, ctx, _embed) @ _text().T).argmax(1) == 0).all()
    guarded = refine_voxel_features(head, ctx, _embed, fused)
    np.testing.assert_array_equal((guarded @ _text().T).argmax(1), [1, 1, 0, 0])
    np.testing.assert_allclose(np.linalg.norm(guarded, axis=1), 1.0, atol=1e-6)


def test_the_guard_is_part_of_the_cache_key(tmp_path):
    _table_head(None).save(tmp_path / "plain.pt")
    _table_head(SmallObjectGuard(("cup",))).save(tmp_path / "guarded.pt")
    plain, guarded = resolve_head(tmp_path / "plain.pt"), resolve_head(tmp_path / "guarded.pt")
    assert guarded.guard == SmallObjectGuard(("cup",)) and plain.guard is None
    kp, kg = head_key(plain), head_key(guarded)
    assert kp == {"context_head": kp["context_head"]}
    assert kg["head_guard"] == {"labels": ["cup"], "min_probability": 0.3, "temperature": 0.07}
    # the same weights with another guard are another key
    meta = json.loads((tmp_path / "guarded.json").read_text())
    meta["guard"]["min_probability"] = 0.5
    (tmp_path / "guarded.json").write_text(json.dumps(meta))
    k5 = head_key(load_context_head(tmp_path / "guarded.pt"))
    assert k5 != kg
    meta["guard"]["voxel_labels"] = ["cup"]  # and the same guard of voxels too
    (tmp_path / "guarded.json").write_text(json.dumps(meta))
    kv = head_key(load_context_head(tmp_path / "guarded.pt"))
    assert kv["head_guard"]["voxel_labels"] == ["cup"] and kv != k5
    meta["guard"] = {"labels": "cup"}
    (tmp_path / "guarded.json").write_text(json.dumps(meta))
    with pytest.raises(InputError, match=r"guarded\.json.*'labels' list"):
        load_context_head(tmp_path / "guarded.pt")


def test_default_key_reads_the_shipped_guard_without_loading(tmp_path, monkeypatch):
    _table_head(SmallObjectGuard(("cup",))).save(tmp_path / "h.pt")
    monkeypatch.setenv("CLR3D_CONTEXT_HEAD_WEIGHTS", str(tmp_path / "h.pt"))
    assert default_head_key("lseg") == head_key(load_context_head(tmp_path / "h.pt"))
    assert default_head_key("semantic") == {}
    monkeypatch.setenv("CLR3D_CONTEXT_HEAD_WEIGHTS", str(tmp_path / "missing.pt"))
    assert default_head_key("lseg") == {"context_head": None}


def test_shipped_head_guards_the_small_categories_of_the_shipped_prior():
    from clr3d_core.segment.prior import default_prior

    head = resolve_head("default")
    if head is None:
        pytest.skip("no shipped context head")
    side = default_prior().side
    assert head.guard is not None and head.guard.labels
    assert all(side[w] <= 0.4 for w in head.guard.labels)
    assert {"cup", "book", "clock"} <= set(head.guard.labels)
    assert not {"table", "wall", "floor"} & set(head.guard.labels)
    assert {"cup", "book"} <= set(head.guard.voxel_labels) <= set(head.guard.labels)
    assert not set(head.guard.voxel_labels) & set(categories_for("floor"))
