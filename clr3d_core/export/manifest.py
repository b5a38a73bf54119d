"""``manifest.json``: what an export folder holds, part by part.

Keys: ``kind`` ("clr3d-export"), ``format_version``, ``generator``, ``scene`` (the scene
folder), ``features``, ``by``, ``format``, ``background`` (whether the background part was
kept), ``rule`` (the face-grouping rule in words), ``frame`` (world frame and units),
``glb_root`` (GLB only: the root node's name and its row-major 4x4 matrix), ``files`` (every file
written beside the manifest), ``empty`` (groups with no face: ``id``, ``label``) and ``parts``, one
entry per part:

``name``, ``file`` (its file; for GLB the scene file), ``node`` (GLB: its node name, else
absent), ``id`` (instance id / concept index / room id; -1: background), ``label``,
``background`` (bool), ``room`` and ``rooms`` (see
:class:`~clr3d_core.export.groups.MeshPart`), ``box`` ``{"min": [x, y, z], "max": [x, y, z]}``
of its vertices (world frame, metres), ``vertices`` and ``faces`` (counts in the written file),
``colour`` (the mean of its exported vertex colours, ``[r, g, b]`` 0..255) and ``legend_colour``
(its colour in the renderer's legend). The top level also records ``colours`` ("field" or
"label").
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

from .. import __version__
from .groups import MeshPart, MeshSplit
from .writers import GLB_ROOT, Z_UP_TO_Y_UP

MANIFEST = "manifest.json"
FORMAT_VERSION = 1
KIND = "clr3d-export"
RULE = ("a face belongs to the group at least two of its three vertices carry; faces with no "
        "such majority, or a majority of unlabelled vertices, form the background part")
_EXPORT_FILE = re.compile(r"^[a-z0-9_-]+\.(ply|obj|glb)$")


def part_entry(part: MeshPart, file: str, node: bool) -> dict[str, Any]:
    """The manifest entry of one part written to ``file`` (as a GLB node when ``node``)."""
    entry: dict[str, Any] = {"name": part.name, "file": file}
    if node:
        entry["node"] = part.name
    entry.update({"id": part.id, "label": part.label, "background": part.background,
                  "room": part.room, "rooms": list(part.rooms),
                  "box": {"min": list(part.box_min), "max": list(part.box_max)},
                  "vertices": part.n_vertices, "faces": part.n_faces,
                  "colour": list(part.color), "legend_colour": list(part.legend)})
    return entry


def build_manifest(split: MeshSplit, files: dict[str, str], fmt: str, background: bool,
                   scene: str = "", features: str = "", colours: str = "field"
                   ) -> dict[str, Any]:
    """The manifest of ``split`` written as ``files`` (part name -> file name) in ``fmt``."""
    glb = fmt == "glb"
    manifest: dict[str, Any] = {
        "kind": KIND, "format_version": FORMAT_VERSION, "generator": f"clr3d {__version__}",
        "scene": scene, "features": features, "by": split.by, "format": fmt,
        "background": background, "colours": colours, "rule": RULE, "frame": "world, metres, z up",
    }
    if glb:
        manifest["glb_root"] = {"node": GLB_ROOT, "matrix": Z_UP_TO_Y_UP.tolist()}
    manifest["files"] = sorted(set(files.values()))
    manifest["empty"] = [{"id": gid, "label": label} for gid, label in split.empty]
    manifest["parts"] = [part_entry(p, files[p.name], glb) for p in split.parts]
    return manifest


def previous_export_files(folder: Path) -> list[str]:
    """Files an earlier export listed in ``folder/manifest.json`` (empty if none or not ours).

    Only plain names an export writes (``[a-z0-9_-]+.ply|obj|glb``) are returned, so a damaged
    or foreign manifest can never name a file outside ``folder`` or one the user made.
    """
    path = Path(folder) / MANIFEST
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return []
    if not isinstance(data, dict) or data.get("kind") != KIND:
        return []
    files = data.get("files", [])
    return [f for f in files if isinstance(f, str) and _EXPORT_FILE.match(f)] \
        if isinstance(files, list) else []
