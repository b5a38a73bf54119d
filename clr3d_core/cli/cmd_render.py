"""``clr3d render SCENE --out PNG``: an offscreen picture of a prepared scene, optionally with a
question's answer highlighted or a typed concept's heatmap.

The scene is prepared first (:func:`clr3d_core.prepare.prepare_scene`; reused from its cache).
``--question`` asks it and draws the answer's instances in ``highlight`` mode with the question
and answer as the title; ``--concept`` draws the concept's per-vertex probability in ``heatmap``
mode. The camera is scene frame ``--view N``, an ``--orbit AZ,EL`` around the mesh (seen from
outside: surfaces labelled "ceiling" are left out), or by default the frame that sees most of
the highlighted instances (or hot vertices), else the frame that sees the most instances.
"""

from __future__ import annotations

import argparse
from typing import Any

from .command import Command, ProgressBar

DEFAULT_ORBIT_SIZE = (640, 480)
_MAX_TARGETS = 256  # hot vertices tried when choosing the view of a heatmap


def _add_arguments(p: argparse.ArgumentParser) -> None:
    from ..render import MODES

    p.add_argument("scene", help="scene folder")
    what = p.add_mutually_exclusive_group()
    what.add_argument("--question", default=None,
                      help="ask this question and highlight its answer (mode highlight)")
    what.add_argument("--concept", default=None,
                      help="show this concept's relevancy heatmap (mode heatmap)")
    p.add_argument("--mode", choices=MODES, default=None,
                   help="render mode (default: highlight with --question, heatmap with "
                        "--concept, else colour)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--view", type=int, default=None, metavar="N",
                       help="render from scene frame N's camera (default: the frame that sees "
                            "most of what is highlighted, else the one that sees the most "
                            "instances)")
    where.add_argument("--orbit", default=None, metavar="AZ,EL",
                       help="render from an orbit around the scene: azimuth and elevation in "
                            "degrees, e.g. 30,45")
    p.add_argument("--size", default=None, metavar="WxH",
                   help="image size (default: the frame's size; 640x480 for --orbit)")
    p.add_argument("--out", required=True, help="write the PNG here")
    p.add_argument("--features", choices=("lseg", "semantic"), default="lseg",
                   help="pixel features the scene is prepared with (default lseg)")
    p.add_argument("--iterations", type=int, default=None,
                   help="field iterations when the scene has no field yet (preset 'fast')")
    p.add_argument("--force", action="store_true", help="replace an existing --out file")


def _parse_orbit(text: str) -> tuple[float, float]:
    from ..errors import InputError

    parts = text.split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        return float(parts[0]), float(parts[1])
    except ValueError:
        raise InputError(f"--orbit must be 'AZIMUTH,ELEVATION' in degrees, e.g. 30,45, "
                         f"not {text!r}") from None


def _parse_size(text: str | None) -> tuple[int, int] | None:
    from ..datagen.generate import parse_size
    from ..errors import InputError

    if text is None:
        return None
    size = parse_size(text)
    if size[0] < 8 or size[1] < 8 or size[0] * size[1] > 4096 * 4096:
        raise InputError(f"--size {text}: choose between 8x8 and 4096x4096 pixels")
    return size


def _camera(args, scene, prepared, renderer, size, orbit, targets, target_instances):
    """(camera, frame position or None, orbit or None, hidden) for the command's options."""
    import numpy as np

    from ..errors import InputError
    from ..render import Camera, best_view, overview_view

    if orbit is not None:
        az, el = orbit
        v = prepared.mesh.vertices
        if len(v) == 0:
            raise InputError("the prepared scene's mesh is empty; nothing to orbit",
                             scene.root)
        lo, hi = v.min(axis=0), v.max(axis=0)
        radius = max(float(np.linalg.norm(hi - lo)), 1e-3)
        w, h = size or DEFAULT_ORBIT_SIZE
        hidden = tuple(("concept", name) for name in prepared.mesh.concept_names
                       if name == "ceiling")
        return Camera.orbit((lo + hi) / 2, radius, az, el, w, h), None, [az, el], hidden
    posed = [i for i, f in enumerate(scene.frames) if f.c2w is not None]  # positions
    if not posed:
        raise InputError("the scene has no camera poses; use --orbit AZ,EL", scene.root)
    if args.view is not None:
        position = args.view
    else:
        cams = [Camera.from_frame(scene.frames[i]) for i in posed]
        best = (best_view(renderer, cams, targets, target_instances) if len(targets)
                else overview_view(renderer, cams, prepared.instances))
        position = posed[best]
    cam = Camera.from_frame(scene.frames[position])
    if size is not None:
        cam = cam.resized(*size)
    return cam, position, None, ()


def _run(args: argparse.Namespace) -> dict[str, Any]:
    import time
    from pathlib import Path

    import numpy as np

    from ..errors import InputError, OutputExistsError
    from ..prepare import ask, prepare_scene
    from ..render import MeshRenderer, instance_targets, picture_with_legend
    from ..render.heat import concept_heat
    from ..scene import load_scene
    from ..storage import write_png

    out = Path(args.out)
    if out.suffix.lower() != ".png":
        raise InputError("--out must name a .png file", out)
    if out.exists() and not args.force:
        raise OutputExistsError("already exists (use --force to replace it)", out)
    if out.is_dir():
        raise InputError("--out is a folder; name a .png file", out)
    size = _parse_size(args.size)
    orbit = _parse_orbit(args.orbit) if args.orbit is not None else None
    if args.mode == "heatmap" and args.concept is None:
        raise InputError("mode heatmap needs --concept WORD")
    scene = load_scene(args.scene)
    if args.view is not None and not 0 <= args.view < len(scene.frames):
        raise InputError(f"--view must lie in 0..{len(scene.frames) - 1}", scene.root)
    with ProgressBar("prepare") as bar:
        prepared = prepare_scene(scene, features=args.features, iterations=args.iterations,
                                 progress=bar)
    renderer = MeshRenderer.from_prepared(prepared)
    mode, title, answer, heat = args.mode, "", None, None
    highlight: tuple[int, ...] = ()
    targets, target_instances = np.zeros((0, 3)), None
    if args.question is not None:
        answer = ask(prepared, args.question)
        highlight = tuple(int(i) for i in answer.highlight)
        mode = mode or "highlight"
        title = f"{args.question} -> {answer.answer}"
        known = {i.id: i for i in prepared.instances}
        targets, target_instances = instance_targets([known[i] for i in highlight if i in known])
    elif args.concept is not None:
        with ProgressBar("features") as bar:
            heat = concept_heat(scene, prepared, args.concept, iterations=args.iterations,
                                progress=bar)
        mode = mode or "heatmap"
        title = f"{args.concept} (max probability {float(heat.max(initial=0.0)):.2f})"
        hot = np.flatnonzero(heat >= 0.5)
        if len(hot) > _MAX_TARGETS:
            hot = hot[np.linspace(0, len(hot) - 1, _MAX_TARGETS).astype(int)]
        targets = prepared.mesh.vertices[hot]
    mode = mode or "colour"
    cam, view, orbit, hidden = _camera(args, scene, prepared, renderer, size, orbit, targets,
                                       target_instances)
    if mode == "highlight":
        import scipy.ndimage  # noqa: F401 - a one-off import; ms_render times the render alone
    t0 = time.perf_counter()
    rendering = renderer.render(cam, mode, highlight=highlight, heat=heat, hidden=hidden)
    ms = (time.perf_counter() - t0) * 1e3
    write_png(out, picture_with_legend(rendering, title=title))
    result = {"scene": str(scene.root), "out": str(out), "mode": mode, "view": view,
              "orbit": orbit, "size": [cam.width, cam.height], "highlight": list(highlight),
              "legend": [name for name, _ in rendering.legend], "ms_render": round(ms, 2)}
    if answer is not None:
        result.update({"question": args.question, "answer": answer.answer,
                       "error": answer.error})
    if args.concept is not None:
        result["concept"] = args.concept
    return result


def _describe(r: dict[str, Any]) -> str:
    where = f"frame {r['view']}" if r["view"] is not None else \
        f"orbit azimuth {r['orbit'][0]:g}, elevation {r['orbit'][1]:g}"
    lines = [f"{r['mode']} picture from {where} ({r['size'][0]}x{r['size'][1]}, "
             f"{r['ms_render']:.1f} ms) -> {r['out']}"]
    if "answer" in r:
        lines.append(f"  {r['question']} -> {r['answer']}"
                     + (f" ({r['error']})" if r.get("error") else ""))
        lines.append(f"  highlighted instances: {r['highlight'] or 'none'}")
    if r["legend"]:
        lines.append(f"  legend: {', '.join(r['legend'])}")
    return "\n".join(lines)


COMMAND = Command(
    name="render",
    help="render a prepared scene offscreen: colours, labels, an answer's highlight, a "
         "concept heatmap or depth",
    add_arguments=_add_arguments,
    run=_run,
    describe=_describe,
)
