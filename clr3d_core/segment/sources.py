"""Labelled voxels of a scene folder, the input of segmentation, from one of two sources.

* ``field`` — the pipeline's path: the scene's radiance field (the checkpoint under
  ``SCENE/.clr3d/field/`` when present, else fitted with a preset and saved there) and
  per-pixel labels — from the semantic masks (one-hot of each pixel's instance label, plus a
  "no label" channel: the paper's "w/ Semantic" setting) fused into the occupied voxels
  (:func:`clr3d_core.features.fuse_features`) and pooled over the field's superpoints
  (:mod:`clr3d_core.grounding.superpoints`: every voxel of a segment takes the segment's
  rendering-weighted mean scores), each node taking its argmax label — or from the ``lseg``
  pixel encoder: grounding's voxel features (fused, pooled over superpoints and refined by the
  3D context head, :mod:`clr3d_core.grounding.context_head`), each node labelled by the argmax
  against the text embeddings of the label names, with its confidence (the softmax
  probability of that label, ``Grounder.label_confidence``) in ``VoxelLabels.confidence``:
  what :mod:`.confidence` judges instances by. Either way each node carries the field's colour
  (``VoxelLabels.colours``, what :mod:`.seams` cuts rows of objects at). A node's density is
  the one-voxel alpha ``1 - exp(-sigma)`` in [0, 1], so the paper's threshold 0.5 applies.
  The semantic masks are labelled with the scene's own label names; ``lseg`` reads no ground
  truth and labels with :func:`~clr3d_core.grounding.concepts.default_vocabulary`.
* ``mesh`` — a diagnostic that measures the segmentation algorithms alone: the ground-truth
  mesh (``gt/mesh.ply`` of ``scene.json``) sampled densely on its surface and voxelised on a
  lattice of ``voxel_size`` (nodes at integer multiples of it), each node labelled by the
  ground-truth instance most of its samples belong to. Perfect voxels, perfect labels.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from ..errors import InputError, SceneError
from ..jobs import CancelToken, Progress
from .structures import VoxelLabels

log = logging.getLogger(__name__)

SOURCES = ("field", "mesh")
NO_LABEL = "<none>"


@dataclass(frozen=True)
class LabelledScene:
    """Labelled voxels of one scene.

    instance_ids : (M,) int64 ground-truth instance id per node (-1: none), known for the
        ``mesh`` source only (None otherwise).
    """

    voxels: VoxelLabels
    source: str
    instance_ids: np.ndarray | None = None
    notes: tuple[str, ...] = ()


def _labels_of(scene) -> dict[int, str]:
    labels = dict(scene.labels)
    if not labels and scene.ground_truth is not None:
        labels = scene.ground_truth.labels()
    if not labels:
        raise SceneError("no instance labels (semantic.json or scene.json) to segment with",
                         scene.root)
    return labels


def _records(scene):
    gt = scene.ground_truth
    if gt is None:
        raise SceneError("no scene.json ground truth: the 'mesh' source needs the "
                         "ground-truth mesh", scene.root)
    if gt.mesh_path is None or not gt.mesh_path.is_file():
        raise SceneError("the ground-truth mesh named in scene.json is missing",
                         gt.mesh_path or scene.root / "scene.json")
    return gt, (*gt.objects, *gt.structures)


def sample_surface(vertices: np.ndarray, faces: np.ndarray, spacing: float, seed: int = 0
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Random points on a triangle mesh, about one per ``spacing``² of area (at least one per
    face). Returns (n, 3) float64 points and (n,) int64 face index."""
    tri = vertices[faces]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    counts = np.maximum(1, np.ceil(area / spacing ** 2)).astype(np.int64)
    face = np.repeat(np.arange(len(faces)), counts)
    rng = np.random.default_rng(seed)
    u, v = rng.random(len(face)), rng.random(len(face))
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    t = tri[face]
    pts = t[:, 0] + u[:, None] * (t[:, 1] - t[:, 0]) + v[:, None] * (t[:, 2] - t[:, 0])
    return pts, face


def mesh_voxels(scene, voxel_size: float = 0.04, seed: int = 0) -> LabelledScene:
    """The ``mesh`` source: ground-truth surface voxels labelled by ground-truth instance."""
    import trimesh

    gt, records = _records(scene)
    try:
        mesh = trimesh.load(gt.mesh_path, process=False, force="mesh")
    except Exception as exc:  # noqa: BLE001 - any parse failure is a bad file
        raise SceneError(f"cannot read the ground-truth mesh ({exc})", gt.mesh_path) from exc
    verts, faces = np.asarray(mesh.vertices, np.float64), np.asarray(mesh.faces, np.int64)
    face_inst = np.full(len(faces), -1, np.int64)
    for r in records:
        if r.mesh_faces is not None:
            face_inst[r.mesh_faces[0]:r.mesh_faces[1]] = r.id
    pts, face = sample_surface(verts, faces, voxel_size / 2.0, seed)
    inst = face_inst[face]
    keep = inst >= 0
    pts, inst = pts[keep], inst[keep]
    ijk = np.rint(pts / voxel_size).astype(np.int64)
    lo = ijk.min(0)
    span = ijk.max(0) - lo + 1
    vkey = ((ijk[:, 0] - lo[0]) * span[1] + (ijk[:, 1] - lo[1])) * span[2] + (ijk[:, 2] - lo[2])
    ids = np.unique(inst)
    pair, counts = np.unique(vkey * len(ids) + np.searchsorted(ids, inst), return_counts=True)
    pv, pi = pair // len(ids), pair % len(ids)
    order = np.lexsort((-counts, pv))
    first = order[np.r_[True, pv[order][1:] != pv[order][:-1]]]
    node_v, node_inst = pv[first], ids[pi[first]]
    node_ijk = np.stack(np.unravel_index(node_v, tuple(span)), 1) + lo
    by_id = {r.id: r.label for r in records}
    names = tuple(sorted(set(by_id.values())))
    lab = np.array([names.index(by_id[int(i)]) for i in node_inst], np.int64)
    log.info("mesh source: %d voxels of %.3f m from %d surface samples", len(lab), voxel_size,
             len(pts))
    return LabelledScene(VoxelLabels(node_ijk * voxel_size, voxel_size, lab, names), "mesh",
                         node_inst.astype(np.int64))


class OneHotMaps:
    """Per-frame (h, w, C + 1) one-hot label maps from the semantic masks, built on access.

    Channel ``c < C`` is ``names[c]``; the last channel is "no label" (id 0 or unknown ids).
    """

    def __init__(self, scene, names: tuple[str, ...], labels: dict[int, str],
                 stride: int = 1) -> None:
        from ..scene import images

        self._frames = scene.frames
        self._load = images.load_semantic
        self._stride = stride
        top = max(labels) if labels else 0
        self._lut = np.full(top + 2, len(names), np.int64)
        for i, name in labels.items():
            if i > 0 and name in names:
                self._lut[i] = names.index(name)
        self._eye = np.eye(len(names) + 1, dtype=np.float32)

    def __len__(self) -> int:
        return len(self._frames)

    def __getitem__(self, i: int) -> np.ndarray:
        ids = self._load(self._frames[i])[::self._stride, ::self._stride]
        ids = np.where((ids >= 0) & (ids < len(self._lut)), ids, len(self._lut) - 1)
        return self._eye[self._lut[ids]]


def field_voxels(scene, preset_name: str = "fast", iterations: int | None = None,
                 voxel_size: float | None = None, stride: int = 1, device: str = "cpu",
                 features: str = "semantic", progress: Progress | None = None,
                 cancel: CancelToken | None = None, superpoints=None,
                 head: str | None = "default") -> LabelledScene:
    """The ``field`` source (see the module docstring).

    When the scene has no field checkpoint, one is fitted with preset ``preset_name`` (its
    ``iterations`` and ``voxel_size`` overridden when given) and saved. The fused labelled voxels
    are kept in ``SCENE/.clr3d/segment/voxels_<features>.npz`` and reused while the checkpoint
    file is unchanged. ``features`` is
    ``semantic`` (the semantic masks, subsampled by ``stride``) or ``lseg`` (the trained pixel
    encoder's features, subsampled by ``max(stride, 2)``, fused, pooled over superpoints and
    refined by the 3D context head exactly as grounding does it
    (:func:`~clr3d_core.grounding.scene_features.scene_features`), each voxel labelled by the
    argmax of its feature against the text embeddings of the default vocabulary; needs the
    shipped encoder weights).
    ``superpoints`` is the :class:`~clr3d_core.grounding.superpoints.SuperpointConfig` of the
    pooling (:func:`~clr3d_core.grounding.superpoints.superpoint_preset` of ``features`` when
    None; ``enabled=False``: per-voxel argmax). ``head``: the ``lseg`` path's context head
    (:func:`~clr3d_core.grounding.context_head.resolve_head`: ``"default"``, ``"none"`` or a
    weights path); part of the cache key.
    """
    from ..features import fuse_features
    from ..field import checkpoint_path, frame_data_from_scene
    from ..field.scene_field import scene_field
    from ..grounding.context_head import head_key, resolve_head
    from ..grounding.superpoints import field_superpoints, pooled_per_voxel, superpoint_preset

    sp_cfg = superpoints or superpoint_preset(features)
    if features not in ("semantic", "lseg"):
        raise InputError(f"unknown pixel features {features!r}; choose semantic or lseg")
    if features == "semantic" and not scene.has_semantic:
        raise SceneError("the 'field' source with semantic features needs semantic masks on "
                         "every frame", scene.root)
    labels = _labels_of(scene) if features == "semantic" else {}
    ctx_head = resolve_head(head) if features == "lseg" and sp_cfg.enabled else None
    hkey = head_key(ctx_head) if features == "lseg" else {}
    ckpt = checkpoint_path(scene.root)
    cache = scene.output_dir / "segment" / f"voxels_{features}.npz"
    cached = _read_cache(cache, ckpt, stride, features, sp_cfg, hkey)
    if cached is not None:
        from ..field.checkpoint import load_checkpoint

        field, _ = load_checkpoint(ckpt)
        return LabelledScene(_with_colours(cached, field), "field", None,
                             (f"reused the fused labels {cache}",))
    data = frame_data_from_scene(scene)
    sf = scene_field(scene, preset_name, iterations, voxel_size, device, data=data,
                     progress=progress, cancel=cancel)
    field, cfg = sf.field, sf.config
    notes = [sf.note]
    if features == "semantic":
        names = tuple(sorted(set(labels.values())))
        grid = fuse_features(field.cpu(), data, OneHotMaps(scene, names, labels, stride), cfg,
                             progress=progress, cancel=cancel)
        scores = grid.features
        if sp_cfg.enabled:
            sp = field_superpoints(field.cpu(), grid.rows, grid.features, sp_cfg)
            scores = pooled_per_voxel(grid.features, sp, grid.weight)
            notes.append(f"pooled the fused labels over {sp.count} superpoints")
        lab = scores[:, :len(names)].argmax(1).astype(np.int64)
        lab[scores.argmax(1) == len(names)] = -1
        conf = None
    else:
        grid, names, lab, conf, more = _lseg_labels(scene, stride, sp_cfg, ctx_head,
                                                    progress, cancel)
        notes += more
    sigma = field.node_sigma().reshape(-1).cpu().numpy()[grid.rows]
    density = (1.0 - np.exp(-sigma)).astype(np.float32)
    vox = VoxelLabels(grid.points(), grid.geometry.voxel_size, lab, names, density,
                      confidence=conf)
    _write_cache(cache, ckpt, stride, features, sp_cfg, vox, hkey)
    return LabelledScene(_with_colours(vox, field), "field", None, tuple(notes))


def _with_colours(vox: VoxelLabels, field) -> VoxelLabels:
    """``vox`` with ``colours``: the field's RGB at each node (zero view direction,
    :func:`~clr3d_core.grounding.superpoints.node_colours`). Not cached with the labels: it is
    a cheap lookup of the checkpoint the cache is keyed by."""
    from dataclasses import replace

    from ..grounding.superpoints import node_colours

    g = field.geometry
    ijk = np.rint((vox.points - np.asarray(g.origin)) / g.voxel_size).astype(np.int64)
    rows = np.ravel_multi_index(tuple(ijk.T), g.shape)
    rgb = np.clip(node_colours(field.cpu(), rows), 0.0, 1.0).astype(np.float32)
    return replace(vox, colours=rgb)


def lseg_scene_features(scene, stride: int = 1, superpoints=None, ctx_head=None,
                        progress: Progress | None = None, cancel: CancelToken | None = None):
    """The ``lseg`` extractor and the grounding features the ``lseg`` labels of
    :func:`field_voxels` come from, with its settings: pixel features at stride
    ``max(stride, 2)`` fused into the scene's field, pooled over ``superpoints`` (the ``lseg``
    :func:`~clr3d_core.grounding.superpoints.superpoint_preset` when None) and refined by
    ``ctx_head`` (a :class:`~clr3d_core.grounding.context_head.ContextHead` or None)
    (:func:`~clr3d_core.grounding.scene_features.scene_features`, cached). Returns
    (extractor, SceneFeatures)."""
    from ..features.lseg import LsegExtractor
    from ..grounding.scene_features import scene_features
    from ..grounding.superpoints import superpoint_preset

    stride = max(stride, 2)
    ext = LsegExtractor(stride=stride)
    sf = scene_features(scene, ext, "lseg", stride, progress=progress, cancel=cancel,
                        superpoints=superpoints or superpoint_preset("lseg"),
                        head=ctx_head.path if ctx_head is not None else "none")
    return ext, sf


def _lseg_labels(scene, stride: int, sp_cfg, ctx_head, progress, cancel):
    """The ``lseg`` labels: grounding's grid (:func:`lseg_scene_features`), each voxel's argmax
    against the default vocabulary and its confidence (``Grounder.label_confidence``). Returns
    (grid, names, (M,) int64 labels, (M,) float32 confidences, notes)."""
    from ..grounding.concepts import Grounder, default_vocabulary

    names = default_vocabulary()
    ext, sf = lseg_scene_features(scene, stride, sp_cfg, ctx_head, progress, cancel)
    grounder = Grounder(sf.grid.features, ext.text_embeddings, names)
    return (sf.grid, names, grounder.label_voxels(), grounder.label_confidence(),
            list(sf.notes[1:]))


def _cache_key(ckpt, stride: int, features: str, sp_cfg, head: dict | None = None) -> dict:
    from ..features.extractors import extractor_key
    from ..features.fusion import FusionConfig
    from ..field.scene_field import checkpoint_key

    return {**checkpoint_key(ckpt), **extractor_key(features), "stride": int(stride),
            "superpoints": sp_cfg.key(), **(head or {}), "fusion": FusionConfig().key(),
            "version": 5 if features == "lseg" else 3}


def _write_cache(path, ckpt, stride: int, features: str, sp_cfg, vox: VoxelLabels,
                 head: dict | None = None) -> None:
    """Keep the fused labelled voxels beside the field (valid while the checkpoint is)."""
    from ..storage import json_array, write_npz

    meta = {"key": _cache_key(ckpt, stride, features, sp_cfg, head),
            "label_names": list(vox.label_names), "voxel_size": vox.voxel_size}
    extra = {} if vox.confidence is None else {"confidence": vox.confidence}
    write_npz(path, meta=json_array(meta), points=vox.points,
              labels=vox.labels, density=vox.density, **extra)


def _read_cache(path, ckpt, stride: int, features: str, sp_cfg,
                head: dict | None = None) -> VoxelLabels | None:
    """The cached labelled voxels of :func:`_write_cache`, or None when missing or stale."""
    from ..storage import array_json

    if not path.is_file() or not ckpt.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = array_json(z["meta"])
            if meta.get("key") != _cache_key(ckpt, stride, features, sp_cfg, head):
                return None
            conf = z["confidence"] if "confidence" in z.files else None
            return VoxelLabels(z["points"], float(meta["voxel_size"]),
                               z["labels"].astype(np.int64), tuple(meta["label_names"]),
                               z["density"], confidence=conf)
    except (OSError, ValueError, KeyError, InputError) as exc:
        log.warning("ignoring an unreadable label cache %s (%s)", path, exc)
        return None


def scene_voxels(scene, source: str, voxel_size: float = 0.04, **field_options) -> LabelledScene:
    """Labelled voxels of ``scene`` from ``source`` ("field" or "mesh")."""
    if source == "mesh":
        return mesh_voxels(scene, voxel_size)
    if source == "field":
        return field_voxels(scene, **field_options)
    raise InputError(f"unknown label source {source!r}; choose one of {', '.join(SOURCES)}")
