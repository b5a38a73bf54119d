"""``clr3d ground SCENE "concept"``: ground a typed concept in the scene's voxel features and
render its relevancy heatmap from a scene camera."""

from __future__ import annotations

import argparse
from typing import Any

from .command import Command, ProgressBar


def _add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scene", help="scene folder")
    p.add_argument("concept", help="the concept to ground (any words: 'sofa', 'couch', ...)")
    p.add_argument("--out", default=None, help="write the heatmap PNG here")
    p.add_argument("--features", choices=("lseg", "semantic"), default="lseg",
                   help="pixel features (semantic reads the ground-truth masks; default lseg)")
    p.add_argument("--frame", type=int, default=0, help="index of the camera of the heatmap")
    p.add_argument("--threshold", type=float, default=0.5,
                   help="FILTER keeps voxels whose concept probability is at least this")
    p.add_argument("--stride", type=int, default=2, help="pixel-feature stride")
    p.add_argument("--iterations", type=int, default=None,
                   help="field iterations when the scene has no field yet (preset 'fast')")
    p.add_argument("--head", default="default", metavar="default|none|WEIGHTS",
                   help="3D context head refining pooled lseg features: 'default' the shipped "
                        "weights when present, 'none' the pooled features, or a .pt path (a "
                        "head applies the small-object guard its .json records)")
    p.add_argument("--force", action="store_true", help="replace an existing --out file")


def _run(args: argparse.Namespace) -> dict[str, Any]:
    import time
    from pathlib import Path

    import numpy as np

    from ..errors import InputError, OutputExistsError
    from ..features.extractors import get_extractor
    from ..grounding import Grounder, GroundingConfig
    from ..grounding.scene_features import heatmap, scene_features
    from ..scene import load_scene
    from ..storage import write_png

    scene = load_scene(args.scene)
    if not 0 <= args.frame < len(scene.frames):
        raise InputError(f"--frame must lie in 0..{len(scene.frames) - 1}", scene.root)
    out = Path(args.out) if args.out else None
    if out is not None and out.exists() and not args.force:
        raise OutputExistsError("already exists (use --force to replace it)", out)
    ext = get_extractor(args.features, stride=args.stride)
    with ProgressBar("features") as bar:
        sf = scene_features(scene, ext, args.features, args.stride, iterations=args.iterations,
                            progress=bar, head=args.head)
    g = Grounder(sf.grid.features, ext.text_embeddings, cfg=GroundingConfig(
        threshold=args.threshold))
    t0 = time.perf_counter()
    res = g.ground(args.concept)
    ms = (time.perf_counter() - t0) * 1000.0
    result = {"scene": str(scene.root), "concept": res.concept, "features": args.features,
              "voxels": res.count, "voxels_total": int(len(res.probability)),
              "threshold": res.threshold, "ms_per_concept": round(ms, 2),
              "max_probability": float(res.probability.max(initial=0.0)),
              "names": res.names, "notes": list(sf.notes)}
    if out is not None:
        from ..field import render_camera
        from ..scene.images import load_depth, load_image

        frame = scene.frames[args.frame]
        image = load_image(frame)
        K, c2w = frame.intrinsics.K, frame.c2w
        if frame.depth_path is not None:
            depth = load_depth(frame)
        else:
            cam = render_camera(sf.field.cpu(), K, c2w, image.shape[0], image.shape[1],
                                sf.config)
            depth = np.where(cam.acc > 0.5, cam.depth, 0.0)
        picture, prob = heatmap(image, depth, K, c2w, sf.grid,
                                lambda f: g.probability(args.concept, f))
        write_png(out, picture)
        result.update({"heatmap": str(out), "frame": args.frame,
                       "heatmap_pixels": int((prob >= res.threshold).sum())})
    return result


def _describe(r: dict[str, Any]) -> str:
    lines = [f"'{r['concept']}': {r['voxels']} of {r['voxels_total']} voxels at probability >= "
             f"{r['threshold']:.2f} ({r['features']} features, {r['ms_per_concept']:.1f} ms)"]
    if r["names"] is None:
        lines.append("  it names no label of the vocabulary: grounded by its own text alone")
    elif r["names"] != r["concept"]:
        lines.append(f"  it names the label '{r['names']}'")
    if "heatmap" in r:
        lines.append(f"  heatmap of frame {r['frame']} -> {r['heatmap']}")
    lines += [f"  {n}" for n in r["notes"]]
    return "\n".join(lines)


COMMAND = Command(
    name="ground",
    help="ground a typed concept in a scene's voxel features and render its heatmap",
    add_arguments=_add_arguments,
    run=_run,
    describe=_describe,
)
