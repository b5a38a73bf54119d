"""The main job, end to end on a generated scene: what ``clr3d demo`` runs.

1. generate a demo scene (a single room, seed 0, 256x256 views) with its preview pictures;
2. prepare it (:func:`clr3d_core.prepare.prepare_scene`: fit the field, fuse pixel features,
   segment instances and rooms, extract the labelled mesh);
3. answer ``per_family`` questions of each family from the scene's ``questions.json`` (different
   templates first) and render each answer highlighted from the scene frame that sees the
   answer's objects best (each object alike; an answer about no object, from the overviews'
   frame);
4. render overviews (colour, concepts, instances, rooms) from the frame that sees most
   instances;
5. export the segmented meshes (one GLB with a node per instance, and its manifest);
6. write ``index.html`` (every question with the answer, the ground-truth answer and its picture)
   and ``contact_sheet.png`` (the pictures in a grid).

Everything goes under one output folder; an existing demo there is only replaced when asked.
"""

from __future__ import annotations

import html
import logging
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .errors import OutputExistsError
from .jobs import CancelToken, Progress, check, report
from .options import option

log = logging.getLogger(__name__)

RENDER_SIZE = (320, 240)
OVERVIEW_MODES = ("colour", "concept", "instance", "room")


@dataclass(frozen=True)
class DemoConfig:
    """What the demo runs."""

    seed: int = option(0, "seed of the generated demo scene")
    features: str = option("lseg", "pixel features: 'lseg' (default, reads no ground truth) or "
                                   "'semantic' (the scene's semantic masks, an oracle)")
    preset: str = option("fast", "field preset")
    per_family: int = option(2, "questions asked per question family")
    export_format: str = option("glb", "format of the exported meshes (ply, obj or glb)")
    views: int | None = option(None, "views of the demo scene (None: the level's default)")
    width: int = option(256, "image width of the demo scene (px)")
    height: int = option(256, "image height of the demo scene (px)")
    iterations: int | None = option(None, "field optimisation steps (None: the preset's)")

    def __post_init__(self) -> None:
        from .errors import InputError

        if self.features not in ("lseg", "semantic"):
            raise InputError(f"unknown pixel features {self.features!r}; choose lseg or "
                             f"semantic")
        if self.per_family < 1:
            raise InputError(f"per_family must be at least 1, got {self.per_family}")


def _pick_questions(questions: list, per_family: int) -> list:
    """``per_family`` questions of each family, distinct templates first, in file order."""
    picked = []
    for family in range(4):
        pool = [q for q in questions if q.family == family]
        firsts: dict[str, int] = {}
        for k, q in enumerate(pool):
            firsts.setdefault(q.template, k)
        order = sorted(range(len(pool)), key=lambda k: (firsts[pool[k].template] != k, k))
        picked += [pool[k] for k in order[:per_family]]
    return picked


def _contact_sheet(images: list[np.ndarray], columns: int = 4) -> np.ndarray:
    """The pictures in a grid (cells as large as the largest picture, white background)."""
    h = max(i.shape[0] for i in images)
    w = max(i.shape[1] for i in images)
    rows = (len(images) + columns - 1) // columns
    sheet = np.full((rows * h, min(columns, len(images)) * w, 3), 255, np.uint8)
    for k, img in enumerate(images):
        r, c = divmod(k, columns)
        sheet[r * h:r * h + img.shape[0], c * w:c * w + img.shape[1]] = img
    return sheet


def _index_html(title: str, sections: list[tuple[str, list[dict[str, str]]]]) -> str:
    parts = [f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(title)}"
             "</title><style>body{font-family:sans-serif;margin:2em}figure{display:inline-block;"
             "margin:0 1em 1em 0;vertical-align:top;max-width:340px}img{max-width:340px;"
             "border:1px solid #ccc}figcaption{font-size:90%}.wrong{color:#b00}"
             ".right{color:#070}</style></head><body>", f"<h1>{html.escape(title)}</h1>"]
    for heading, items in sections:
        parts.append(f"<h2>{html.escape(heading)}</h2>")
        for it in items:
            cls = f" class='{it['class']}'" if it.get("class") else ""
            parts.append(f"<figure><img src='{html.escape(it['src'])}' alt=''>"
                         f"<figcaption{cls}>{it['caption']}</figcaption></figure>")
    parts.append("</body></html>")
    return "\n".join(parts)


def run_demo(out: str | Path, cfg: DemoConfig | None = None, force: bool = False,
             progress: Progress | None = None, cancel: CancelToken | None = None
             ) -> dict[str, Any]:
    """Run the whole path into ``out`` (see the module docstring); returns what it wrote."""
    from .datagen.generate import GenerateConfig, generate_scene
    from .datagen.questions import read_questions
    from .export import ExportConfig, export_prepared
    from .prepare import PreparedView, ask_view, prepare_scene
    from .render import (Camera, MeshRenderer, best_view, instance_targets, overview_view,
                         picture_with_legend)
    from .scene import load_scene
    from .scene.folder import QUESTIONS_JSON
    from .storage import write_png, write_text

    cfg = cfg or DemoConfig()
    out = Path(out)
    index = out / "index.html"
    if index.exists() and not force:
        raise OutputExistsError("a demo was already written here (use --force to replace it)",
                                index)
    t0 = time.perf_counter()
    seconds: dict[str, float] = {}

    def lap(name: str, start: float) -> float:
        seconds[name] = round(time.perf_counter() - start, 2)
        return time.perf_counter()

    report(progress, 0, 5, "generating the demo scene")
    gen = generate_scene(GenerateConfig(level="single-room", seed=cfg.seed, views=cfg.views,
                                        width=cfg.width, height=cfg.height, preview=True),
                         out / "scene", overwrite=force)
    t = lap("generate", t0)
    check(cancel)
    scene = load_scene(out / "scene")
    report(progress, 1, 5, "fitting and preparing the scene")
    prepared = prepare_scene(scene, cfg.features, preset=cfg.preset,
                             iterations=cfg.iterations, force=force, cancel=cancel)
    t = lap("prepare", t)
    check(cancel)

    report(progress, 2, 5, "answering questions")
    renderer = MeshRenderer.from_prepared(prepared)
    cameras = [Camera.from_frame(f).resized(*RENDER_SIZE) for f in scene.frames]
    # the frame that sees the most instances: the overviews', and an answer's with nothing lit
    overview = overview_view(renderer, cameras, prepared.instances)
    view = PreparedView(prepared)
    pictures = out / "pictures"
    asked, items, images = [], [], []
    for k, q in enumerate(_pick_questions(read_questions(scene.root / QUESTIONS_JSON),
                                          cfg.per_family)):
        a = ask_view(view, q.question)
        pts, inst = instance_targets([prepared.instance(i) for i in a.highlight])
        cam_index = best_view(renderer, cameras, pts, inst) if len(pts) else overview
        rendering = renderer.render(cameras[cam_index], "highlight", highlight=a.highlight)
        right = a.answer == q.answer
        image = picture_with_legend(rendering, f"{q.question}  A: {a.answer}")
        name = f"q{k:02d}_{q.family_name}.png"
        write_png(pictures / name, image)
        images.append(image)
        asked.append({"question": q.question, "family": q.family_name, "answer": a.answer,
                      "truth": q.answer, "right": right, "highlight": list(a.highlight),
                      "program": a.program.to_text(), "view": cam_index,
                      "picture": str(pictures / name), "ms": round(a.ms, 2)})
        items.append({"src": f"pictures/{name}", "class": "right" if right else "wrong",
                      "caption": f"<b>{html.escape(q.question)}</b><br>answer "
                                 f"<b>{html.escape(a.answer)}</b> (truth {html.escape(q.answer)})"
                                 f"<br><code>{html.escape(a.program.to_text())}</code>"})
        check(cancel)
    t = lap("questions", t)

    report(progress, 3, 5, "rendering overviews")
    overview_items = []
    for mode in OVERVIEW_MODES:
        image = picture_with_legend(renderer.render(cameras[overview], mode), f"{mode} layer")
        name = f"overview_{mode}.png"
        write_png(pictures / name, image)
        images.append(image)
        overview_items.append({"src": f"pictures/{name}", "caption": f"{mode} layer"})
    for pic in gen.previews:
        overview_items.append({"src": str(Path(pic).relative_to(out)),
                               "caption": Path(pic).stem})
    t = lap("overviews", t)

    report(progress, 4, 5, "exporting meshes")
    exported = export_prepared(prepared, out / "meshes",
                               ExportConfig(by="instance", format=cfg.export_format),
                               force=force)
    t = lap("export", t)

    n_right = sum(q["right"] for q in asked)
    title = (f"CLR3D demo: {gen.scene_id}, {len(prepared.instances)} instances, "
             f"{n_right}/{len(asked)} answers right ({cfg.features} features)")
    mesh_items = [{"src": "pictures/overview_instance.png",
                   "caption": f"{len(exported.manifest['parts'])} meshes in "
                              f"<code>meshes/</code> ({cfg.export_format}), see "
                              f"<a href='meshes/manifest.json'>manifest.json</a>"}]
    write_text(index, _index_html(title, [("Questions", items), ("Scene", overview_items),
                                          ("Meshes", mesh_items)]))
    sheet = out / "contact_sheet.png"
    write_png(sheet, _contact_sheet(images))
    lap("pages", t)
    report(progress, 5, 5, "done")
    seconds["total"] = round(time.perf_counter() - t0, 2)
    return {"out": str(out), "scene": str(scene.root), "scene_id": gen.scene_id,
            "features": cfg.features, "instances": len(prepared.instances),
            "rooms": len(prepared.rooms), "questions": asked, "right": n_right,
            "meshes": exported.to_dict()["manifest"], "index": str(index),
            "contact_sheet": str(sheet), "seconds": seconds}
