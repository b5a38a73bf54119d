"""``clr3d bench render``: milliseconds per offscreen picture of a house-sized labelled mesh.

The mesh is a procedurally generated house (:func:`clr3d_core.datagen.house.build_house`, level
``--level``, seed ``--seed``) turned into a :class:`~clr3d_core.prepare.structures.LabelledMesh`
from its ground truth (objects are instances, structures are not; concepts are the labels),
optionally subdivided until no edge is longer than ``--max-edge`` metres, which gives the
density of a mesh extracted from a field (a 4 cm marching-cubes mesh has ~4 cm edges). Cameras
stand at 1.5 m in the middle of every room and look around in 12 yaws, as the capture agent does.

Figures (JSON keys): ``triangles``, ``vertices``, ``build_ms`` (ray-casting scene and its first
cast), ``ms_per_frame`` per mode (median wall time over the cameras and ``--repeats``),
``cpu_ms_per_frame`` (the same in process CPU time, all threads: a figure that other load on the
machine disturbs less), ``size``.
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np

from ..eval.registry import Benchmark, register


def house_labelled_mesh(house, max_edge: float | None = None):
    """The :class:`LabelledMesh` of a generated :class:`~clr3d_core.datagen.structures.House`
    (world frame), subdivided to edges of at most ``max_edge`` metres when given."""
    from ..prepare.structures import LabelledMesh

    gt = house.ground_truth
    records = {o.id: o for o in (*gt.structures, *gt.objects)}
    objects = {o.id for o in gt.objects}
    names = tuple(sorted({o.label for o in records.values()}))
    vertices = np.asarray(house.mesh.vertices, np.float64)
    faces = np.asarray(house.mesh.faces, np.int64)
    face_ids = np.asarray(house.face_ids, np.int64)
    colors = np.asarray(house.mesh.colors, np.float64)
    if max_edge is not None:
        from trimesh.remesh import subdivide_to_size

        vertices, faces, index = subdivide_to_size(vertices, faces, max_edge, max_iter=20,
                                                   return_index=True)
        face_ids = face_ids[index]
        # a vertex takes the mean corner colour of the original face it came from (the house's
        # parts are single-coloured, so this is exact)
        face_rgb = colors[np.asarray(house.mesh.faces, np.int64)].mean(axis=1)
        colors = np.zeros((len(vertices), 3))
        colors[faces.reshape(-1)] = np.repeat(face_rgb[index], 3, axis=0)
    vertex_id = np.zeros(len(vertices), np.int64)
    vertex_id[faces.reshape(-1)] = np.repeat(face_ids, 3)
    concept = np.array([names.index(records[i].label) if i in records else -1
                        for i in range(int(vertex_id.max(initial=0)) + 1)], np.int64)
    room = np.array([records[i].room if i in records else -1
                     for i in range(len(concept))], np.int64)
    is_object = np.isin(np.arange(len(concept)), sorted(objects))
    return LabelledMesh(
        vertices, faces, np.clip(np.rint(colors * 255), 0, 255).astype(np.uint8),
        concept[vertex_id], np.where(is_object[vertex_id], vertex_id, -1), room[vertex_id],
        names)


def room_cameras(house, width: int, height: int, yaws: int = 12):
    """Cameras at 1.5 m over each room's polygon centre, ``yaws`` directions each, 90 degrees
    horizontal field of view."""
    from .camera import Camera, look_at

    f = (width / 2.0) / np.tan(np.radians(45.0))
    K = np.array([[f, 0.0, (width - 1) / 2.0], [0.0, f, (height - 1) / 2.0], [0.0, 0.0, 1.0]])
    cams = []
    for r in house.ground_truth.rooms:
        c = np.asarray(r.floor_polygon, np.float64).mean(axis=0)
        eye = np.array([c[0], c[1], r.floor_z + 1.5])
        for k in range(yaws):
            a = 2 * np.pi * k / yaws
            cams.append(Camera(K, look_at(eye, eye + (np.cos(a), np.sin(a), 0.0)), width,
                               height))
    return cams


def _add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--level", default="house", choices=("single-room", "multi-room", "house"),
                   help="generated scene level (default house)")
    p.add_argument("--seed", type=int, default=0, help="house seed")
    p.add_argument("--size", default="320x240", help="picture size WxH (default 320x240)")
    p.add_argument("--max-edge", type=float, default=None,
                   help="subdivide the mesh to edges of at most this many metres (0.04: the "
                        "density of a 4 cm field mesh)")
    p.add_argument("--cameras", type=int, default=24, help="cameras timed (default 24)")
    p.add_argument("--repeats", type=int, default=2, help="renders per camera and mode")


def run(args: argparse.Namespace) -> dict[str, Any]:
    from ..datagen.config import HouseConfig
    from ..datagen.generate import parse_size
    from ..datagen.house import build_house
    from ..errors import InputError
    from .renderer import MODES, MeshRenderer

    if args.cameras < 1 or args.repeats < 1:
        raise InputError("--cameras and --repeats must be at least 1")
    w, h = parse_size(args.size)
    house = build_house(HouseConfig(level=args.level, seed=args.seed))
    mesh = house_labelled_mesh(house, args.max_edge)
    cams = room_cameras(house, w, h)
    cams = [cams[i] for i in np.linspace(0, len(cams) - 1, min(args.cameras, len(cams))
                                         ).astype(int)]
    t0 = time.perf_counter()
    renderer = MeshRenderer(mesh)
    renderer.render(cams[0], "colour")
    build_ms = (time.perf_counter() - t0) * 1e3
    some = tuple(int(i) for i in np.unique(mesh.instance[mesh.instance >= 0])[:3])
    heat = (mesh.vertices[:, 2] / max(float(mesh.vertices[:, 2].max()), 1e-6)).clip(0, 1)
    per_mode, cpu_mode = {}, {}
    for mode in MODES:
        times, cpu = [], []
        for cam in cams:
            for _ in range(args.repeats):
                t, c = time.perf_counter(), time.process_time()
                renderer.render(cam, mode, highlight=some, heat=heat)
                times.append((time.perf_counter() - t) * 1e3)
                cpu.append((time.process_time() - c) * 1e3)
        per_mode[mode] = round(float(np.median(times)), 2)
        cpu_mode[mode] = round(float(np.median(cpu)), 2)
    return {"level": args.level, "seed": args.seed, "size": [w, h],
            "triangles": mesh.n_faces, "vertices": mesh.n_vertices,
            "cameras": len(cams), "repeats": args.repeats, "build_ms": round(build_ms, 1),
            "ms_per_frame": per_mode, "cpu_ms_per_frame": cpu_mode}


def _describe(r: dict[str, Any]) -> str:
    lines = [f"{r['level']} seed {r['seed']}: {r['triangles']} triangles, {r['vertices']} "
             f"vertices; scene built and first cast in {r['build_ms']:.0f} ms",
             f"ms per {r['size'][0]}x{r['size'][1]} picture (median of {r['cameras']} cameras "
             f"x {r['repeats']}):"]
    lines += [f"  {mode:9s} {ms:8.2f} ms wall, {r['cpu_ms_per_frame'][mode]:8.2f} ms cpu (all "
              f"threads)" for mode, ms in r["ms_per_frame"].items()]
    return "\n".join(lines)


BENCHMARK = register(Benchmark(
    name="render",
    help="milliseconds per offscreen picture of a generated house's labelled mesh",
    add_arguments=_add_arguments,
    run=run,
    describe=_describe,
))
