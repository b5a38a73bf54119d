"""``clr3d bench segment DATASET``: instances and rooms against ground truth on held-out scenes.

For every scene of ``--split`` (default test) of a dataset made by ``clr3d dataset``:
labelled voxels from ``--labels`` (``field``: the scene's radiance field with fused per-pixel
labels of ``--features``; ``mesh``: the ground-truth mesh voxelised, which measures the
segmentation algorithms alone — see :mod:`clr3d_core.segment.sources`), then
:func:`clr3d_core.segment.segment` with ``--method`` (for ``mesh`` voxels with
``label_spread = 0``: they are exact). The default method's size prior (``--prior``) is by
default learnt from the ground truth of up to ``--prior-scenes`` *training* scenes of the
dataset (footprints of their instances voxelised from the mesh), never from the scenes scored;
``--prior shipped`` benches the product's prior (``assets/models/size_prior.json``, see
:func:`~clr3d_core.segment.prior.default_prior`), ``--prior typical`` the built-in sizes, and any
other value is a prior JSON file.

Figures (JSON keys):

* ``count_acc``: exact-count accuracy over (scene, category) pairs, the categories being the
  object labels in the scene's ground truth or predictions; ``count_acc_per_category`` too.
  With ``--labels field`` the ground truth is the objects the capture saw
  (:func:`~clr3d_core.reason.sceneview.captured`, as for the questions); the mesh source
  voxelises every object, seen or not, so it is scored against all of them.
* ``count_acc_touching``: the same over the pairs where two ground-truth instances of the
  category touch (boxes within one voxel of each other).
* ``ap50``: mean over categories of instance AP at 3D box IoU 0.5; ``ap50_touching`` over the
  touching pairs only (see :mod:`.segment_metrics`).
* ``room_count_acc``: share of multi-room and house scenes whose room count is exact
  (``room_count_acc_all`` over every scene); ``room_miou``: mean over ground-truth rooms of the
  IoU of the one-to-one matched predicted room on the floor-plan raster.
* ``room_assign_acc``: share of matched instances (IoU 0.5) placed in the predicted room matched
  to their ground-truth room.
"""

from __future__ import annotations

import argparse
import logging
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from ..jobs import Progress
from .registry import Benchmark, register

log = logging.getLogger(__name__)

MULTI_ROOM_LEVELS = ("multi-room", "house")


def _add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("dataset", help="dataset folder made by 'clr3d dataset' (splits.json)")
    parser.add_argument("--split", default="test", choices=("train", "val", "test"),
                        help="scenes to score (default test)")
    parser.add_argument("--labels", default="field", choices=("field", "mesh"),
                        help="where the labelled voxels come from: the fitted field with fused "
                             "features (default), or the ground-truth mesh voxelised (measures "
                             "the segmentation algorithms alone)")
    parser.add_argument("--features", default="semantic", choices=("semantic", "lseg"),
                        help="per-pixel labels fused into the field (default semantic: the "
                             "scene's semantic masks)")
    parser.add_argument("--method", default="default", choices=("default", "dbscan"),
                        help="instance method (default: size-prior split; dbscan: the paper's)")
    parser.add_argument("--compare", action="store_true",
                        help="also score the other method on the same voxels")
    parser.add_argument("--scenes", type=int, default=0, metavar="N",
                        help="score at most N scenes of the split (0: all)")
    parser.add_argument("--prior", default="learnt", metavar="learnt|shipped|typical|FILE",
                        help="the default method's size prior: learnt from the dataset's "
                             "training scenes (default, see --prior-scenes), the shipped one "
                             "(what 'clr3d ask' and 'clr3d eval' use), the built-in typical "
                             "sizes, or a prior JSON file")
    parser.add_argument("--prior-scenes", type=int, default=32, metavar="N",
                        help="training scenes a learnt size prior is learnt from (0: built-in "
                             "typical sizes; default 32: a category seen a few times only "
                             "gets a largest size that real instances exceed)")
    parser.add_argument("--voxel", type=float, default=0.04, metavar="M",
                        help="voxel size of the mesh source, metres (default 0.04, the fast "
                             "field preset's)")
    parser.add_argument("--preset", default="fast", help="field preset when a scene has no "
                                                         "checkpoint yet (default fast)")
    parser.add_argument("--iterations", type=int, default=None, metavar="N",
                        help="override the preset's optimisation steps")
    parser.add_argument("--field-voxel", type=float, default=None, metavar="M",
                        help="override the preset's voxel size when fitting, metres")
    parser.add_argument("--out", default=None, metavar="FILE",
                        help="also write the figures to this JSON file (refused if it exists)")
    parser.add_argument("--save-prior", default=None, metavar="FILE",
                        help="write the learnt size prior to this JSON file, for 'clr3d segment "
                             "--prior' (refused if it exists)")


def _dataset_scenes(root: Path, split: str) -> tuple[list[Path], list[Path]]:
    """(scenes of ``split``, training scenes) of a dataset folder."""
    from ..datagen.dataset import dataset_scene_dirs
    from ..errors import InputError

    scenes = dataset_scene_dirs(root, (split,))
    if not scenes:
        raise InputError(f"split {split!r} has no scene", root / "splits.json")
    try:
        train = dataset_scene_dirs(root, ("train",))
    except InputError:
        train = []
    return scenes, train


def learn_prior(train_scenes: list[Path], n: int, voxel: float,
                progress: Progress | None = None):
    """A :class:`~clr3d_core.segment.SizePrior` from ground-truth instance footprints (areas
    and long sides) and heights of the first ``n`` training scenes (their mesh voxelised on a
    lattice of ``voxel`` metres, which the prior records); the typical prior when ``n`` is 0.
    ``progress(done, total)`` after each scene."""
    from ..jobs import report
    from ..scene import load_scene
    from ..segment import SizePrior
    from ..segment.prior import cells_extent, footprint_cells, vertical_extent
    from ..segment.sources import mesh_voxels

    if n <= 0 or not train_scenes:
        return SizePrior.typical()
    areas: dict[str, list[float]] = defaultdict(list)
    sides: dict[str, list[float]] = defaultdict(list)
    heights: dict[str, list[float]] = defaultdict(list)
    chosen = train_scenes[:n]
    for k, path in enumerate(chosen):
        scene = load_scene(path)
        ls = mesh_voxels(scene, voxel)
        for obj in scene.ground_truth.objects:
            sel = ls.instance_ids == obj.id
            if sel.sum() >= 2:
                cells = footprint_cells(ls.voxels.points[sel], voxel)
                areas[obj.label].append(len(cells) * voxel * voxel)
                sides[obj.label].append(cells_extent(cells, voxel))
                heights[obj.label].append(vertical_extent(ls.voxels.points[sel], voxel))
        report(progress, k + 1, len(chosen), path.name)
    return SizePrior.from_instances(dict(areas), f"{len(chosen)} training scenes",
                                    extents=dict(sides), heights=dict(heights), voxel=voxel)


def bench_prior(spec: str, train_scenes: list[Path], n: int, voxel: float):
    """The size prior ``--prior`` names: ``learnt`` (:func:`learn_prior` of ``n`` training
    scenes at ``voxel``), ``shipped`` (:func:`~clr3d_core.segment.prior.default_prior`; the
    typical prior when the file is missing), ``typical`` or a prior JSON file."""
    from ..segment import SizePrior
    from ..segment.prior import default_prior

    if spec == "learnt":
        return learn_prior(train_scenes, n, voxel)
    if spec == "shipped":
        return default_prior()
    if spec == "typical":
        return SizePrior.typical()
    return SizePrior.load(spec)


def score_scene(seg, gt, voxel: float, seen_only: bool = True) -> dict[str, Any]:
    """One scene's figures: counts per category, detections, rooms (see the module docstring).
    ``seen_only``: score against the objects the capture saw (False: every object)."""
    from ..reason.sceneview import captured
    from .segment_metrics import box_iou, boxes_touch, match_detections, room_ious

    half = voxel / 2.0
    objects = [o for o in gt.objects if captured(o) or not seen_only]
    cats = sorted({o.label for o in objects} | {i.label for i in seg.instances})
    counts, touching, dets = {}, [], {}
    matched_gt: dict[int, int] = {}
    for cat in cats:
        g = [o for o in objects if o.label == cat]
        p = [i for i in seg.instances if i.label == cat]
        counts[cat] = [len(g), len(p)]
        gmin = np.array([o.box_min for o in g]).reshape(-1, 3)
        gmax = np.array([o.box_max for o in g]).reshape(-1, 3)
        if len(g) >= 2 and boxes_touch(gmin, gmax, voxel):
            touching.append(cat)
        pmin = np.array([i.box_min for i in p]).reshape(-1, 3) - half
        pmax = np.array([i.box_max for i in p]).reshape(-1, 3) + half
        iou = box_iou(pmin, pmax, gmin, gmax)
        score = np.array([i.n_voxels for i in p], float)
        order = np.argsort(-score, kind="stable")
        tp = match_detections(iou, order)
        dets[cat] = {"scores": score.tolist(), "tp": tp.tolist(), "n_gt": len(g)}
        for k in np.flatnonzero(tp):
            matched_gt[p[k].id] = g[int(iou[k].argmax())].room if iou.shape[1] else -1
    out = {"scene": gt.scene_id, "level": gt.level, "counts": counts, "touching": touching,
           "detections": dets, "rooms_gt": len(gt.rooms), "rooms_pred": len(seg.rooms),
           "room_iou": [], "room_assign": [0, 0]}
    if seg.plan is not None and gt.rooms:
        iou, per_gt = room_ious(seg.plan, gt.rooms)
        out["room_iou"] = per_gt
        if iou.size:
            from scipy.optimize import linear_sum_assignment

            rows, cols = linear_sum_assignment(-iou)
            gt_of_pred = {int(r): int(gt.rooms[c].id) for r, c in zip(rows, cols)}
            by_id = {i.id: i for i in seg.instances}
            ok = sum(1 for pid, groom in matched_gt.items()
                     if gt_of_pred.get(by_id[pid].room) == groom)
            out["room_assign"] = [ok, len(matched_gt)]
    elif gt.rooms:
        out["room_iou"] = [0.0] * len(gt.rooms)
    return out


def _mean(values) -> float | None:
    values = list(values)
    return round(float(np.mean(values)), 4) if values else None


def aggregate(scenes: list[dict[str, Any]]) -> dict[str, Any]:
    """The benchmark's figures from the per-scene records of :func:`score_scene`."""
    from .segment_metrics import average_precision

    per_cat = defaultdict(list)
    touching_hits = []
    det = defaultdict(lambda: {"scores": [], "tp": [], "n_gt": 0})
    det_t = defaultdict(lambda: {"scores": [], "tp": [], "n_gt": 0})
    for s in scenes:
        for cat, (g, p) in s["counts"].items():
            per_cat[cat].append(g == p)
            if cat in s["touching"]:
                touching_hits.append(g == p)
            for bucket in ((det,) if cat not in s["touching"] else (det, det_t)):
                d = bucket[cat]
                d["scores"] += s["detections"][cat]["scores"]
                d["tp"] += s["detections"][cat]["tp"]
                d["n_gt"] += s["detections"][cat]["n_gt"]

    def m_ap(d):
        aps = [average_precision(np.array(v["scores"]), np.array(v["tp"], bool), v["n_gt"])
               for v in d.values()]
        return _mean(a for a in aps if a is not None)

    multi = [s for s in scenes if s["level"] in MULTI_ROOM_LEVELS]
    assign = np.sum([s["room_assign"] for s in scenes], axis=0) if scenes else [0, 0]
    return {
        "count_acc": _mean(h for v in per_cat.values() for h in v),
        "count_acc_touching": _mean(touching_hits),
        "touching_pairs": len(touching_hits),
        "ap50": m_ap(det),
        "ap50_touching": m_ap(det_t),
        "room_count_acc": _mean(s["rooms_gt"] == s["rooms_pred"] for s in multi),
        "room_count_acc_all": _mean(s["rooms_gt"] == s["rooms_pred"] for s in scenes),
        "room_miou": _mean(v for s in scenes for v in s["room_iou"]),
        "room_assign_acc": (round(float(assign[0] / assign[1]), 4) if assign[1] else None),
        "count_acc_per_category": {c: _mean(v) for c, v in sorted(per_cat.items())},
    }


def _scene_voxels(path: Path, args: argparse.Namespace):
    from ..errors import InputError
    from ..scene import load_scene
    from ..segment.sources import field_voxels, mesh_voxels

    scene = load_scene(path)
    if scene.ground_truth is None:
        raise InputError("the scene has no scene.json ground truth to score against", path)
    if args.labels == "mesh":
        return scene, mesh_voxels(scene, args.voxel)
    return scene, field_voxels(scene, args.preset, args.iterations, args.field_voxel,
                               features=args.features)


def run(args: argparse.Namespace) -> dict[str, Any]:
    from ..errors import OutputExistsError
    from ..segment import SegmentConfig, segment
    from ..storage import write_json

    for flag, value in (("--out", args.out), ("--save-prior", args.save_prior)):
        if value is not None and Path(value).exists():
            raise OutputExistsError(f"already exists; choose another {flag}", value)
    root = Path(args.dataset)
    scenes, train = _dataset_scenes(root, args.split)
    if args.scenes > 0:
        scenes = scenes[:args.scenes]
    t0 = time.perf_counter()
    prior = bench_prior(args.prior, train, args.prior_scenes, args.voxel)
    if args.save_prior is not None:
        write_json(args.save_prior, prior.to_dict())
    methods = [args.method] + ([m for m in ("default", "dbscan") if m != args.method]
                               if args.compare else [])
    records: dict[str, list] = {m: [] for m in methods}
    voxel_seconds = 0.0
    for k, path in enumerate(scenes):
        tv = time.perf_counter()
        scene, ls = _scene_voxels(path, args)
        voxel_seconds += time.perf_counter() - tv
        for m in methods:
            seg = segment(ls.voxels, SegmentConfig.for_source(ls.source, method=m), prior)
            records[m].append(score_scene(seg, scene.ground_truth, ls.voxels.voxel_size,
                                          seen_only=ls.source != "mesh"))
        log.info("scene %d/%d %s done", k + 1, len(scenes), path.name)
    result: dict[str, Any] = {"dataset": str(root), "split": args.split, "scenes": len(scenes),
                              "labels": args.labels,
                              "features": args.features if args.labels == "field" else None,
                              "method": args.method, "prior": prior.source,
                              "prior_spec": args.prior,
                              **aggregate(records[args.method])}
    if args.compare:
        other = methods[1]
        result["other_method"] = {"method": other, **aggregate(records[other])}
    result["seconds"] = round(time.perf_counter() - t0, 1)
    result["voxel_seconds"] = round(voxel_seconds, 1)
    result["per_scene"] = [{k: s[k] for k in ("scene", "level", "counts", "touching",
                                               "rooms_gt", "rooms_pred", "room_iou")}
                           for s in records[args.method]]
    if args.out is not None:
        write_json(args.out, result)
    return result


_KEYS = ("count_acc", "count_acc_touching", "touching_pairs", "ap50", "ap50_touching",
         "room_count_acc", "room_count_acc_all", "room_miou", "room_assign_acc")


def describe(r: dict[str, Any]) -> str:
    src = r["labels"] + (f" ({r['features']} features)" if r["features"] else "")
    other = r.get("other_method")
    head = f"  {'':22s}{r['method']:>10s}" + (f"{other['method']:>10s}" if other else "")
    lines = [f"segment benchmark: {r['scenes']} {r['split']} scenes of {r['dataset']}, voxels "
             f"from {src}, size prior from {r['prior']}, {r['seconds']} s", head]
    for k in _KEYS:
        row = f"  {k:22s}{str(r[k]):>10s}"
        if other:
            row += f"{str(other[k]):>10s}"
        lines.append(row)
    lines.append("  count accuracy per category: " + ", ".join(
        f"{c} {v}" for c, v in r["count_acc_per_category"].items()))
    return "\n".join(lines)


BENCHMARK = register(Benchmark(
    name="segment", help="segment held-out scenes into instances and rooms; print count "
                         "accuracy (all and touching categories), instance AP@0.5, room count "
                         "accuracy and room mIoU",
    add_arguments=_add_arguments, run=run, describe=describe))
