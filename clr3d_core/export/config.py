"""The export stage's configuration (one frozen dataclass, help text per field)."""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import InputError
from ..options import option

GROUPINGS = ("instance", "concept", "room")
"""What a part is: one object instance, one concept word, or one room."""

COLOURS = ("field", "label")
"""Vertex colours of the parts: the field's colours, or each part in its legend colour."""

FORMATS = ("ply", "obj", "glb")
"""``ply``/``obj``: one file per part; ``glb``: one scene file with one named node per part."""


@dataclass(frozen=True)
class ExportConfig:
    """How a prepared scene's labelled mesh is split into parts and written."""

    by: str = option("instance", "what a part is: 'instance' (one mesh per object instance), "
                                 "'concept' (one per concept word) or 'room' (one per room)")
    format: str = option("ply", "file format: 'ply' or 'obj' (one file per part, vertex colours) "
                                "or 'glb' (one scene file, one named node per part)")
    colours: str = option("field", "vertex colours: 'field' (the colours fitted from the "
                                   "images) or 'label' (each part in one colour, the one the "
                                   "renderer's legend gives its instance, concept or room)")
    background: bool = option(True, "also export the faces that belong to no part (walls, floor "
                                    "and unlabelled surface) as one 'background' part")

    def __post_init__(self) -> None:
        if self.by not in GROUPINGS:
            raise InputError(f"unknown grouping {self.by!r}; choose one of "
                             f"{', '.join(GROUPINGS)}")
        if self.colours not in COLOURS:
            raise InputError(f"unknown colouring {self.colours!r}; choose one of "
                             f"{', '.join(COLOURS)}")
        if self.format not in FORMATS:
            raise InputError(f"unknown export format {self.format!r}; choose one of "
                             f"{', '.join(FORMATS)}")
