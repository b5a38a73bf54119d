"""A scene's voxel feature grid for grounding: pixel features of every frame fused into the
field, cached under ``SCENE/.clr3d/features/<extractor>.npz``.

The field is the scene's checkpoint (``SCENE/.clr3d/field/field.npz``) when present, else it is
fitted with a preset and saved there. The grid is reused while the checkpoint file and the
extraction settings are unchanged (a ``.json`` beside the grid records them).

Unless asked not to, the fused features are then pooled over the field's superpoints
(:mod:`clr3d_core.grounding.superpoints`): every voxel takes its segment's pooled feature, so the
labels of one surface patch agree. The segments are cached beside the grid
(``<extractor>_superpoints.npz``, keyed by the grid's key and the
:class:`~clr3d_core.grounding.superpoints.SuperpointConfig`); the per-voxel grid stays as it was.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass

import numpy as np

from ..jobs import CancelToken, Progress, check
from ..storage import array_json, json_array, write_json, write_npz
from .context_head import head_key, refine_voxel_features, resolve_head, voxel_context
from .superpoints import (SuperpointConfig, Superpoints, field_superpoints, pool_features,
                          superpoint_preset)

log = logging.getLogger(__name__)


class ExtractedMaps:
    """Per-frame (h, w, D) feature maps of an extractor, computed on access (one at a time)."""

    def __init__(self, scene, extractor) -> None:
        from ..scene import images

        self._scene, self._ext, self._read = scene, extractor, images.load_image

    def __len__(self) -> int:
        return len(self._scene.frames)

    def __getitem__(self, i: int) -> np.ndarray:
        f = self._scene.frames[i]
        return self._ext.extract(self._read(f), f, self._scene)


@dataclass
class SceneFeatures:
    """The grid to ground in, the field it lives in and what was done to get them.

    grid : the :class:`~clr3d_core.features.fusion.FeatureGrid` to ground in: the fused
        features pooled over ``superpoints`` (or the fused grid itself when pooling is off).
    fused : the per-voxel fused grid (the same object as ``grid`` when pooling is off).
    superpoints : the :class:`~clr3d_core.grounding.superpoints.Superpoints` of the grid's
        voxels, or None.
    head : the cache-key entry of the context head that refined ``grid``
        (:func:`~clr3d_core.grounding.context_head.head_key`; ``{"context_head": None}``
        when none did), or None when there was no pooling.
    """

    grid: object
    field: object
    config: object
    notes: tuple[str, ...]
    fused: object = None
    superpoints: object = None
    head: dict | None = None


def _key(ckpt, extractor_name: str, stride: int) -> dict:
    from ..features.extractors import extractor_key
    from ..features.fusion import FusionConfig
    from ..field.scene_field import checkpoint_key

    return {**checkpoint_key(ckpt), **extractor_key(extractor_name), "extractor": extractor_name,
            "stride": int(stride), "fusion": FusionConfig().key(), "version": 1}


def scene_features(scene, extractor, extractor_name: str, stride: int, preset_name: str = "fast",
                   iterations: int | None = None, progress: Progress | None = None,
                   cancel: CancelToken | None = None,
                   superpoints: SuperpointConfig | None = None,
                   head: str | None = "default") -> SceneFeatures:
    """Load or build the scene's feature grid for ``extractor`` and pool it over superpoints
    (see the module docstring). ``superpoints``: the over-segmentation (the extractor's
    :func:`~clr3d_core.grounding.superpoints.superpoint_preset` when None; ``enabled=False``:
    per-voxel features). ``head``: the 3D context head applied to the pooled ``lseg`` features
    (:func:`~clr3d_core.grounding.context_head.resolve_head`: ``"default"`` the shipped weights
    when present, ``"none"`` the pooled features, or a weights path); other extractors and
    per-voxel features are never refined."""
    from ..features import fuse_features, load_feature_grid, save_feature_grid
    from ..features.fusion import FeatureGrid, as_stored
    from ..field import frame_data_from_scene
    from ..field.scene_field import scene_field

    sp_cfg = superpoints or superpoint_preset(extractor_name)
    sf = scene_field(scene, preset_name, iterations, progress=progress, cancel=cancel)
    field, cfg, ckpt = sf.field, sf.config, sf.checkpoint
    notes = [sf.note]
    path = scene.output_dir / "features" / f"{extractor_name}.npz"
    meta = path.with_suffix(".json")
    key = _key(ckpt, extractor_name, stride)
    grid = None
    if path.is_file() and meta.is_file():
        try:
            same = json.loads(meta.read_text()) == key
        except (OSError, ValueError):
            same = False
        if same:
            notes.append(f"reused the feature grid {path}")
            grid = load_feature_grid(path)
    if grid is None:
        data = frame_data_from_scene(scene)
        grid = as_stored(fuse_features(field.cpu(), data, ExtractedMaps(scene, extractor), cfg,
                                       progress=progress, cancel=cancel))
        save_feature_grid(path, grid)
        write_json(meta, key)
        notes.append(f"fused {extractor_name} features into {len(grid.rows)} voxels -> {path}")
    if not sp_cfg.enabled:
        return SceneFeatures(grid, field, cfg, tuple(notes), grid, None)
    sp_path = path.with_name(f"{extractor_name}_superpoints.npz")
    sp_key = {**key, "superpoints": sp_cfg.key(), "rows": int(len(grid.rows)), "sp_version": 2}
    sp = _read_superpoints(sp_path, sp_key, len(grid.rows))
    if sp is None:
        check(cancel)
        probs = _label_distribution(grid.features, extractor) if sp_cfg.feature_weight else None
        sp = field_superpoints(field.cpu(), grid.rows, probs, sp_cfg)
        _write_superpoints(sp_path, sp_key, sp)
        notes.append(f"over-segmented {len(grid.rows)} voxels into {sp.count} superpoints "
                     f"-> {sp_path}")
    else:
        notes.append(f"reused the superpoints {sp_path}")
    ctx_head = resolve_head(head) if extractor_name == "lseg" else None
    if ctx_head is not None:
        check(cancel)
        feats = refine_voxel_features(ctx_head, voxel_context(field.cpu(), grid, sp),
                                      extractor.text_embeddings, grid.features)
        notes.append(f"refined the pooled features with the context head {ctx_head.path}")
    else:
        feats = pool_features(grid.features, sp, grid.weight)
    pooled = FeatureGrid(grid.geometry, grid.rows, feats, grid.weight)
    return SceneFeatures(pooled, field, cfg, tuple(notes), grid, sp, head_key(ctx_head))


def _label_distribution(features: np.ndarray, extractor) -> np.ndarray:
    """(M, K) float32 softmax of the grounding classifier over the default vocabulary (the
    superpoints' feature term)."""
    from .concepts import GroundingConfig, default_vocabulary

    text = np.asarray(extractor.text_embeddings(list(default_vocabulary())), np.float32)
    logits = np.asarray(features, np.float32) @ text.T / np.float32(GroundingConfig().temperature)
    e = np.exp(logits - logits.max(1, keepdims=True))
    return e / e.sum(1, keepdims=True)


def _write_superpoints(path, key: dict, sp: Superpoints) -> None:
    write_npz(path, meta=json_array(key),
              segment=sp.segment.astype(np.int32))


def _read_superpoints(path, key: dict, n: int) -> Superpoints | None:
    """The cached superpoints of :func:`_write_superpoints`, or None when missing or stale."""
    if not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as z:
            if array_json(z["meta"]) != key:
                return None
            seg = z["segment"].astype(np.int64)
    except (OSError, ValueError, KeyError) as exc:
        log.warning("ignoring an unreadable superpoint cache %s (%s)", path, exc)
        return None
    if seg.shape != (n,) or (n and (seg.min() < 0)):
        return None
    return Superpoints(seg, int(seg.max()) + 1 if n else 0)


def heatmap(image: np.ndarray, depth: np.ndarray, K: np.ndarray, c2w: np.ndarray, grid,
            probability_of) -> tuple[np.ndarray, np.ndarray]:
    """Relevancy heatmap of one camera.

    image : (H, W, 3) uint8 the camera's picture; depth : (H, W) metres along camera z
        (0 = none); K (3, 3), c2w (4, 4) OpenCV camera-to-world.
    probability_of : (n, D) voxel features -> (n,) concept probability.
    Returns the (H, W, 3) uint8 picture blended with a red-yellow map of the probability of the
    voxel each pixel sees, and the (H, W) float32 probabilities (0 where no voxel).
    """
    h, w = depth.shape
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    z = depth.reshape(-1).astype(np.float64)
    cam = np.stack([(u.reshape(-1) - K[0, 2]) / K[0, 0] * z,
                    (v.reshape(-1) - K[1, 2]) / K[1, 1] * z, z], 1)
    pts = cam @ c2w[:3, :3].T + c2w[:3, 3]
    feats, found = grid.query(pts)
    prob = np.zeros(h * w, np.float32)
    ok = found & (z > 0)
    if ok.any():
        prob[ok] = probability_of(feats[ok])
    prob = prob.reshape(h, w)
    colour = np.stack([np.ones_like(prob), prob, np.zeros_like(prob)], -1) * 255.0
    alpha = (0.65 * prob)[..., None]
    out = image.astype(np.float32) * (1 - alpha) + colour * alpha
    return out.clip(0, 255).astype(np.uint8), prob
