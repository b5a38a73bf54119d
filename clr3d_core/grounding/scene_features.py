"""A scene's voxel feature grid for grounding: pixel features of every frame fused into the
field, cached under ``SCENE/.clr3d/features/<extractor>.npz``.

The field is the scene's checkpoint (``SCENE/.clr3d/field/field.npz``) when present, else it is
fitted with a preset and saved there. The grid is reused while the checkpoint file and the
extraction settings are unchanged (a ``.json`` beside the grid records them).
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass

import numpy as np

from ..jobs import CancelToken, Progress
from ..storage import write_json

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
    """The fused grid, the field it lives in and what was done to get them."""

    grid: object
    field: object
    config: object
    notes: tuple[str, ...]


def _key(ckpt, extractor_name: str, stride: int) -> dict:
    from ..features.extractors import extractor_key
    from ..field.scene_field import checkpoint_key

    return {**checkpoint_key(ckpt), **extractor_key(extractor_name), "extractor": extractor_name,
            "stride": int(stride), "version": 1}


def scene_features(scene, extractor, extractor_name: str, stride: int, preset_name: str = "fast",
                   iterations: int | None = None, progress: Progress | None = None,
                   cancel: CancelToken | None = None) -> SceneFeatures:
    """Load or build the scene's feature grid for ``extractor`` (see the module docstring)."""
    from ..features import fuse_features, load_feature_grid, save_feature_grid
    from ..field import frame_data_from_scene
    from ..field.scene_field import scene_field

    sf = scene_field(scene, preset_name, iterations, progress=progress, cancel=cancel)
    field, cfg, ckpt = sf.field, sf.config, sf.checkpoint
    notes = [sf.note]
    path = scene.output_dir / "features" / f"{extractor_name}.npz"
    meta = path.with_suffix(".json")
    key = _key(ckpt, extractor_name, stride)
    if path.is_file() and meta.is_file():
        try:
            same = json.loads(meta.read_text()) == key
        except (OSError, ValueError):
            same = False
        if same:
            notes.append(f"reused the feature grid {path}")
            return SceneFeatures(load_feature_grid(path), field, cfg, tuple(notes))
    data = frame_data_from_scene(scene)
    grid = fuse_features(field.cpu(), data, ExtractedMaps(scene, extractor), cfg,
                         progress=progress, cancel=cancel)
    save_feature_grid(path, grid)
    write_json(meta, key)
    notes.append(f"fused {extractor_name} features into {len(grid.rows)} voxels -> {path}")
    return SceneFeatures(grid, field, cfg, tuple(notes))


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
