"""Segmented mesh export: one coloured mesh per instance, concept or room (issue 7).

Modules: :mod:`.config` (``ExportConfig``), :mod:`.groups` (splitting a
:class:`~clr3d_core.prepare.structures.LabelledMesh` into parts, the majority rule),
:mod:`.names` (safe part names), :mod:`.writers` (PLY / OBJ / GLB bytes via trimesh),
:mod:`.manifest` (``manifest.json``), :mod:`.exporter` (writing a folder safely).
"""

from .config import COLOURS, FORMATS, GROUPINGS, ExportConfig
from .exporter import ExportResult, export_mesh, export_prepared
from .groups import BACKGROUND, MeshPart, MeshSplit, face_groups, split_mesh, submesh
from .manifest import MANIFEST
from .names import safe_name, unique_names

__all__ = ["BACKGROUND", "COLOURS", "ExportConfig", "ExportResult", "FORMATS", "GROUPINGS", "MANIFEST",
           "MeshPart", "MeshSplit", "export_mesh", "export_prepared", "face_groups", "safe_name",
           "split_mesh", "submesh", "unique_names"]
