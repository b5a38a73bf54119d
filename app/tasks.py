"""What the window's worker threads run: plain functions over :mod:`clr3d_core`, no Qt.

Each function here is called as ``fn(progress, cancel)`` inside an :class:`app.workers.Job` (the
window binds the other arguments), so torch, open3d and the text model never run on the GUI
thread. Core modules are imported inside the functions: the window must open fast, and the
renderer and the exporter are optional parts (when one cannot be imported the window says so
and keeps working without it).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from clr3d_core.jobs import CancelToken, Progress, check

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Prepared:
    """A prepared scene and what the viewport and the questions need with it.

    prepared : a :class:`clr3d_core.prepare.structures.PreparedScene`.
    renderer : a ``clr3d_core.render.MeshRenderer`` over its mesh, or None when the renderer is
        not available (``renderer_error`` says why).
    views : the ``PreparedView`` of the scene once a question was asked (its concept matching
        cache carries over between questions); filled by :func:`ask`.
    """

    prepared: Any
    renderer: Any
    renderer_error: str | None = None
    views: dict = field(default_factory=dict, compare=False, repr=False)


@dataclass(frozen=True)
class Loaded:
    """A loaded scene folder, its summary rows (``(property, value)`` for people) and its
    prepared result, when one is cached and current."""

    scene: Any
    summary: tuple[tuple[str, str], ...]
    prepared: Prepared | None


def make_renderer(prepared) -> tuple[Any, str | None]:
    """A ``MeshRenderer`` over ``prepared``'s mesh (legend names from its instances and rooms),
    or ``(None, why)``."""
    try:
        from clr3d_core.render import MeshRenderer
    except ImportError as exc:
        log.warning("no renderer: %s", exc)
        return None, f"the 3D viewport needs clr3d_core.render, which cannot be imported ({exc})"
    if prepared.mesh.n_faces == 0:
        return None, "the prepared scene has an empty mesh: nothing to show"
    return MeshRenderer.from_prepared(prepared), None


def with_renderer(prepared) -> Prepared:
    renderer, why = make_renderer(prepared)
    return Prepared(prepared, renderer, why)


def load(path: str | Path, features: str, progress: Progress | None = None,
         cancel: CancelToken | None = None) -> Loaded:
    """Read the scene folder ``path`` and its cached prepared result for ``features``."""
    from clr3d_core.prepare import load_prepared
    from clr3d_core.scene import load_scene
    from clr3d_core.scene.summary import scene_summary, summary_rows

    scene = load_scene(path)
    check(cancel)
    rows = tuple(summary_rows(scene_summary(scene)))
    check(cancel)
    prepared = load_prepared(scene.root, features)
    return Loaded(scene, rows, with_renderer(prepared) if prepared is not None else None)


def prepare(scene, features: str, preset: str = "fast", force: bool = False,
            iterations: int | None = None, voxel_size: float | None = None,
            progress: Progress | None = None, cancel: CancelToken | None = None) -> Prepared:
    """Fit the scene's field if it has none, then prepare it (see ``prepare_scene``;
    ``iterations`` / ``voxel_size`` override the preset's when given)."""
    from clr3d_core.prepare import prepare_scene

    extra = {k: v for k, v in (("iterations", iterations), ("voxel_size", voxel_size))
             if v is not None}
    prepared = prepare_scene(scene, features=features, preset=preset, force=force,
                             progress=progress, cancel=cancel, **extra)
    check(cancel)
    return with_renderer(prepared)


def _view(prepared: Prepared):
    """The scene's :class:`~clr3d_core.prepare.PreparedView`, made once per prepared scene so
    that its concept-matching cache carries over between questions and heatmaps."""
    from clr3d_core.prepare import PreparedView

    view = prepared.views.get("view")
    if view is None:
        view = prepared.views.setdefault("view", PreparedView(prepared.prepared))
    return view


def ask(prepared: Prepared, question: str, parser: str = "grammar",
        progress: Progress | None = None, cancel: CancelToken | None = None):
    """Answer ``question`` on the prepared scene; returns a ``clr3d_core.prepare.Answer``
    (whose ``error`` says why when the scene cannot answer it); a question the parser cannot
    read raises its ``ParseError`` (an InputError listing examples)."""
    from clr3d_core.prepare import ask as ask_prepared

    return ask_prepared(prepared.prepared, question, parser=parser, view=_view(prepared))


def concept_heat(scene, prepared: Prepared, concept: str, progress: Progress | None = None,
                 cancel: CancelToken | None = None):
    """(V,) float32 per-vertex relevancy of ``concept`` on the prepared mesh, in [0, 1]
    (:func:`clr3d_core.render.heat.concept_heat`, reusing the window's concept-matching view)."""
    from clr3d_core.render.heat import concept_heat as heat_of

    return heat_of(scene, prepared.prepared, concept, view=_view(prepared), progress=progress,
                   cancel=cancel)


def export(prepared, folder: str | Path, by: str, fmt: str, force: bool = False,
           progress: Progress | None = None, cancel: CancelToken | None = None) -> dict:
    """Write segmented meshes of the PreparedScene ``prepared`` into ``folder``; returns the
    exporter's summary (``out``, ``by``, ``format``, ``parts``, ``files``, ``manifest``)."""
    try:
        from clr3d_core.export import ExportConfig, export_prepared
    except ImportError as exc:
        raise RuntimeError(f"exporting needs clr3d_core.export, which cannot be imported "
                           f"({exc})") from None
    result = export_prepared(prepared, Path(folder), ExportConfig(by=by, format=fmt),
                             force=force, progress=progress, cancel=cancel)
    return result.to_dict()


# --- what the panels list (cheap, GUI thread) ---------------------------------------------------

def layer_rows(prepared: Prepared) -> dict[str, list[tuple[int, str, tuple[int, int, int]]]]:
    """Per layer ("concept", "instance", "room"), ``(id, name, colour)`` of what the mesh holds,
    named and coloured as the renderer draws them."""
    import numpy as np

    p, r = prepared.prepared, prepared.renderer
    concept_ids = [int(k) for k in np.unique(p.mesh.concept) if k >= 0]
    rows: dict[str, list] = {"concept": [], "instance": [], "room": []}
    ids = {"concept": concept_ids, "instance": [i.id for i in p.instances],
           "room": [room.id for room in p.rooms]}
    for layer, idents in ids.items():
        for ident in idents:
            if r is not None:
                rows[layer].append((ident, r.label_name(layer, ident), r.label_color(layer, ident)))
            else:
                rows[layer].append((ident, _plain_name(p, layer, ident), (150, 150, 150)))
    return rows


def _plain_name(p, layer: str, ident: int) -> str:
    if layer == "concept":
        return p.mesh.concept_names[ident]
    if layer == "instance":
        return f"{p.instance(ident).label} {ident}"
    return next((f"{room.type} {room.id}" for room in p.rooms if room.id == ident), str(ident))


def best_frame(prepared: Prepared, scene, ids, per_instance: int = 200) -> int | None:
    """Index of the scene frame that sees most of the instances ``ids`` (up to
    ``per_instance`` of each one's voxel points, else its box centre; each instance alike), or
    None."""
    from clr3d_core.render import Camera, best_view, instance_targets

    points, owners = instance_targets([prepared.prepared.instance(int(i)) for i in ids],
                                      per_instance)
    posed = [k for k, f in enumerate(scene.frames) if f.c2w is not None]
    if not len(points) or not posed:
        return None
    cameras = [Camera.from_frame(scene.frames[k]) for k in posed]
    return posed[best_view(prepared.renderer, cameras, points, owners)]


def known_concepts(prepared) -> list[str]:
    """Words to complete in the question box: the scene's labels, its instances' labels, its
    room types and the default vocabulary."""
    from clr3d_core.grounding.concepts import default_vocabulary

    words = {*prepared.label_names, *prepared.mesh.concept_names,
             *(i.label for i in prepared.instances), *(r.type for r in prepared.rooms),
             *default_vocabulary()}
    return sorted(w.replace("_", " ") for w in words if w)


def room_members(prepared) -> dict[int, tuple[int, ...]]:
    """Room id -> ids of the instances in it."""
    out: dict[int, list[int]] = {}
    for inst in prepared.instances:
        out.setdefault(int(inst.room), []).append(int(inst.id))
    return {r: tuple(ids) for r, ids in out.items()}
