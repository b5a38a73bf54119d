"""Encoding mesh parts as PLY, OBJ and GLB bytes (written with trimesh).

- ``ply``: binary little-endian PLY, one file per part, ``uchar red green blue`` per vertex.
- ``obj``: Wavefront OBJ, one file per part, vertex colours on the vertex lines
  (``v x y z r g b`` with r, g, b in 0..1, the common extension MeshLab and trimesh read), an
  ``o <name>`` line, no material file.
- ``glb``: binary glTF 2.0, one file for all parts. The part meshes keep world coordinates
  (metres, z up) in their buffers; they hang under one root node, :data:`GLB_ROOT`, whose
  matrix :data:`Z_UP_TO_Y_UP` turns the z-up world into glTF's y-up axes, so viewers show the
  scene upright. Each part is one node and one mesh named after the part, vertex colours in
  ``COLOR_0``.

Vertex order and count are kept exactly (no merging), so a part reloaded with
``trimesh.load(path, process=False)`` has the manifest's counts. trimesh is imported lazily.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from .groups import MeshPart

GLB_ROOT = "world_z_up"
"""Name of the GLB root node that holds every part."""

Z_UP_TO_Y_UP = np.array([[1.0, 0.0, 0.0, 0.0],
                         [0.0, 0.0, 1.0, 0.0],
                         [0.0, -1.0, 0.0, 0.0],
                         [0.0, 0.0, 0.0, 1.0]])
"""(4, 4) float64: world (x, y, z) z-up -> glTF (x, z, -y) y-up, a rotation of -90° about x."""


def _trimesh(part: MeshPart):
    import trimesh

    colors = np.concatenate([part.colors, np.full((part.n_vertices, 1), 255, np.uint8)], axis=1)
    return trimesh.Trimesh(vertices=part.vertices, faces=part.faces, vertex_colors=colors,
                           process=False, validate=False)


def ply_bytes(part: MeshPart) -> bytes:
    """The part as a binary PLY with per-vertex RGB."""
    from trimesh.exchange.ply import export_ply

    return export_ply(_trimesh(part), encoding="binary", vertex_normal=False)


def obj_bytes(part: MeshPart) -> bytes:
    """The part as an OBJ with ``v x y z r g b`` lines and ``o <name>``; no .mtl."""
    from trimesh.exchange.obj import export_obj

    text = export_obj(_trimesh(part), include_normals=False, include_color=True,
                      include_texture=False, write_texture=False,
                      header=f"CLR3D export: {part.name} ({part.label}, id {part.id})")
    head, sep, body = text.partition("\nv ")
    return f"{head}\no {part.name}{sep}{body}".encode("utf-8")


def glb_bytes(parts: Sequence[MeshPart]) -> bytes:
    """Every part in one binary glTF scene: root :data:`GLB_ROOT`, one named node per part."""
    import trimesh
    from trimesh.exchange.gltf import export_glb

    scene = trimesh.Scene(base_frame="world")
    scene.graph.update(frame_from="world", frame_to=GLB_ROOT, matrix=Z_UP_TO_Y_UP)
    for part in parts:
        scene.add_geometry(_trimesh(part), node_name=part.name, geom_name=part.name,
                           parent_node_name=GLB_ROOT)
    return export_glb(scene, include_normals=False)


PER_PART: dict[str, Callable[[MeshPart], bytes]] = {"ply": ply_bytes, "obj": obj_bytes}
"""Formats that write one file ``<part name>.<format>`` per part."""

SCENE_FILE = {"glb": ("scene.glb", glb_bytes)}
"""Formats that write all parts into one file: format -> (file name, encoder)."""
