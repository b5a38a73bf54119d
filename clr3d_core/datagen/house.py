"""Assembly of one procedural house: floor plan, structures, furniture -> :class:`House`.

``build_house(cfg)`` threads one ``np.random.default_rng(cfg.seed)`` through the floor plan
(:mod:`~clr3d_core.datagen.floorplan`), the building meshes
(:mod:`~clr3d_core.datagen.architecture`) and the furniture placement
(:mod:`~clr3d_core.datagen.furnish`), so the same config always gives the same house.

Instance ids start at 1 and follow the mesh order: per room its floor, ceiling and walls, then
doors, windows, then the objects in placement order. Every instance's faces are one contiguous
range of the house mesh (``mesh_faces``). Room ids are the room indices 0, 1, ...
"""

from __future__ import annotations

import logging

import numpy as np

from ..errors import SceneError
from ..scene.structures import GroundTruth, ObjectRecord, RoomRecord
from .architecture import build_structures
from .config import HouseConfig
from .floorplan import build_floorplan
from .furnish import furnish
from .placement import ObjectSource, catalog_source
from .structures import House, PartMesh

log = logging.getLogger(__name__)

MAX_INSTANCES = 65535
"""Instance ids must fit the 16-bit semantic images."""


def _record(iid: int, label: str, room: int, mesh: PartMesh, color, start: int,
            support: int | None = None, inside: int | None = None) -> ObjectRecord:
    lo, hi = mesh.bounds()
    return ObjectRecord(
        id=iid, label=label, room=int(room),
        box_min=tuple(float(v) for v in lo), box_max=tuple(float(v) for v in hi),
        color=tuple(float(c) for c in np.asarray(color, float)[:3]),
        mesh_faces=(start, start + len(mesh.faces)), support=support, inside=inside)


def build_house(cfg: HouseConfig, source: ObjectSource | None = None) -> House:
    """Generate the scene described by ``cfg``.

    Parameters
    ----------
    cfg : level, seed and generation parameters.
    source : where furniture comes from; the object catalog when None (tests may pass their own).

    Returns
    -------
    House in the world frame (metres, z up, floor z = 0): ``mesh``, ``face_ids`` (m,) int32 and
    the ground truth (rooms with CCW grid-line floor polygons, objects, structures).
    """
    if not isinstance(cfg, HouseConfig):
        raise SceneError(f"build_house needs a HouseConfig, not {type(cfg).__name__}")
    rng = np.random.default_rng(cfg.seed)
    plan = build_floorplan(cfg, rng)
    pieces = build_structures(plan, rng)
    placed, free = furnish(plan, cfg, catalog_source() if source is None else source, rng)

    n_instances = len(pieces) + len(placed)
    if n_instances > MAX_INSTANCES:
        raise SceneError(f"scene {cfg.scene_id} has {n_instances} instances, more than "
                         f"{MAX_INSTANCES}; lower the furniture density")
    meshes: list[PartMesh] = []
    ids: list[np.ndarray] = []
    structures, objects = [], []
    start = 0
    iid = 1
    for p in pieces:
        structures.append(_record(iid, p.label, p.room, p.mesh, p.color, start))
        meshes.append(p.mesh)
        ids.append(np.full(len(p.mesh.faces), iid, np.int32))
        start += len(p.mesh.faces)
        iid += 1
    first_object = iid
    for obj in placed:
        support = None if obj.support is None else first_object + obj.support
        inside = None if obj.inside is None else first_object + obj.inside
        objects.append(_record(iid, obj.label, obj.room, obj.mesh, obj.model.color, start,
                               support, inside))
        meshes.append(obj.mesh)
        ids.append(np.full(len(obj.mesh.faces), iid, np.int32))
        start += len(obj.mesh.faces)
        iid += 1

    rooms = tuple(RoomRecord(id=r.index, type=r.type,
                             floor_polygon=tuple((float(x), float(y)) for x, y in r.polygon),
                             floor_z=0.0, ceiling_z=float(plan.wall_height))
                  for r in plan.rooms)
    gt = GroundTruth(scene_id=cfg.scene_id, level=cfg.level, rooms=rooms, objects=tuple(objects),
                     structures=tuple(structures), seed=cfg.seed)
    mesh = PartMesh.concat(meshes)
    face_ids = np.concatenate(ids) if ids else np.zeros(0, np.int32)
    log.info("built %s: %d rooms, %d objects, %d structures, %d triangles; free floor %s",
             cfg.scene_id, len(rooms), len(objects), len(structures), len(mesh.faces),
             ", ".join(f"{k}:{v:.2f}" for k, v in free.items()))
    return House(mesh=mesh, face_ids=face_ids, ground_truth=gt)
