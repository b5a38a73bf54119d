"""The prepared-scene cache: ``SCENE/.clr3d/prepared/<features>/prepared.npz`` + ``.json``.

The ``.npz`` holds the arrays (voxel points/labels/instances, the labelled mesh and, for
``lseg`` labels, the instances' likeness to each label), the
``.json`` the tables (label names, instances, rooms, notes) and the *key* the result was built
for: the field checkpoint's size and modification time (``{"checkpoint": null}`` when the scene
has no checkpoint, e.g. a prepared scene built directly from voxels), the features (and the
identity of their weights, :func:`~clr3d_core.features.extractors.extractor_key`), the method,
the superpoint pooling settings of the features, the context head's weights, the shipped size
prior (:func:`~clr3d_core.segment.prior.default_prior_key`), the fusion and segmentation
settings (:class:`~clr3d_core.features.fusion.FusionConfig`,
:class:`~clr3d_core.segment.SegmentConfig`), the instance-box rule
(:class:`~clr3d_core.prepare.boxes.BoxConfig`), the rule of objects resting on a support
(:class:`~clr3d_core.prepare.resting.RestingConfig`) and the format version. :func:`load_prepared`
returns None when the files are missing, unreadable or built for another key, so a stale cache
is rebuilt rather than trusted.
Arrays are read with ``allow_pickle=False``.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..reason.sceneview import Instance, Room
from ..storage import write_json, write_npz
from .structures import LabelledMesh, PreparedScene

log = logging.getLogger(__name__)

FORMAT_VERSION = 11  # 3: instance boxes from prepare.boxes (contact-trimmed top); 4: likeness;
# 5: the surface height of instances with a top surface; 6: objects resting on a support (lseg);
# 7: the surface height of flat categories (a rug); 8: their box ends at that surface;
# 9: thin categories' boxes one cell deep; 10: only where that depth is horizontal; 11: a
# resting piece's foot ends at the rise (resting._down_to_surface)
FEATURES = ("lseg", "semantic")
_ARRAYS = ("points", "labels", "node_instance", "mesh_vertices", "mesh_faces", "mesh_colors",
           "mesh_concept", "mesh_instance", "mesh_room")


def prepared_dir(scene_root: str | Path, features: str) -> Path:
    """``SCENE/.clr3d/prepared/<features>/``."""
    if features not in FEATURES:
        raise InputError(f"unknown pixel features {features!r}; choose {' or '.join(FEATURES)}")
    return Path(scene_root) / ".clr3d" / "prepared" / features


def current_key(scene_root: str | Path, features: str, method: str) -> dict:
    """The key a valid cache of this scene, features and method must carry."""
    from ..features.extractors import extractor_key
    from ..features.fusion import FusionConfig
    from ..field.checkpoint import checkpoint_path
    from ..field.scene_field import checkpoint_key
    from ..grounding.context_head import default_head_key
    from ..grounding.superpoints import superpoint_preset
    from ..options import config_key
    from ..segment import SegmentConfig
    from ..segment.prior import default_prior_key
    from .boxes import BoxConfig
    from .resting import RestingConfig
    from .room_types import room_types_key

    ckpt = checkpoint_path(scene_root)
    field = checkpoint_key(ckpt) if ckpt.is_file() else {"checkpoint": None}
    return {**field, **extractor_key(features), "features": features, "method": method,
            "superpoints": superpoint_preset(features).key(), **default_head_key(features),
            **default_prior_key(),
            "fusion": FusionConfig().key(), "segment": config_key(SegmentConfig()),
            "boxes": config_key(BoxConfig()), "resting": config_key(RestingConfig()),
            **room_types_key(),
            "version": FORMAT_VERSION}


def save_prepared(prepared: PreparedScene) -> Path:
    """Write ``prepared`` into its cache folder (atomically, arrays first); returns the .json."""
    folder = prepared_dir(prepared.root, prepared.features)
    m = prepared.mesh
    write_npz(folder / "prepared.npz", points=prepared.points, labels=prepared.labels,
              node_instance=prepared.node_instance, mesh_vertices=m.vertices,
              mesh_faces=m.faces, mesh_colors=m.colors, mesh_concept=m.concept,
              mesh_instance=m.instance, mesh_room=m.room,
              **({} if prepared.instance_likeness is None
                 else {"instance_likeness": prepared.instance_likeness}))
    table = {
        "key": current_key(prepared.root, prepared.features, prepared.method),
        "voxel_size": prepared.voxel_size,
        "label_names": list(prepared.label_names),
        "concept_names": list(m.concept_names),
        "instances": [{"id": i.id, "label": i.label, "room": i.room,
                       "box_min": list(i.box_min), "box_max": list(i.box_max),
                       "surface": i.surface}
                      for i in prepared.instances],
        "rooms": [{"id": r.id, "type": r.type, "polygon": [list(p) for p in r.floor_polygon]}
                  for r in prepared.rooms],
        "notes": list(prepared.notes),
    }
    path = folder / "prepared.json"
    write_json(path, table)
    return path


def load_prepared(scene_root: str | Path, features: str = "lseg",
                  method: str | None = None) -> PreparedScene | None:
    """The cached prepared scene, or None when missing, unreadable or stale.

    method : the instance method it must have been built with; None accepts the cached one.
    """
    folder = prepared_dir(scene_root, features)
    table_path, arrays_path = folder / "prepared.json", folder / "prepared.npz"
    if not (table_path.is_file() and arrays_path.is_file()):
        return None
    try:
        table = json.loads(table_path.read_text())
        key = table["key"]
        if key != current_key(scene_root, features, method or key.get("method", "")):
            log.info("the prepared cache %s is stale", folder)
            return None
        with np.load(arrays_path, allow_pickle=False) as z:
            arr = {name: z[name] for name in _ARRAYS}
            if "instance_likeness" in z.files:
                arr["instance_likeness"] = z["instance_likeness"].astype(np.float32)
        return _from_tables(Path(scene_root), features, key["method"], table, arr)
    except (OSError, ValueError, KeyError, TypeError, InputError) as exc:
        log.warning("ignoring an unreadable prepared cache %s (%s)", folder, exc)
        return None


def _from_tables(root: Path, features: str, method: str, table: dict, arr: dict
                 ) -> PreparedScene:
    points = arr["points"].astype(np.float64)
    node_instance = arr["node_instance"].astype(np.int64)
    instances = []
    for rec in table["instances"]:
        inst_id = int(rec["id"])
        instances.append(Instance(inst_id, str(rec["label"]), int(rec["room"]),
                                  tuple(map(float, rec["box_min"])),
                                  tuple(map(float, rec["box_max"])),
                                  points[node_instance == inst_id],
                                  None if rec["surface"] is None else float(rec["surface"])))
    rooms = tuple(Room(int(r["id"]), str(r["type"]), tuple(tuple(map(float, p))
                                                            for p in r["polygon"]))
                  for r in table["rooms"])
    mesh = LabelledMesh(arr["mesh_vertices"].astype(np.float64),
                        arr["mesh_faces"].astype(np.int64), arr["mesh_colors"].astype(np.uint8),
                        arr["mesh_concept"].astype(np.int64),
                        arr["mesh_instance"].astype(np.int64), arr["mesh_room"].astype(np.int64),
                        tuple(table["concept_names"]))
    return PreparedScene(root, features, method, points, float(table["voxel_size"]),
                         arr["labels"].astype(np.int64), tuple(table["label_names"]),
                         node_instance, tuple(instances), rooms, mesh,
                         tuple(table.get("notes", ())), arr.get("instance_likeness"))
