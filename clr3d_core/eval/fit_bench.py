"""``clr3d bench fit SCENE``: the radiance field against Open3D TSDF fusion, side by side.

Both use the same training frames; both are scored on the same held-out frames (every
``--holdout``-th) and on the frames of held-out capture points: mean PSNR (the TSDF mesh is
ray-cast with its vertex colours), median depth error, and the Chamfer distance of each mesh
(the field's marching-cubes iso-surface, the TSDF's zero crossing) to the ground-truth mesh of
``scene.json``. A depth-guided field's mesh keeps only the surfaces near training depth pixels
(:func:`~clr3d_core.field.seen.seen_surface_mask`), as the TSDF mesh keeps only integrated
voxels; an RGB-only field's mesh is scored whole. Nothing is written into the scene folder;
``--out FILE`` saves the figures.

``clr3d bench fuse SCENE``: the time and peak memory of fusing D-wide (default 384) pixel
feature maps into the voxel feature grid of the scene's depth-guided field.
"""

from __future__ import annotations

import argparse
import logging
import time
from typing import Any

from .registry import Benchmark, register

log = logging.getLogger(__name__)


def _add_arguments(parser: argparse.ArgumentParser) -> None:
    from ..cli.cmd_fit import add_field_arguments

    add_field_arguments(parser)
    parser.add_argument("--tsdf-voxel", type=float, default=0.02, metavar="M",
                        help="voxel size of the TSDF baseline, metres (default 0.02)")
    parser.add_argument("--chamfer-samples", type=int, default=200_000, metavar="N",
                        help="surface points sampled per mesh for the Chamfer distance")
    parser.add_argument("--out", default=None, metavar="FILE",
                        help="also write the figures to this JSON file (refused if it exists)")


def _round(d: dict) -> dict:
    return {k: (round(v, 4) if isinstance(v, float) else v) for k, v in d.items()}


def _ratio(a, b):
    if a is None or b is None or b == 0:
        return None
    return round(a / b, 3)


def _gt_mesh(scene):
    gt = scene.ground_truth
    if gt is None or gt.mesh_path is None or not gt.mesh_path.is_file():
        return None
    import open3d as o3d

    mesh = o3d.io.read_triangle_mesh(str(gt.mesh_path))
    import numpy as np

    return np.asarray(mesh.vertices), np.asarray(mesh.triangles)


def tsdf_figures(data, split, voxel: float) -> tuple[dict[str, Any], object]:
    """Fuse the training frames with TSDF, score held-out and novel frames; (figures, mesh)."""
    from ..field.evaluate import view_metrics
    from .tsdf_baseline import MeshCaster, TsdfConfig, fuse_tsdf

    t0 = time.perf_counter()
    mesh = fuse_tsdf(data.subset(split.train), TsdfConfig(voxel_size=voxel))
    seconds = time.perf_counter() - t0
    caster = MeshCaster(mesh)
    h, w = data.hw
    out: dict[str, Any] = {"seconds": round(seconds, 2), "voxel_size_m": voxel,
                           "triangles": int(len(mesh.faces))}
    for name, idx in (("heldout", split.heldout), ("novel", split.novel)):
        renders = [caster.render(data.K[i], data.c2w[i], h, w) for i in idx]
        out.update(view_metrics(renders, data, idx).to_dict(name))
    return out, mesh


def run(args: argparse.Namespace) -> dict[str, Any]:
    from pathlib import Path

    from ..cli.cmd_fit import peak_rss_mb, prepare, result_figures
    from ..cli.command import ProgressBar
    from ..errors import OutputExistsError, SceneError
    from ..field import extract_mesh, fit, seen_surface_mask
    from ..storage import write_json
    from .surface_metrics import mesh_chamfer

    if args.out is not None and Path(args.out).exists():
        raise OutputExistsError("already exists; choose another --out", args.out)
    scene, data, split, cfg = prepare(args)
    with ProgressBar("fit", enabled=True) as bar:
        res = fit(data, cfg, split, progress=bar, rgb_only=args.rgb_only, device=args.device)
    field_fig = result_figures(res)
    gt = _gt_mesh(scene)
    seen = None
    if res.mode == "depth-guided":  # keep only surfaces the training depth saw (as TSDF does)
        seen = seen_surface_mask(res.field.geometry, data.subset(split.train))
    field_fig["mesh_seen_only"] = seen is not None
    try:
        field_mesh = extract_mesh(res.field, seen=seen)
    except SceneError as exc:  # no iso-surface yet (a short RGB-only fit): no Chamfer figure
        log.warning("no field mesh for the Chamfer distance: %s", exc)
        field_mesh = None
        field_fig["chamfer_m"] = None
    if gt is not None and field_mesh is not None:
        field_fig.update(_round(mesh_chamfer(field_mesh.vertices, field_mesh.faces, *gt,
                                              n=args.chamfer_samples)))
    result: dict[str, Any] = {"scene": str(scene.root), "frames": data.n,
                              "size": f"{data.hw[1]}x{data.hw[0]}", "preset": args.preset,
                              "field": field_fig, "tsdf": None, "ratios": None}
    if data.has_depth:
        tsdf_fig, tsdf_mesh = tsdf_figures(data, split, args.tsdf_voxel)
        if gt is not None:
            tsdf_fig.update(_round(mesh_chamfer(tsdf_mesh.vertices, tsdf_mesh.faces, *gt,
                                                 n=args.chamfer_samples)))
        result["tsdf"] = tsdf_fig
        f, t = field_fig, tsdf_fig
        result["ratios"] = {
            "seconds_field_over_tsdf": _ratio(f["seconds"], t["seconds"]),
            "psnr_heldout_gain_db": (None if None in (f["psnr_heldout"], t["psnr_heldout"])
                                     else round(f["psnr_heldout"] - t["psnr_heldout"], 3)),
            "psnr_novel_gain_db": (None if None in (f["psnr_novel"], t["psnr_novel"])
                                   else round(f["psnr_novel"] - t["psnr_novel"], 3)),
            "depth_err_field_over_tsdf": _ratio(f["depth_err_median_m"], t["depth_err_median_m"]),
            "chamfer_field_over_tsdf": _ratio(f.get("chamfer_m"), t.get("chamfer_m")),
        }
    result["peak_rss_mb"] = peak_rss_mb()
    if args.out is not None:
        write_json(args.out, result)
    return result


def describe(r: dict[str, Any]) -> str:
    keys = ("seconds", "psnr_heldout", "depth_err_median_m", "psnr_novel", "depth_err_novel_m",
            "chamfer_m")
    lines = [f"fit benchmark on {r['scene']} ({r['frames']} frames {r['size']}, preset "
             f"{r['preset']}, peak memory {r['peak_rss_mb']} MiB)",
             f"  {'':22s}{'field':>12s}{'tsdf':>12s}"]
    tsdf = r["tsdf"] or {}
    for k in keys:
        lines.append(f"  {k:22s}{str(r['field'].get(k)):>12s}{str(tsdf.get(k)):>12s}")
    for k, v in (r["ratios"] or {}).items():
        lines.append(f"  {k}: {v}")
    return "\n".join(lines)


BENCHMARK = register(Benchmark(
    name="fit", help="fit the radiance field and run Open3D TSDF fusion on the same frames; "
                     "print seconds, held-out PSNR, depth error and Chamfer for both",
    add_arguments=_add_arguments, run=run, describe=describe))


# --- clr3d bench fuse ---------------------------------------------------------------------------

def _add_fuse_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scene", help="the scene folder (posed frames with depth)")
    parser.add_argument("--dim", type=int, default=384, metavar="D",
                        help="feature width (default 384, MiniLM's)")
    parser.add_argument("--map-size", type=int, default=128, metavar="N",
                        help="feature maps are N x N per frame (default 128: stride 2 of a "
                             "256 x 256 frame)")
    parser.add_argument("--iterations", type=int, default=0, metavar="N",
                        help="photometric steps of the depth-guided field the features are "
                             "fused into (default 0: the depth initialisation only)")
    parser.add_argument("--threads", type=int, default=None, metavar="N",
                        help="torch CPU threads (default: torch's choice)")


class _RandomMaps:
    """(N, n, n, D) unit-vector feature maps drawn once (8 distinct, reused in turn), so that
    the benchmark times the fusion and not a feature extractor."""

    def __init__(self, frames: int, size: int, dim: int) -> None:
        import numpy as np

        rng = np.random.default_rng(0)
        self._maps = []
        for _ in range(min(frames, 8)):
            m = rng.standard_normal((size, size, dim), dtype=np.float32)
            self._maps.append(m / np.linalg.norm(m, axis=2, keepdims=True))
        self._n = frames

    def __len__(self) -> int:
        return self._n

    def __getitem__(self, i: int):
        return self._maps[i % len(self._maps)]


def run_fuse(args: argparse.Namespace) -> dict[str, Any]:
    """Fuse random D-wide maps into the scene's depth-guided field; time and peak memory."""
    import torch

    from ..cli.cmd_fit import peak_rss_mb
    from ..cli.command import ProgressBar
    from ..errors import InputError, SceneError
    from ..features import fuse_features
    from ..field import fit, frame_data_from_scene, preset, split_frames
    from ..scene import load_scene

    if args.dim < 1 or args.map_size < 1 or args.iterations < 0:
        raise InputError("--dim and --map-size must be >= 1, --iterations >= 0")
    if args.threads is not None:
        if args.threads < 1:
            raise InputError(f"--threads must be >= 1, got {args.threads}")
        torch.set_num_threads(args.threads)
    scene = load_scene(args.scene)
    data = frame_data_from_scene(scene)
    if not data.has_depth:
        raise SceneError("bench fuse needs depth frames (it fits the depth-guided field)",
                         scene.root)
    cfg = preset("fast").replace(iterations=args.iterations)
    res = fit(data, cfg, split_frames(data, 0), evaluate=False)
    maps = _RandomMaps(data.n, args.map_size, args.dim)
    t0, c0 = time.perf_counter(), time.process_time()
    with ProgressBar("fuse", enabled=True) as bar:
        grid = fuse_features(res.field, data, maps, cfg, progress=bar)
    return {"scene": str(scene.root), "frames": data.n, "dim": args.dim,
            "map_size": args.map_size, "field_seconds": round(res.seconds, 2),
            "grid_shape": list(res.grid_shape),
            "occupied_voxels": int(res.field.occupancy.sum()),
            "fused_voxels": int(len(grid.rows)),
            "seconds": round(time.perf_counter() - t0, 2),
            "cpu_seconds": round(time.process_time() - c0, 2),
            "threads": torch.get_num_threads(), "peak_rss_mb": peak_rss_mb()}


def describe_fuse(r: dict[str, Any]) -> str:
    return (f"fused {r['dim']}-d {r['map_size']}x{r['map_size']} maps of {r['frames']} frames "
            f"into {r['fused_voxels']} of {r['occupied_voxels']} occupied voxels (grid "
            f"{r['grid_shape']}) in {r['seconds']} s ({r['cpu_seconds']} s CPU, "
            f"{r['threads']} threads); peak memory {r['peak_rss_mb']} MiB")


FUSE_BENCHMARK = register(Benchmark(
    name="fuse", help="time the fusion of D-wide pixel feature maps into the scene's voxel "
                      "grid (random maps stand in for an extractor) and report peak memory",
    add_arguments=_add_fuse_arguments, run=run_fuse, describe=describe_fuse))
