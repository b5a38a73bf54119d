"""Prepare a scene for questions: field -> fused voxel labels -> instances and rooms -> mesh.

:func:`prepare_scene` runs the stages once and caches the result
(:mod:`clr3d_core.prepare.store`); a second call on an unchanged scene only reads the cache.

* **voxels**: the scene's field (fitted with a preset when it has no checkpoint) with per-pixel
  labels fused into its occupied voxels (:func:`clr3d_core.segment.sources.field_voxels`): the
  ``lseg`` pixel encoder's labels over the default vocabulary, or the semantic masks
  (``semantic``, the paper's "w/ Semantic" oracle);
* **instances and rooms**: :func:`clr3d_core.segment.segment` (the size-prior default method,
  with the shipped size prior :func:`~clr3d_core.segment.prior.default_prior`, or the paper's
  DBSCAN); room types are inferred from their objects (:mod:`.rooms`, :mod:`.room_types`);
  instance boxes are the voxel extents with the top face read where nothing rests on the
  instance (:mod:`.boxes`), so that labels bleeding across a contact do not lift a support's
  top, and a category with a top surface, or as flat as a rug (:func:`flat_categories`),
  knows the height most of its columns end at, for the contact relations (a rug's box ends
  there too); a category as thin as a picture (:func:`thin_categories`) has a box one cell
  deep;
  with ``lseg`` labels, an object standing on such a support but read under the support's
  label (a cup on a coffee table read as "coffee table"), or under no instance at all (its few
  voxels labelled "bowl" dropped as noise), becomes an instance of its own when it rises above
  the support's surface apart from every other instance (:mod:`.resting`), and
  each instance gets its likeness to every label (:mod:`.likeness`);
* **mesh**: the field's iso-surface where the depth frames saw a surface
  (:func:`clr3d_core.field.extract_mesh` with the seen mask), each vertex given the concept,
  instance and room of the nearest labelled voxel within ``1.5`` voxels (a vertex farther from
  every labelled voxel keeps -1); a vertex's room is the floor-plan room under it.
"""

from __future__ import annotations

import logging
from dataclasses import replace

import numpy as np

from ..datagen.catalog import categories_for, top_surface_categories
from ..errors import InputError
from ..jobs import CancelToken, Progress, check
from ..reason.sceneview import Instance, Room
from .boxes import instance_boxes, surface_heights
from .likeness import instance_likeness, lseg_probabilities
from .resting import RestingConfig, resting_label, resting_pieces
from .room_types import shipped_model
from .rooms import GENERIC_ROOM, infer_room_types
from .store import FEATURES, load_prepared, save_prepared
from .structures import LabelledMesh, PreparedScene

log = logging.getLogger(__name__)

# A mesh vertex takes the labels of the nearest labelled voxel within this many voxel sizes.
VERTEX_LABEL_RADIUS = 1.5


def prepare_scene(scene, features: str = "lseg", method: str = "default", preset: str = "fast",
                  iterations: int | None = None, voxel_size: float | None = None,
                  force: bool = False,
                  progress: Progress | None = None,
                  cancel: CancelToken | None = None) -> PreparedScene:
    """The scene ready for questions, rendering and export (see the module docstring).

    Parameters
    ----------
    scene : a loaded scene folder (:func:`clr3d_core.scene.load_scene`).
    features : "lseg" (default, no ground truth read) or "semantic" (needs semantic masks).
    method : instance method, "default" or "dbscan".
    preset, iterations, voxel_size : field preset (and optional step count and voxel size,
        metres) used when the scene has no field checkpoint yet.
    force : rebuild even when a valid cache exists (the field checkpoint is kept).
    """
    from ..segment import METHODS, SegmentConfig, segment
    from ..segment.prior import default_prior
    from ..segment.sources import field_voxels

    if features not in FEATURES:
        raise InputError(f"unknown pixel features {features!r}; choose {' or '.join(FEATURES)}")
    if method not in METHODS:
        raise InputError(f"unknown instance method {method!r}; choose one of "
                         f"{', '.join(METHODS)}")
    if not force:
        cached = load_prepared(scene.root, features, method)
        if cached is not None:
            return cached
    ls = field_voxels(scene, preset, iterations, voxel_size, features=features,
                      progress=progress, cancel=cancel)
    check(cancel)
    vox = ls.voxels
    prior = default_prior()
    seg = segment(vox, SegmentConfig(method=method), prior, cancel=cancel)
    node_instance = np.full(vox.n, -1, np.int64)
    for inst in seg.instances:
        node_instance[inst.nodes] = inst.id
    tops = top_surface_categories()
    supports = [i.id for i in seg.instances if i.label in tops]
    members = {i.id: (i.label, i.room, i.nodes) for i in seg.instances}
    cell_prior = prior.at_voxel(vox.voxel_size)
    probs = lseg_probabilities(scene, vox.points, vox.label_names) if features == "lseg" else None
    if probs is not None:
        vox = _split_resting(vox, probs, node_instance, members, supports, cell_prior)
    flat = flat_categories(cell_prior, vox.voxel_size)
    flats = [i.id for i in seg.instances if i.label in flat]
    boxes = instance_boxes(vox.points, node_instance, vox.voxel_size)
    surface = surface_heights(vox.points, node_instance, vox.voxel_size, supports + flats)
    boxes.update(flat_boxes(boxes, surface, flats))
    thin = thin_categories(cell_prior, vox.voxel_size)
    boxes.update(thin_boxes(boxes, [k for k, m in members.items() if m[0] in thin],
                            vox.voxel_size))
    seg_boxes = {i.id: (i.box_min, i.box_max) for i in seg.instances}
    instances = tuple(Instance(k, label, room, *boxes.get(k, seg_boxes.get(k)),
                               vox.points[nodes], surface.get(k))
                      for k, (label, room, nodes) in sorted(members.items()))
    types = infer_room_types([[i.label for i in instances if i.room == r.id]
                              for r in seg.rooms], shipped_model())
    rooms = tuple(Room(r.id, t, tuple((float(x), float(y)) for x, y in r.polygon))
                  for r, t in zip(seg.rooms, types))
    check(cancel)
    mesh = _labelled_mesh(scene, vox, node_instance, seg.plan)
    notes = (*ls.notes, f"{len(instances)} instances ({method}), {len(rooms)} rooms "
                        f"({', '.join(r.type for r in rooms) or 'none'}), mesh of "
                        f"{mesh.n_faces} faces")
    likeness = (instance_likeness(probs, node_instance, len(instances))
                if probs is not None else None)
    prepared = PreparedScene(scene.root, features, method, vox.points, vox.voxel_size,
                             vox.labels, vox.label_names, node_instance, instances, rooms, mesh,
                             notes, likeness)
    save_prepared(prepared)
    log.info("prepared %s: %s", scene.root, notes[-1])
    return prepared


def flat_categories(prior, voxel_size: float) -> frozenset[str]:
    """Categories at most one lattice level tall in ``prior`` (a
    :class:`~clr3d_core.segment.prior.SizePrior` on the voxels' lattice): a rug. What stands on
    one stands at its top, but its fused label bleeds up into the furniture on it (a rug's box
    top at 0.1-0.4 m), so, like a support's, its top for the contact relations is its surface
    (:func:`~.boxes.surface_heights`), and its box ends there (:func:`flat_boxes`)."""
    return frozenset(label for label in prior.tallest
                     if (prior.tall(label) or np.inf) <= 1.5 * voxel_size)


def flat_boxes(boxes: dict, surface: dict[int, float], ids) -> dict:
    """The boxes (id -> (min xyz, max xyz)) of the flat instances ``ids`` (:func:`flat_categories`)
    ending at their ``surface`` height: what rises above a rug's surface under its label is
    bleed, so it does not count in the rug's size or distances either."""
    return {k: (boxes[k][0], (*boxes[k][1][:2], min(boxes[k][1][2], surface[k])))
            for k in ids if k in boxes and k in surface}


def thin_categories(prior, voxel_size: float) -> frozenset[str]:
    """Categories at most two lattice cells deep in ``prior`` (median footprint over median long
    side, on the voxels' lattice): a picture, a mirror, a wall clock, a book. A field's surface is
    a few voxels thick, so such an object's box comes out two or three times as deep as the
    object, and its volume (what "larger" and "smaller" compare) as much too large: a picture
    larger than the trash can under it. Their boxes are made one cell deep where that depth is
    horizontal (:func:`thin_boxes`)."""
    return frozenset(label for label, side in prior.side.items()
                     if prior.knows(label) and prior.median[label] <= 2.0 * voxel_size * side)


def thin_boxes(boxes: dict, ids, voxel_size: float) -> dict:
    """The boxes (id -> (min xyz, max xyz)) of the thin instances ``ids``
    (:func:`thin_categories`) whose thinnest side is horizontal (a picture on a wall, a book
    standing on a shelf), that side cut to at most ``voxel_size`` about its centre; a box
    thinnest in height (a book lying flat) is left as it is, its bottom where it rests."""
    out = {}
    for k in ids:
        if k not in boxes:
            continue
        lo, hi = np.asarray(boxes[k][0], float), np.asarray(boxes[k][1], float)
        axis = int(np.argmin(hi - lo))
        if axis == 2:
            continue
        mid, half = (lo[axis] + hi[axis]) / 2.0, min(hi[axis] - lo[axis], voxel_size) / 2.0
        lo[axis], hi[axis] = mid - half, mid + half
        out[k] = (tuple(float(v) for v in lo), tuple(float(v) for v in hi))
    return out


def _split_resting(vox, probs: np.ndarray, node_instance: np.ndarray, members: dict,
                   supports: list[int], prior, cfg: RestingConfig | None = None):
    """Make each piece of a support that is an object standing on it an instance of its own
    (:mod:`.resting`; with ``cfg.loose`` the voxels of no instance labelled with a category that
    stands on furniture may join it), labelled by ``probs`` (M, K) over the categories that stand
    on furniture (and, with ``cfg.fit_height``, are that tall in ``prior``, a
    :class:`~clr3d_core.segment.prior.SizePrior` on the voxels' lattice).
    Updates ``node_instance`` (M,) and ``members`` (id -> (label, room, (n,) nodes)) in place;
    returns the voxels with the pieces' nodes relabelled."""
    from ..segment.prior import vertical_extent

    cfg = cfg or RestingConfig()
    labels = vox.labels.copy()
    surface = surface_heights(vox.points, node_instance, vox.voxel_size, supports)
    on_top = categories_for("surface")
    loose = (np.isin(vox.labels, [k for k, n in enumerate(vox.label_names) if n in on_top])
             if cfg.loose else None)
    for sid, nodes in resting_pieces(vox.points, node_instance, vox.voxel_size, surface, cfg,
                                     loose):
        height = vertical_extent(vox.points[nodes], vox.voxel_size) if cfg.fit_height else None
        k = resting_label(probs[nodes], vox.label_names, on_top, height, prior)
        if k < 0:
            continue
        label, room, own = members[sid]
        new = len(members)
        members[sid] = (label, room, np.setdiff1d(own, nodes))
        members[new] = (vox.label_names[k], room, nodes)
        node_instance[nodes], labels[nodes] = new, k
        log.info("an object on %s %d, read under its label, is %s %d (%d voxels)", label, sid,
                 vox.label_names[k], new, len(nodes))
    return replace(vox, labels=labels)


def _labelled_mesh(scene, vox, node_instance: np.ndarray, plan) -> LabelledMesh:
    """The field's seen iso-surface with per-vertex labels of the nearest labelled voxel."""
    from scipy.spatial import cKDTree

    from ..field import checkpoint_path, extract_mesh, frame_data_from_scene, load_checkpoint
    from ..field.seen import seen_surface_mask

    field, _ = load_checkpoint(checkpoint_path(scene.root), "cpu")
    data = frame_data_from_scene(scene)
    seen = seen_surface_mask(field.geometry, data) if data.depth is not None else None
    part = extract_mesh(field, seen=seen)
    verts = part.vertices
    concept = np.full(len(verts), -1, np.int64)
    instance = np.full(len(verts), -1, np.int64)
    labelled = vox.labels >= 0
    if len(verts) and labelled.any():
        tree = cKDTree(vox.points[labelled])
        dist, idx = tree.query(verts, distance_upper_bound=VERTEX_LABEL_RADIUS * vox.voxel_size)
        near = np.isfinite(dist)
        rows = np.flatnonzero(labelled)[idx[near]]
        concept[near] = vox.labels[rows]
        instance[near] = node_instance[rows]
    room = (plan.room_at(verts[:, :2]).astype(np.int64) if plan is not None and len(verts)
            else np.full(len(verts), -1, np.int64))
    colors = np.clip(np.rint(part.colors * 255.0), 0, 255).astype(np.uint8)
    return LabelledMesh(verts, part.faces, colors, concept, instance, room, vox.label_names)


def describe_rooms(prepared: PreparedScene) -> str:
    """One line per room: id, type and the labels of its instances."""
    lines = []
    for r in prepared.rooms:
        labels = sorted(i.label for i in prepared.instances if i.room == r.id)
        kind = r.type if r.type != GENERIC_ROOM else "room (type unknown)"
        lines.append(f"room {r.id}: {kind}: {', '.join(labels) or 'no objects'}")
    return "\n".join(lines)
