"""A scene folder summarised as a JSON-ready dict and as (name, value) rows for people.

Shared by ``clr3d info`` and the workstation's scene panel.
"""

from __future__ import annotations

from typing import Any

from .bounds import scene_bounds
from .structures import SceneData


def _intrinsics(scene: SceneData) -> list[dict[str, Any]]:
    seen = []
    for f in scene.frames:
        k = f.intrinsics
        entry = {"fx": k.fx, "fy": k.fy, "cx": k.cx, "cy": k.cy, "width": k.width,
                 "height": k.height, "distortion": list(k.distortion)}
        if entry not in seen:
            seen.append(entry)
    return seen


def scene_summary(scene: SceneData, *, use_depth: bool = True) -> dict[str, Any]:
    """Layout, frames, cameras, pose source, what the folder holds, and the world bounds.

    ``bounds`` is [[min xyz], [max xyz]] in the world frame, or None without poses.
    """
    intr = _intrinsics(scene)
    sizes = sorted({(k["width"], k["height"]) for k in intr})
    gt = scene.ground_truth
    bounds = (scene_bounds(scene, use_depth=use_depth).tolist()
              if scene.has_poses and scene.frames else None)
    return {
        "scene": str(scene.root),
        "layout": scene.layout,
        "frames": len(scene.frames),
        "width": sizes[0][0] if len(sizes) == 1 else [w for w, _ in sizes],
        "height": sizes[0][1] if len(sizes) == 1 else [h for _, h in sizes],
        "intrinsics": intr,
        "pose_source": scene.pose_source,
        "has_depth": scene.has_depth,
        "has_semantic": scene.has_semantic,
        "has_ground_truth": gt is not None,
        "n_objects": len(gt.objects) if gt is not None else 0,
        "n_rooms": len(gt.rooms) if gt is not None else 0,
        "has_questions": scene.questions_path is not None,
        "metric": scene.metric,
        "bounds": bounds,
        "notes": list(scene.notes),
    }


def _yes(value: bool) -> str:
    return "yes" if value else "no"


def summary_rows(r: dict[str, Any]) -> list[tuple[str, str]]:
    """The summary as (name, value) rows, in the order a person reads them."""
    def size(w, h) -> str:
        if isinstance(w, list):
            return ", ".join(f"{a}x{b}" for a, b in zip(w, h))
        return f"{w}x{h}"

    intr = r["intrinsics"]
    k_lines = []
    for k in intr[:3]:
        dist = " ".join(f"{d:g}" for d in k["distortion"]) if any(k["distortion"]) else "none"
        k_lines.append(f"fx {k['fx']:.2f}  fy {k['fy']:.2f}  cx {k['cx']:.2f}  cy {k['cy']:.2f}"
                       f"  distortion {dist}")
    if len(intr) > 3:
        k_lines.append(f"... {len(intr)} different cameras in all")
    gt = (f"yes ({r['n_objects']} objects, {r['n_rooms']} rooms)" if r["has_ground_truth"]
          else "no")
    if r["bounds"] is not None:
        lo, hi = r["bounds"]
        bounds = ("[" + ", ".join(f"{v:.2f}" for v in lo) + "] .. ["
                  + ", ".join(f"{v:.2f}" for v in hi) + "]")
        bounds += " m" if r["metric"] else " (scene units)"
    else:
        bounds = "unknown (no poses)"
    rows = [("scene", r["scene"]), ("layout", r["layout"]), ("frames", str(r["frames"])),
            ("resolution", size(r["width"], r["height"])),
            ("intrinsics", k_lines[0] if k_lines else "none")]
    rows += [("", line) for line in k_lines[1:]]
    rows += [("poses", r["pose_source"]), ("depth", _yes(r["has_depth"])),
             ("semantic", _yes(r["has_semantic"])), ("ground truth", gt),
             ("questions", _yes(r["has_questions"])), ("metric", _yes(r["metric"])),
             ("bounds", bounds)]
    rows += [("note", n) for n in r["notes"]]
    return rows
