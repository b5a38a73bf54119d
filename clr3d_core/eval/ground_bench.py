"""``clr3d bench ground DATASET [DATASET ...]``: concept grounding on held-out scenes.

For every scene of ``--split`` (default test) of the datasets made by ``clr3d dataset`` (several
are scored as one set of scenes: the figures below sum over all their scenes): the
scene's field (its checkpoint, or fitted with ``--preset``: ``fast`` by default, 4 cm voxels;
``quality``, 2.5 cm; ``--iterations`` cuts the preset's steps) and the per-pixel features of
``--features`` fused into it (:func:`clr3d_core.grounding.scene_features.scene_features`) and
pooled over the field's superpoints (``--pooling superpoints``, the default; ``voxel``: the
per-voxel fused features) and, for ``lseg``, refined by the 3D context head (``--head``:
:mod:`clr3d_core.grounding.context_head`), then :class:`clr3d_core.grounding.Grounder` over the
default vocabulary (the generator's categories and the structure classes).

Figures (JSON keys):

* ``miou_2d``: mean over labels of the IoU of the per-pixel argmax against the semantic masks,
  over every ``--every``-th frame (confusion summed over scenes); ``pixel_accuracy_2d`` too.
* ``miou_3d``: mean over labels of the voxel IoU: each fused voxel within 1.5 voxels of the
  ground-truth surface (the ground-truth mesh voxelised at the field's voxel size) takes the label
  of the nearest ground-truth voxel; its prediction is its argmax label. ``per_category_3d``.
* ``miou_3d_interior``: the same over the voxels whose ground-truth neighbours (within 1.8
  voxels) all share their label — a diagnostic: a 4 cm voxel on the boundary of two objects
  (a clock on a wall, a cup on a table) holds the pixels of both, so boundary voxels bound what
  any labelling of these voxels can reach; ``boundary_share_3d`` is their share of the voxels.
* ``miou_3d_seen``: ``miou_3d`` with the truth taken from the *seen* ground-truth surface only:
  the ground-truth voxels that some frame's depth map shows (:func:`_seen_surface`). The
  mesh also holds surfaces no camera saw (a cup's base on the table, the back of a picture on
  the wall, the wall behind a dresser); no pixel carries their label, yet when every surface
  counts, a voxel next to one takes its label. ``unseen_truth_share_3d``: share of the scored voxels whose
  nearest ground-truth voxel was seen by no frame. ``per_category_3d_seen`` too; None when a
  scene has no depth. (``miou_3d`` stays the figure the issue's targets were set on.)
  The truth lattice is ``round(x / voxel)``, not the field's own (whose origin is off it by up
  to half a voxel): voxelising the mesh on the field's lattice, each node taking the label of
  the surface inside its cell, was measured and scores lower (``semantic``, ``t_sr`` test,
  ``fast``: 0.889 -> 0.881, boundary share 12.5 -> 13.9 %). Scoring the other way round, each
  ground-truth voxel taking the label of the nearest fused voxel (within 1.5 voxels, else none),
  is no closer to the 0.95 target either: 0.764 over every ground-truth voxel (unseen ones
  count as misses: wall 0.44), 0.889 over the seen ones (twentieth session, same split). Nor is
  the field's fit: the ``fast`` preset's own 500 steps instead of ``--iterations 200`` give the
  same 0.889 (boundary share 12.8 %). What the ``semantic`` voxels could reach here was
  bounded (twenty-first session, scratch ``/tmp/s21/nearsurf.py``, ``t_sr`` train, eleven
  rooms, ``fast``, ``--iterations 200``): labelling every fused voxel with the label of the
  nearest back-projected pixel of any frame (depth and masks, every 2nd pixel) instead of the
  argmax of its fused feature gives 0.894 -> 0.911; with the truth taken from the nearest point
  of the ground-truth mesh itself (sampled every 5 mm) rather than of its 4 cm voxels, 0.906 ->
  0.944. So at 4 cm no labelling of these voxels from what the frames saw reaches 0.95; the
  ``quality`` preset's 2.5 cm voxels give 0.925 (``fast`` 0.889) on the six held-out rooms of
  the lseg encoder's data (boundary share 9.7 -> 5.5 %).
* ``synonym_top1``: for each (label, synonym) pair of :data:`clr3d_core.features.synonyms.SYNONYMS`
  whose label a scene holds, the synonym is grounded as a typed concept (FILTER(synonym), the
  label itself stays in the vocabulary) and the pair counts as right when the most common
  ground-truth category of the selected voxels is the label; fraction over all pairs.
* ``synonym_top1_swap``: LSeg's harder feature-space test: whether the mean feature of the
  label's voxels scores highest against the synonym once the synonym *replaces* the label in the
  vocabulary (the label's text no longer helps).
* ``ms_per_concept``: median time of grounding one typed concept (the synonyms: text embedding
  plus scoring every voxel) on a prepared scene.
* ``per_scene``: each scene's dataset, voxel size, where its field came from, the seconds spent
  loading or fitting the field and building the grounding features, and its voxel counts;
  ``peak_rss_mb``: the process's peak resident memory.
"""

from __future__ import annotations

import argparse
import logging
import time
from pathlib import Path
from typing import Any

import numpy as np

from .registry import Benchmark, register

log = logging.getLogger(__name__)


def _add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("dataset", nargs="+",
                        help="dataset folder made by 'clr3d dataset' (splits.json); several are "
                             "scored together, their scenes' confusions summed (a few held-out "
                             "rooms leave a category's IoU to one or two objects)")
    parser.add_argument("--split", default="test", choices=("train", "val", "test"),
                        help="scenes to score (default test)")
    parser.add_argument("--features", default="lseg", choices=("lseg", "semantic"),
                        help="pixel features (default lseg; semantic reads the ground truth)")
    parser.add_argument("--stride", type=int, default=2, help="pixel-feature stride")
    parser.add_argument("--every", type=int, default=2, help="2D scores on every n-th frame")
    parser.add_argument("--preset", default="fast", choices=("fast", "quality"),
                        help="field preset for scenes without a field (default fast: 4 cm "
                             "voxels; quality: 2.5 cm); a scene's existing field is reused "
                             "whatever its preset")
    parser.add_argument("--iterations", type=int, default=None,
                        help="override the preset's optimisation steps for scenes without a "
                             "field")
    parser.add_argument("--threads", type=int, default=None, metavar="N",
                        help="CPU threads of torch and of numpy's BLAS (default: their "
                             "choice)")
    parser.add_argument("--max-scenes", type=int, default=0,
                        help="score only the first N scenes of the split of each dataset "
                             "(0: all)")
    parser.add_argument("--pooling", default="superpoints", choices=("superpoints", "voxel"),
                        help="3D labels from features pooled over superpoints (default) or "
                             "per voxel")
    parser.add_argument("--head", default="default", metavar="default|none|WEIGHTS",
                        help="3D context head refining pooled lseg features: 'default' the "
                             "shipped weights when present, 'none' the pooled features (the "
                             "ablation), or a .pt weights path (a head applies the "
                             "small-object guard its .json records)")


def _gt_voxel_labels(scene, points: np.ndarray, voxel: float, vocab: list[str]) -> np.ndarray:
    """(M,) vocabulary index of the nearest ground-truth surface voxel, -1 beyond 1.5 voxels.

    points : (M, 3) float64 world-frame voxel centres; voxel : lattice spacing, metres.
    """
    gt, idx = _truth_voxels(scene, voxel, vocab)
    return _nearest_labels(gt.points, idx, points, voxel)[0]


def _truth_voxels(scene, voxel: float, vocab: list[str]):
    """The ground-truth mesh voxelised at ``voxel`` (``VoxelLabels`` on the lattice
    ``round(x / voxel)``) and (n,) int64 vocabulary index of each voxel's label (-1: none)."""
    from ..segment.sources import mesh_voxels

    gt = mesh_voxels(scene, voxel).voxels
    names = [gt.label_names[i] for i in gt.labels]
    return gt, np.array([vocab.index(n) if n in vocab else -1 for n in names], np.int64)


def _nearest_labels(gt_points: np.ndarray, gt_index: np.ndarray, points: np.ndarray,
                    voxel: float) -> tuple[np.ndarray, np.ndarray]:
    """(M,) label of the nearest of ``gt_points`` (n, 3) for each of ``points`` (M, 3), -1
    beyond 1.5 voxels (or when there is no ground-truth voxel), and (M,) its index."""
    from scipy.spatial import cKDTree

    if len(gt_points) == 0:
        return np.full(len(points), -1, np.int64), np.zeros(len(points), np.int64)
    dist, near = cKDTree(gt_points).query(points, k=1)
    out = gt_index[near]
    out[dist > 1.5 * voxel] = -1
    return out, near


def _seen_surface(scene, gt_points: np.ndarray, voxel: float) -> np.ndarray | None:
    """(n,) bool: some frame saw the ground-truth surface voxel centred at ``gt_points`` (n, 3)
    (world frame, metres): it projects into the frame's image, in front of the camera, at a
    camera depth within half the voxel's diagonal plus half a pixel's footprint (depth / focal)
    of the depth map there (nearest pixel), i.e. nothing nearer hides it and the capture found a
    surface there. A hidden surface closer than that to a seen one (a cup's base on a table)
    cannot be told from it and counts as seen.
    The shadow-map test: unlike the voxels that back-projected pixels fall in, it does not
    depend on how densely the pixels sample a surface. None when no frame has depth. The
    frames' depth is the ground-truth render (generated scenes); lens distortion is ignored."""
    from ..scene.images import load_depth

    pts = np.asarray(gt_points, np.float64).reshape(-1, 3)
    seen, any_depth = np.zeros(len(pts), bool), False
    for frame in scene.frames:
        if frame.depth_path is None or frame.c2w is None:
            continue
        any_depth = True
        depth, k = load_depth(frame), frame.intrinsics
        r, t = frame.c2w[:3, :3], frame.c2w[:3, 3]
        cam = (pts - t) @ r  # (n, 3) camera frame: R.T @ (X - t) for every row
        z = cam[:, 2]
        front = z > 1e-6
        zs = np.where(front, z, 1.0)
        u = np.rint(cam[:, 0] / zs * k.fx + k.cx).astype(np.int64)
        v = np.rint(cam[:, 1] / zs * k.fy + k.cy).astype(np.int64)
        inside = front & (u >= 0) & (u < depth.shape[1]) & (v >= 0) & (v < depth.shape[0])
        d = np.zeros(len(pts))
        d[inside] = depth[v[inside], u[inside]]
        tol = 0.5 * np.sqrt(3.0) * voxel + 0.5 * zs / min(k.fx, k.fy)
        seen |= inside & (d > 0) & (np.abs(z - d) <= tol)
    return seen if any_depth else None


def _boundary(points: np.ndarray, truth: np.ndarray, voxel: float) -> np.ndarray:
    """(M,) bool: some labelled voxel within 1.8 voxels of the voxel has another label."""
    from scipy.sparse import coo_matrix
    from scipy.spatial import cKDTree

    pairs = cKDTree(points).query_pairs(1.8 * voxel, output_type="ndarray")
    a, b = pairs[:, 0], pairs[:, 1]
    diff = (truth[a] != truth[b]) & (truth[a] >= 0) & (truth[b] >= 0)
    hit = coo_matrix((np.ones(int(diff.sum())), (a[diff], b[diff])),
                     shape=(len(points), len(points))).tocsr()
    return (np.asarray(hit.sum(0)).reshape(-1) + np.asarray(hit.sum(1)).reshape(-1)) > 0


def run(args: argparse.Namespace) -> dict[str, Any]:
    """Score the split (see the module docstring). ``--threads`` limits torch and the BLAS
    behind numpy: on a loaded machine (load average 7) a multi-threaded BLAS product of one
    concept against 2,500 segment features took 15-30 ms where one thread took 0.2 ms."""
    from threadpoolctl import threadpool_limits

    from ..errors import InputError

    if args.threads is not None:
        import torch

        if args.threads < 1:
            raise InputError(f"--threads must be >= 1, got {args.threads}")
        torch.set_num_threads(args.threads)
    with threadpool_limits(limits=args.threads):
        return _score(args)


def _score(args: argparse.Namespace) -> dict[str, Any]:
    from ..cli.cmd_fit import peak_rss_mb
    from ..errors import InputError
    from ..features.extractors import get_extractor
    from ..features.labelled_frames import IGNORE, dataset_scene_dirs, scene_frames
    from ..features.segmentation_scores import confusion, label_map, scores_from_confusion
    from ..features.synonyms import synonym_top1
    from ..field.scene_field import scene_field
    from ..grounding import Grounder, default_vocabulary
    from ..grounding.scene_features import scene_features
    from ..grounding.superpoints import SuperpointConfig, superpoint_preset
    from ..scene import load_scene

    if args.every < 1:
        raise InputError(f"--every must be at least 1, got {args.every}")
    scenes = []
    for dataset in args.dataset:
        in_split = dataset_scene_dirs(dataset, (args.split,))
        if not in_split:
            raise InputError(f"split {args.split!r} has no scene", Path(dataset))
        scenes += in_split[:args.max_scenes] if args.max_scenes else in_split
    ext = get_extractor(args.features, stride=args.stride)
    vocab = list(default_vocabulary())
    k = len(vocab)
    text = ext.text_embeddings(vocab)
    conf2, conf3 = np.zeros((k, k), np.int64), np.zeros((k, k), np.int64)
    conf3_inner, conf3_seen = np.zeros((k, k), np.int64), np.zeros((k, k), np.int64)
    boundary_voxels = labelled_voxels = segments = unseen_truth = 0
    every_scene_seen = True
    sp_cfg = (superpoint_preset(args.features) if args.pooling == "superpoints"
              else SuperpointConfig(enabled=False))
    syn_results, times, head, per_scene = [], [], None, []
    t_start = time.perf_counter()
    for path in scenes:
        scene = load_scene(path)
        if scene.ground_truth is None:
            raise InputError("the scene has no scene.json ground truth to score against", path)
        for lf, frame in zip(scene_frames(path, args.every), scene.frames[::args.every]):
            feats = ext.extract(lf.image, frame, scene)
            pred = label_map(feats, text, lf.image.shape[:2])
            conf2 += confusion(pred, lf.label_index(vocab), k)
        t_field = time.perf_counter()
        field_note = scene_field(scene, args.preset, args.iterations).note
        t_features = time.perf_counter()
        sf = scene_features(scene, ext, args.features, args.stride, preset_name=args.preset,
                            iterations=args.iterations, superpoints=sp_cfg, head=args.head)
        t_done = time.perf_counter()
        g = Grounder(sf.grid.features, ext.text_embeddings, vocab)
        points, voxel = sf.grid.points(), sf.grid.geometry.voxel_size
        gt, gt_index = _truth_voxels(scene, voxel, vocab)
        truth, near = _nearest_labels(gt.points, gt_index, points, voxel)
        pred3 = g.label_voxels()
        keep = (truth != IGNORE) & (pred3 >= 0)
        conf3 += confusion(pred3[keep], truth[keep], k)
        seen = _seen_surface(scene, gt.points, voxel)
        every_scene_seen &= seen is not None
        if seen is not None:
            truth_seen = _nearest_labels(gt.points[seen], gt_index[seen], points, voxel)[0]
            keep_seen = (truth_seen != IGNORE) & (pred3 >= 0)
            conf3_seen += confusion(pred3[keep_seen], truth_seen[keep_seen], k)
            unseen_truth += int((keep & ~seen[near]).sum())
        inner = keep & ~_boundary(points, truth, voxel)
        conf3_inner += confusion(pred3[inner], truth[inner], k)
        boundary_voxels += int((keep & ~inner).sum())
        labelled_voxels += int(keep.sum())
        segments += sf.superpoints.count if sf.superpoints is not None else len(points)
        head = (sf.head or {}).get("context_head")
        pooled = {}
        for i in np.unique(truth[keep]):
            m = sf.fused.features[truth == i].mean(0)
            if np.linalg.norm(m) > 0:
                pooled[vocab[i]] = m / np.linalg.norm(m)
        syn = synonym_top1(pooled, vocab, ext.text_embeddings)
        for r in syn["results"]:
            t0 = time.perf_counter()
            grounded = g.ground(r["synonym"])
            times.append((time.perf_counter() - t0) * 1000.0)
            found = truth[grounded.selected & (truth != IGNORE)]
            best = vocab[int(np.bincount(found, minlength=k).argmax())] if len(found) else ""
            syn_results.append({**r, "scene": path.name, "swap_top1": r["top1"],
                                "top1": best == r["label"], "grounded": best or "nothing"})
        per_scene.append({"scene": path.name, "dataset": str(path.parent.parent),
                          "voxel_m": float(voxel), "field": field_note,
                          "field_seconds": round(t_features - t_field, 1),
                          "features_seconds": round(t_done - t_features, 1),
                          "voxels": int(len(points)), "labelled_voxels": int(keep.sum())})
        log.info("%s: %d voxels, %d synonym pairs", path.name, len(sf.grid.rows), syn["pairs"])
    s2 = scores_from_confusion(conf2, vocab)
    s3 = scores_from_confusion(conf3, vocab)
    s3_inner = scores_from_confusion(conf3_inner, vocab)
    s3_seen = scores_from_confusion(conf3_seen, vocab) if every_scene_seen else None
    right = sum(r["top1"] for r in syn_results)
    return {"features": args.features, "split": args.split, "scenes": len(scenes),
            "miou_2d": s2.miou, "pixel_accuracy_2d": s2.pixel_accuracy,
            "miou_3d": s3.miou, "voxel_accuracy_3d": s3.pixel_accuracy,
            "per_category_3d": s3.per_category,
            "miou_3d_interior": s3_inner.miou,
            "boundary_share_3d": boundary_voxels / labelled_voxels if labelled_voxels else 0.0,
            "miou_3d_seen": s3_seen.miou if s3_seen else None,
            "per_category_3d_seen": s3_seen.per_category if s3_seen else None,
            "unseen_truth_share_3d": unseen_truth / labelled_voxels if labelled_voxels else 0.0,
            "pooling": args.pooling, "segments": segments, "head": head,
            "synonym_top1": right / len(syn_results) if syn_results else 0.0,
            "synonym_top1_swap": (sum(r["swap_top1"] for r in syn_results) / len(syn_results)
                                  if syn_results else 0.0),
            "synonym_pairs": len(syn_results),
            "synonym_misses": [f"{r['synonym']}->{r['grounded']}" for r in syn_results
                               if not r["top1"]],
            "ms_per_concept": float(np.median(times)) if times else None,
            "preset": args.preset, "per_scene": per_scene, "peak_rss_mb": peak_rss_mb(),
            "seconds": round(time.perf_counter() - t_start, 1)}


def describe(r: dict[str, Any]) -> str:
    per = ", ".join(f"{k} {v:.2f}" for k, v in sorted(r["per_category_3d"].items(),
                                                     key=lambda kv: -kv[1]))
    ms = r["ms_per_concept"]
    seen = "n/a (no depth)" if r["miou_3d_seen"] is None else f"{r['miou_3d_seen']:.3f}"
    fields = ", ".join(f"{s['scene']} {100 * s['voxel_m']:.1f} cm ({s['field_seconds']:.0f} s "
                       f"field, {s['features_seconds']:.0f} s features)" for s in r["per_scene"])
    return (f"ground, {r['features']} features, {r['scenes']} {r['split']} scenes "
            f"({r['seconds']:.0f} s)\n"
            f"  2D mIoU {r['miou_2d']:.3f} (pixel accuracy {r['pixel_accuracy_2d']:.3f})\n"
            f"  3D mIoU {r['miou_3d']:.3f} (voxel accuracy {r['voxel_accuracy_3d']:.3f}; "
            f"{r['pooling']} pooling, {r['segments']} segments; context head "
            f"{r.get('head') or 'none'})\n"
            f"  3D mIoU off object boundaries {r['miou_3d_interior']:.3f} (boundary voxels: "
            f"{100 * r['boundary_share_3d']:.1f}%)\n"
            f"  3D mIoU against the seen surfaces {seen} (the nearest surface of "
            f"{100 * r['unseen_truth_share_3d']:.1f}% of the voxels was seen by no frame)\n"
            f"  synonym top-1 {r['synonym_top1']:.2f} over {r['synonym_pairs']} pairs "
            f"(label swapped out of the vocabulary: {r['synonym_top1_swap']:.2f})\n"
            f"  {'n/a' if ms is None else f'{ms:.1f}'} ms per typed concept (median)\n"
            f"  3D IoU per category: {per}\n"
            f"  fields: {fields}; peak memory {r['peak_rss_mb']} MiB")


register(Benchmark(name="ground", help="concept grounding: 2D / 3D mIoU and synonym top-1 on "
                                       "held-out scenes", add_arguments=_add_arguments, run=run,
                   describe=describe))
