"""``scene.json`` (scene settings and the ground-truth scene graph) and ``semantic.json``.

``scene.json`` may hold only settings, only ground truth, or both:

* settings: ``"up_axis": "z" | "y"`` (the up axis of the poses in the folder; default depends on
  the layout), ``"metric_scale"`` (metres per source unit; when given, the scene is metric and
  camera positions are multiplied by it), ``"intrinsics"`` (``{"fx", "fy", "cx", "cy", "width",
  "height"}``, pixel-centre convention, for layouts that do not store intrinsics; ``fy``
  defaults to ``fx`` and ``cx, cy`` to the image centre).
* ground truth (present when the file has ``"objects"`` or ``"rooms"``): the schema of
  :class:`~clr3d_core.scene.structures.GroundTruth`. Boxes and floor polygons are in the CLR3D
  world frame (z up, metres), whatever the up axis of the poses.

``semantic.json`` maps instance ids to labels: ``{"<id>": "label", ...}``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import storage
from ..errors import SceneError
from .jsonfile import (as_array, expect_dict, expect_list, get_float, get_int, get_str,
                       read_json)
from .paths import relative_posix, resolve_in_root
from .structures import GroundTruth, Intrinsics, ObjectRecord, RoomRecord

FORMAT = "clr3d-scene"
VERSION = 1


@dataclass(frozen=True)
class SceneSettings:
    """Settings read from ``scene.json``.

    up_axis : "z", "y", or None when the file does not say (the layout's default applies).
    metric_scale : metres per source unit, or None when unknown.
    intrinsics : the raw ``"intrinsics"`` object (checked by the loader that uses it), or None.
    """

    up_axis: str | None = None
    metric_scale: float | None = None
    intrinsics: dict | None = None


def read_scene_settings(data: dict, path: Path) -> SceneSettings:
    """The settings part of a parsed ``scene.json`` object."""
    up = data.get("up_axis")
    if up is not None and up not in ("z", "y"):
        raise SceneError(f'up_axis must be "z" or "y", got {up!r}', path)
    scale = get_float(data, "metric_scale", path, default=None)
    if scale is not None and scale <= 0:
        raise SceneError(f"metric_scale must be positive, got {scale}", path)
    intr = data.get("intrinsics")
    if intr is not None:
        expect_dict(intr, path, "intrinsics")
    return SceneSettings(up_axis=up, metric_scale=scale, intrinsics=intr)


def has_ground_truth(data: dict) -> bool:
    """Whether a parsed ``scene.json`` object carries a scene graph."""
    return "objects" in data or "rooms" in data


def _vec(value: Any, n: int, path: Path, label: str) -> tuple[float, ...]:
    arr = as_array(value, (n,), path, label)
    if not np.all(np.isfinite(arr)):
        raise SceneError(f"{label} must be finite", path)
    return tuple(float(v) for v in arr)


def _optional_int(obj: dict, key: str, path: Path, where: str) -> int | None:
    return get_int(obj, key, path, where, default=None)


def _optional_seen(obj: dict, path: Path, where: str) -> float | None:
    seen = get_float(obj, "seen", path, where, default=None)
    if seen is not None and not seen >= 0.0:
        raise SceneError(f"{where}.seen must be a number >= 0, got {seen}", path)
    return seen


def _object(obj: Any, path: Path, where: str) -> ObjectRecord:
    obj = expect_dict(obj, path, where)
    box_min = _vec(obj.get("box_min"), 3, path, f"{where}.box_min")
    box_max = _vec(obj.get("box_max"), 3, path, f"{where}.box_max")
    if any(a > b for a, b in zip(box_min, box_max)):
        raise SceneError(f"{where}: box_min {list(box_min)} exceeds box_max {list(box_max)}", path)
    faces = obj.get("mesh_faces")
    if faces is not None:
        a, b = _vec(faces, 2, path, f"{where}.mesh_faces")
        if a != int(a) or b != int(b) or not 0 <= a <= b:
            raise SceneError(f"{where}.mesh_faces must be [start, stop] with 0 <= start <= stop",
                             path)
        faces = (int(a), int(b))
    color = obj.get("color")
    return ObjectRecord(
        id=get_int(obj, "id", path, where),
        label=get_str(obj, "label", path, where),
        room=get_int(obj, "room", path, where, default=-1),
        box_min=box_min,
        box_max=box_max,
        color=_vec(color, 3, path, f"{where}.color") if color is not None else (0.5, 0.5, 0.5),
        mesh_faces=faces,
        support=_optional_int(obj, "support", path, where),
        inside=_optional_int(obj, "inside", path, where),
        seen=_optional_seen(obj, path, where),
    )


def _room(obj: Any, path: Path, where: str) -> RoomRecord:
    obj = expect_dict(obj, path, where)
    poly = expect_list(obj.get("floor_polygon"), path, f"{where}.floor_polygon")
    pts = tuple(_vec(p, 2, path, f"{where}.floor_polygon[{i}]") for i, p in enumerate(poly))
    if len(pts) < 3:
        raise SceneError(f"{where}.floor_polygon needs at least 3 points, got {len(pts)}", path)
    floor_z = get_float(obj, "floor_z", path, where, default=0.0)
    ceiling_z = get_float(obj, "ceiling_z", path, where, default=2.7)
    if ceiling_z <= floor_z:
        raise SceneError(f"{where}: ceiling_z {ceiling_z} must be above floor_z {floor_z}", path)
    return RoomRecord(id=get_int(obj, "id", path, where), type=get_str(obj, "type", path, where),
                      floor_polygon=pts, floor_z=floor_z, ceiling_z=ceiling_z)


def ground_truth_from_dict(data: dict, path: Path, root: Path) -> GroundTruth:
    """Parse a ``scene.json`` object (already read) into a :class:`GroundTruth`."""
    data = expect_dict(data, path)
    fmt = data.get("format", FORMAT)
    if fmt != FORMAT:
        raise SceneError(f"format is {fmt!r}, expected {FORMAT!r}", path)
    version = get_int(data, "version", path, default=VERSION)
    if version > VERSION:
        raise SceneError(f"version {version} is newer than this CLR3D reads ({VERSION}); "
                         f"update CLR3D", path)
    rooms = tuple(_room(r, path, f"rooms[{i}]")
                  for i, r in enumerate(expect_list(data.get("rooms", []), path, "rooms")))
    objects = tuple(_object(o, path, f"objects[{i}]")
                    for i, o in enumerate(expect_list(data.get("objects", []), path, "objects")))
    structures = tuple(
        _object(o, path, f"structures[{i}]")
        for i, o in enumerate(expect_list(data.get("structures", []), path, "structures")))
    seen: set[int] = set()
    for rec in (*objects, *structures):
        if rec.id in seen:
            raise SceneError(f"instance id {rec.id} is used twice (ids must be unique across "
                             f"objects and structures)", path)
        seen.add(rec.id)
    room_ids = [r.id for r in rooms]
    if len(set(room_ids)) != len(room_ids):
        raise SceneError("room ids must be unique", path)
    mesh = data.get("mesh")
    mesh_path = resolve_in_root(mesh, root, path, "mesh") if mesh is not None else None
    seed = get_int(data, "seed", path, default=None)
    level = data.get("level", "")
    return GroundTruth(
        scene_id=get_str(data, "scene_id", path, default=Path(root).name),
        level=str(level) if level is not None else "",
        rooms=rooms, objects=objects, structures=structures, mesh_path=mesh_path, seed=seed)


def read_ground_truth(path: str | Path, root: str | Path) -> GroundTruth:
    """Read ``scene.json`` at ``path``; paths inside it resolve against the scene ``root``."""
    path = Path(path)
    return ground_truth_from_dict(read_json(path), path, Path(root))


def _object_dict(o: ObjectRecord) -> dict:
    return {"id": int(o.id), "label": o.label, "room": int(o.room),
            "box_min": [float(v) for v in o.box_min], "box_max": [float(v) for v in o.box_max],
            "color": [float(v) for v in o.color],
            "mesh_faces": list(map(int, o.mesh_faces)) if o.mesh_faces is not None else None,
            "support": o.support, "inside": o.inside,
            **({"seen": float(o.seen)} if o.seen is not None else {})}


def ground_truth_to_dict(gt: GroundTruth, root: str | Path | None = None) -> dict:
    """The ``scene.json`` object for ``gt`` (z up, metric scale 1).

    ``gt.mesh_path`` is written relative to ``root`` when it is absolute (``root`` is then
    required); a relative ``mesh_path`` is written as it is.
    """
    mesh = None
    if gt.mesh_path is not None:
        if Path(gt.mesh_path).is_absolute() and root is None:
            raise ValueError("ground_truth_to_dict: an absolute mesh_path needs root")
        mesh = relative_posix(Path(gt.mesh_path), Path(root) if root is not None else Path("."))
    return {
        "format": FORMAT, "version": VERSION, "scene_id": gt.scene_id, "level": gt.level,
        "seed": gt.seed, "up_axis": "z", "metric_scale": 1.0, "mesh": mesh,
        "rooms": [{"id": int(r.id), "type": r.type,
                   "floor_polygon": [[float(x), float(y)] for x, y in r.floor_polygon],
                   "floor_z": float(r.floor_z), "ceiling_z": float(r.ceiling_z)}
                  for r in gt.rooms],
        "objects": [_object_dict(o) for o in gt.objects],
        "structures": [_object_dict(o) for o in gt.structures],
    }


def write_ground_truth(path: str | Path, gt: GroundTruth) -> None:
    """Write ``scene.json`` atomically; the scene root is the file's folder."""
    path = Path(path)
    storage.write_json(path, ground_truth_to_dict(gt, root=path.parent))


def read_semantic_json(path: str | Path) -> dict[int, str]:
    """Instance id -> label from ``semantic.json`` (``{"<id>": "label"}``)."""
    path = Path(path)
    data = expect_dict(read_json(path), path)
    labels: dict[int, str] = {}
    for key, label in data.items():
        try:
            ident = int(key)
        except ValueError:
            raise SceneError(f"key {key!r} is not an integer instance id", path) from None
        if not isinstance(label, str) or not label:
            raise SceneError(f"label of id {key} must be a non-empty string", path)
        labels[ident] = label
    return labels


def write_semantic_json(path: str | Path, labels: Mapping[int, str]) -> None:
    """Write ``semantic.json`` atomically (ids sorted)."""
    storage.write_json(path, {str(int(k)): str(v) for k, v in sorted(labels.items())})


def settings_intrinsics(settings: SceneSettings, path: Path, width: int, height: int,
                        ) -> Intrinsics | None:
    """:class:`Intrinsics` from ``scene.json``'s ``"intrinsics"``, or None when not given.

    ``width``/``height`` (from the first image) fill in a missing ``width``/``height``; ``fy``
    defaults to ``fx``; ``cx, cy`` default to the image centre ``((w - 1) / 2, (h - 1) / 2)``
    (pixel-centre convention). ``hfov_deg`` may replace ``fx``.
    """
    intr = settings.intrinsics
    if intr is None:
        return None
    w = get_int(intr, "width", path, "intrinsics", default=width)
    h = get_int(intr, "height", path, "intrinsics", default=height)
    fx = get_float(intr, "fx", path, "intrinsics", default=None)
    if fx is None:
        hfov = get_float(intr, "hfov_deg", path, "intrinsics", default=None)
        if hfov is None or not 0 < hfov < 180:
            raise SceneError("intrinsics needs fx (pixels) or hfov_deg in (0, 180)", path)
        fx = float(0.5 * w / np.tan(np.radians(hfov) / 2))
    fy = get_float(intr, "fy", path, "intrinsics", default=fx)
    if fx <= 0 or fy <= 0 or w <= 0 or h <= 0:
        raise SceneError("intrinsics: fx, fy, width and height must be positive", path)
    return Intrinsics(fx=float(fx), fy=float(fy),
                      cx=get_float(intr, "cx", path, "intrinsics", default=(w - 1) / 2.0),
                      cy=get_float(intr, "cy", path, "intrinsics", default=(h - 1) / 2.0),
                      width=w, height=h)
