"""``clr3d export SCENE --out DIR``: segmented meshes of a prepared scene, with a manifest.

The scene is prepared first when it has no valid prepared cache (fitting the field with
``--preset`` when it has none; see :func:`clr3d_core.prepare.prepare_scene`). Parts are one
mesh per instance, concept or room (``--by``); the grouping rule and the files are described
in :mod:`clr3d_core.export`. Files already in ``DIR`` are never overwritten without
``--force``.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from .command import Command


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scene", help="the scene folder")
    parser.add_argument("--out", default=None, metavar="DIR",
                        help="export folder (default SCENE/.clr3d/export/FEATURES-BY-FORMAT); it "
                             "may hold other files, which are kept")
    parser.add_argument("--by", default="instance", choices=("instance", "concept", "room"),
                        help="one mesh per object instance (default), per concept word or per "
                             "room")
    parser.add_argument("--format", default="ply", choices=("ply", "glb", "obj"),
                        help="ply or obj: one file per part with vertex colours (default ply); "
                             "glb: one scene file with one named node per part")
    parser.add_argument("--features", default="lseg", choices=("lseg", "semantic"),
                        help="pixel features the scene is prepared with (default lseg; "
                             "semantic needs the scene's instance masks)")
    parser.add_argument("--colours", default="field", choices=("field", "label"),
                        help="vertex colours: field (fitted from the images, default) or label "
                             "(each part in its legend colour, as the renderer draws it)")
    parser.add_argument("--no-background", action="store_true",
                        help="leave out the faces that belong to no part (walls, floor, "
                             "unlabelled surface)")
    parser.add_argument("--preset", default="fast",
                        help="field preset when the scene has no field yet (default fast)")
    parser.add_argument("--iterations", type=int, default=None, metavar="N",
                        help="override the preset's optimisation steps when fitting")
    parser.add_argument("--force", action="store_true",
                        help="overwrite the export's files that already exist in DIR")


def load_or_prepare(scene_root: str | Path, features: str, preset: str = "fast",
                    iterations: int | None = None, show_progress: bool = True):
    """The scene's prepared cache, or a freshly prepared scene when it has none."""
    from ..errors import SceneError
    from ..prepare import load_prepared, prepare_scene
    from ..scene import load_scene
    from .command import ProgressBar

    root = Path(scene_root)
    if not root.is_dir():
        raise SceneError("is not a scene folder (no such folder)", root)
    prepared = load_prepared(root, features)
    if prepared is not None:
        return prepared
    scene = load_scene(root)
    with ProgressBar("prepare", enabled=show_progress) as bar:
        return prepare_scene(scene, features=features, preset=preset, iterations=iterations,
                             progress=bar)


def run(args: argparse.Namespace) -> dict[str, Any]:
    from ..errors import InputError
    from ..export import ExportConfig, export_prepared
    from .command import ProgressBar

    if args.iterations is not None and args.iterations <= 0:
        raise InputError(f"--iterations must be positive, got {args.iterations}")
    cfg = ExportConfig(by=args.by, format=args.format, colours=args.colours,
                       background=not args.no_background)
    quiet = getattr(args, "json", False)
    prepared = load_or_prepare(args.scene, args.features, args.preset, args.iterations,
                               show_progress=not quiet)
    out = (Path(args.out) if args.out is not None else
           Path(args.scene) / ".clr3d" / "export" / f"{args.features}-{args.by}-{args.format}")
    with ProgressBar("export", enabled=not quiet) as bar:
        result = export_prepared(prepared, out, cfg, force=args.force, progress=bar)
    return result.to_dict()


def describe(r: dict[str, Any]) -> str:
    lines = [f"exported {len(r['parts'])} parts by {r['by']} as {r['format']} into {r['out']}",
             f"  {'name':24s}{'file':28s}{'vertices':>9s}{'faces':>9s}{'room':>6s}"]
    for p in r["parts"]:
        lines.append(f"  {p['name'][:23]:24s}{p['file'][:27]:28s}{p['vertices']:9d}"
                     f"{p['faces']:9d}{p['room']:6d}")
    for e in r["empty"]:
        lines.append(f"  note: {e['label']} {e['id']} has no face of its own and was not exported")
    lines.append(f"  manifest: {r['manifest']}")
    return "\n".join(lines)


COMMAND = Command(name="export", help="export segmented meshes of a scene (one per instance, "
                                      "concept or room) as PLY, OBJ or GLB with a manifest",
                  add_arguments=add_arguments, run=run, describe=describe)
