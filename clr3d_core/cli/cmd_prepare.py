"""``clr3d prepare SCENE``: make a scene ready for questions, rendering and export.

Fits the field when the scene has none, fuses pixel labels into its voxels, segments instances
and rooms and extracts the labelled mesh; the result is cached under
``SCENE/.clr3d/prepared/<features>/`` and reused by ``ask``, ``render``, ``export`` and the GUI
while the field checkpoint is unchanged.
"""

from __future__ import annotations

import argparse
from typing import Any

from .command import Command, ProgressBar


def add_prepare_options(p: argparse.ArgumentParser) -> None:
    """The options of every command that prepares a scene on the way (ask, render, export)."""
    p.add_argument("--features", default="lseg", choices=("lseg", "semantic"),
                   help="pixel features: lseg (the trained encoder, default) or semantic (the "
                        "scene's semantic masks: the paper's 'w/ Semantic' oracle)")
    p.add_argument("--method", default="default", choices=("default", "dbscan"),
                   help="instance method: default (splits touching objects) or dbscan (paper)")
    p.add_argument("--preset", default="fast", help="field preset when the scene has no field "
                                                    "yet (default fast)")
    p.add_argument("--iterations", type=int, default=None, metavar="N",
                   help="override the preset's optimisation steps when fitting")


def prepared_from_args(args: argparse.Namespace, force: bool = False):
    """Load the scene of ``args.scene`` and prepare it (progress bar on stderr)."""
    from ..prepare import prepare_scene
    from ..scene import load_scene

    scene = load_scene(args.scene)
    with ProgressBar("prepare", enabled=not getattr(args, "json", False)) as bar:
        return prepare_scene(scene, args.features, args.method, args.preset, args.iterations,
                             force=force, progress=bar)


def _add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scene", help="the scene folder")
    add_prepare_options(p)
    p.add_argument("--force", action="store_true",
                   help="rebuild the prepared result even when it is current (the field "
                        "checkpoint is kept; delete SCENE/.clr3d/field to refit)")


def _run(args: argparse.Namespace) -> dict[str, Any]:
    from ..prepare import prepared_dir
    from ..prepare.build import describe_rooms

    p = prepared_from_args(args, force=args.force)
    return {"scene": str(p.root), "features": p.features, "method": p.method,
            "voxels": int(len(p.points)), "voxel_size": p.voxel_size,
            "instances": [{"id": i.id, "label": i.label, "room": i.room} for i in p.instances],
            "rooms": [{"id": r.id, "type": r.type} for r in p.rooms],
            "rooms_text": describe_rooms(p),
            "mesh": {"vertices": p.mesh.n_vertices, "faces": p.mesh.n_faces},
            "notes": list(p.notes), "output": str(prepared_dir(p.root, p.features))}


def _describe(r: dict[str, Any]) -> str:
    from collections import Counter

    counts = Counter(i["label"] for i in r["instances"])
    objects = ", ".join(f"{n} {label}" for label, n in sorted(counts.items()))
    lines = [f"{r['scene']}: {len(r['instances'])} instances ({objects or 'none'}), "
             f"{len(r['rooms'])} rooms, mesh {r['mesh']['faces']} faces "
             f"({r['features']} features, {r['method']} method)"]
    lines += [f"  {line}" for line in r["rooms_text"].splitlines()]
    lines += [f"  note: {n}" for n in r["notes"]]
    lines.append(f"  -> {r['output']}")
    return "\n".join(lines)


COMMAND = Command(name="prepare", help="prepare a scene for questions: fit if needed, fuse "
                                       "pixel labels, segment instances and rooms, extract the "
                                       "labelled mesh",
                  add_arguments=_add_arguments, run=_run, describe=_describe)
