"""``clr3d segment SCENE``: object instances and rooms of a scene, and its floor-plan picture.

Writes, under ``SCENE/.clr3d/segment/`` (refused when they exist, unless ``--force``):
``segmentation.json`` (the instance and room tables), ``instances.npz`` (the labelled voxel
nodes: ``points`` (M, 3) world, ``label`` (M,) index into ``label_names``, ``instance`` (M,) id
or -1) and ``floorplan.png`` (rooms coloured, instances outlined).
"""

from __future__ import annotations

import argparse
from typing import Any

from .command import Command

OUTPUT_FOLDER = ("segment",)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scene", help="the scene folder")
    parser.add_argument("--labels", default="field", choices=("field", "mesh"),
                        help="labelled voxels from the field with per-pixel labels fused into "
                             "it (default; fitted first when SCENE/.clr3d has no field), or from "
                             "the ground-truth mesh (a diagnostic with perfect voxels)")
    parser.add_argument("--features", default="lseg", choices=("lseg", "semantic"),
                        help="per-pixel labels of the field source: lseg (default, the shipped "
                             "pixel encoder; reads no ground truth) or semantic (the scene's "
                             "semantic masks, the paper's 'w/ Semantic' oracle)")
    parser.add_argument("--method", default="default", choices=("default", "dbscan"),
                        help="instance method: default (touching objects split by a size prior) "
                             "or dbscan (the paper's GET_INSTANCE)")
    parser.add_argument("--prior", default=None, metavar="FILE",
                        help="size prior JSON {'median': {label: m2}, 'largest': {label: m2}} "
                             "(default: the shipped assets/models/size_prior.json, made by "
                             "'clr3d train size-prior'; the built-in typical sizes when it is "
                             "missing)")
    parser.add_argument("--voxel", type=float, default=0.04, metavar="M",
                        help="voxel size of the mesh source, metres (default 0.04)")
    parser.add_argument("--preset", default="fast", help="field preset when the scene has no "
                                                         "field yet (default fast)")
    parser.add_argument("--iterations", type=int, default=None, metavar="N",
                        help="override the preset's optimisation steps when fitting")
    parser.add_argument("--field-voxel", type=float, default=None, metavar="M",
                        help="override the preset's voxel size when fitting, metres")
    parser.add_argument("--force", action="store_true",
                        help="replace earlier segmentation results of this scene")


def run(args: argparse.Namespace) -> dict[str, Any]:
    import numpy as np

    from ..errors import InputError, OutputExistsError
    from ..scene import load_scene
    from ..segment import SegmentConfig, SizePrior, segment
    from ..segment.prior import default_prior
    from ..segment.picture import floor_plan_image
    from ..segment.sources import field_voxels, mesh_voxels
    from ..storage import json_array, write_json, write_npz, write_png
    from .command import ProgressBar

    if args.voxel <= 0:
        raise InputError(f"--voxel must be positive, got {args.voxel}")
    scene = load_scene(args.scene)
    out = scene.output_dir.joinpath(*OUTPUT_FOLDER)
    table = out / "segmentation.json"
    if table.exists() and not args.force:
        raise OutputExistsError("a segmentation already exists (use --force to replace it)",
                                table)
    prior = default_prior() if args.prior is None else SizePrior.load(args.prior)
    if args.labels == "mesh":
        ls = mesh_voxels(scene, args.voxel)
    else:
        with ProgressBar("field", enabled=not getattr(args, "json", False)) as bar:
            ls = field_voxels(scene, args.preset, args.iterations, args.field_voxel,
                              features=args.features, progress=bar)
    seg = segment(ls.voxels, SegmentConfig.for_source(ls.source, method=args.method), prior)
    instance = np.full(ls.voxels.n, -1, np.int64)
    for inst in seg.instances:
        instance[inst.nodes] = inst.id
    result: dict[str, Any] = {"scene": str(scene.root), "labels": ls.source,
                              "features": args.features if args.labels == "field" else None,
                              "voxel_size": ls.voxels.voxel_size, "voxels": ls.voxels.n,
                              "prior": prior.source, **seg.to_dict(),
                              "notes": list(ls.notes), "outputs": {}}
    write_npz(out / "instances.npz", points=ls.voxels.points, label=ls.voxels.labels,
              instance=instance,
              label_names=json_array(list(ls.voxels.label_names)))
    result["outputs"]["instances"] = str(out / "instances.npz")
    if seg.plan is not None:
        write_png(out / "floorplan.png", floor_plan_image(seg))
        result["outputs"]["floorplan"] = str(out / "floorplan.png")
    result["outputs"]["table"] = str(table)
    write_json(table, result)
    return result


def describe(r: dict[str, Any]) -> str:
    source = r["labels"] + (f" with {r['features']} labels" if r.get("features") else "")
    lines = [f"{r['scene']}: {len(r['instances'])} instances ({r['method']} method, voxels from "
             f"{source}, {r['dropped_clusters']} noise clusters dropped), "
             f"{len(r['rooms'])} rooms",
             f"  {'id':>4s}  {'label':16s}{'voxels':>8s}  {'box min (m)':24s}{'box max (m)':24s}"
             f"{'room':>5s}"]
    for i in r["instances"]:
        lo = " ".join(f"{v:6.2f}" for v in i["box_min"])
        hi = " ".join(f"{v:6.2f}" for v in i["box_max"])
        lines.append(f"  {i['id']:4d}  {i['label'][:16]:16s}{i['voxels']:8d}  {lo:24s}{hi:24s}"
                     f"{i['room']:5d}")
    lines.append(f"  {'room':>4s}  {'area m2':>8s}  {'vertices':>8s}  instances")
    for room in r["rooms"]:
        lines.append(f"  {room['id']:4d}  {room['area_m2']:8.2f}  {len(room['polygon']):8d}  "
                     f"{', '.join(str(k) for k in room['instance_ids'])}")
    for note in r["notes"]:
        lines.append(f"  note: {note}")
    for name, path in r["outputs"].items():
        lines.append(f"  wrote {name}: {path}")
    return "\n".join(lines)


COMMAND = Command(name="segment", help="find object instances and rooms of a scene folder; "
                                       "print the tables and write a floor-plan picture",
                  add_arguments=add_arguments, run=run, describe=describe)
