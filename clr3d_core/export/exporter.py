"""Writing a split mesh into an export folder, safely.

Nothing already in the folder is overwritten unless asked (``force``): the first file of the
export that exists is named in the :class:`~clr3d_core.errors.OutputExistsError`. Everything is
written first into a temporary folder: a new (or empty) output folder is then renamed into place
whole (:func:`clr3d_core.storage.atomic_folder`); into a folder that already holds other files,
the finished files are renamed in one by one, ``manifest.json`` last, so a failed or cancelled
export leaves no file behind. With ``force``, files that an earlier export listed in its manifest
and this one does not write are removed, so the folder describes one export.
"""

from __future__ import annotations

import logging
import os
import shutil
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import InputError, OutputExistsError
from ..jobs import CancelToken, Progress, check, report
from ..prepare.structures import LabelledMesh, PreparedScene
from ..reason.sceneview import Instance, Room
from ..storage import atomic_folder, write_bytes, write_json
from .config import ExportConfig
from .groups import MeshSplit, split_mesh
from .manifest import MANIFEST, build_manifest, previous_export_files
from .writers import PER_PART, SCENE_FILE

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ExportResult:
    """What an export wrote.

    out : the export folder.
    split : the parts (meshes included).
    files : every file written into ``out``, the manifest last.
    manifest : the manifest as written.
    """

    out: Path
    split: MeshSplit
    files: tuple[Path, ...]
    manifest: dict[str, Any]

    @property
    def manifest_path(self) -> Path:
        return self.out / MANIFEST

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable summary: ``out``, ``by``, ``format``, ``manifest``, ``files``,
        ``parts`` (the manifest's part entries) and ``empty``."""
        return {"out": str(self.out), "by": self.manifest["by"],
                "format": self.manifest["format"], "manifest": str(self.manifest_path),
                "files": [str(f) for f in self.files], "parts": self.manifest["parts"],
                "empty": self.manifest["empty"]}


def _file_names(split: MeshSplit, fmt: str) -> dict[str, str]:
    if fmt in SCENE_FILE:
        name = SCENE_FILE[fmt][0]
        return {p.name: name for p in split.parts}
    return {p.name: f"{p.name}.{fmt}" for p in split.parts}


def _write_files(folder: Path, split: MeshSplit, files: dict[str, str], fmt: str,
                 progress: Progress | None, cancel: CancelToken | None) -> None:
    total = len(split.parts)
    if fmt in SCENE_FILE:
        name, encode = SCENE_FILE[fmt]
        check(cancel)
        write_bytes(folder / name, encode(split.parts))
        report(progress, total, total, name)
        return
    encode = PER_PART[fmt]
    for k, part in enumerate(split.parts):
        check(cancel)
        write_bytes(folder / files[part.name], encode(part))
        report(progress, k + 1, total, part.name)


def _move_in(stage: Path, out: Path, names: Sequence[str], stale: Sequence[str]) -> None:
    for name in names:
        os.replace(stage / name, out / name)
    for name in stale:
        path = out / name
        if path.is_file() and not path.is_symlink():
            path.unlink()
            log.info("removed %s of the previous export", path)


def export_mesh(mesh: LabelledMesh, out: str | Path, cfg: ExportConfig = ExportConfig(), *,
                instances: Sequence[Instance] = (), rooms: Sequence[Room] = (),
                scene: str = "", features: str = "", force: bool = False,
                progress: Progress | None = None,
                cancel: CancelToken | None = None) -> ExportResult:
    """Split ``mesh`` by ``cfg.by`` and write its parts and ``manifest.json`` into ``out``.

    Parameters
    ----------
    mesh : the labelled mesh, world frame (metres, z up).
    out : the export folder (created when missing; may hold other files).
    cfg : grouping, format, colouring and whether the background part is kept.
    instances, rooms : the scene's instances and rooms (labels, room types).
    scene, features : recorded in the manifest.
    force : overwrite files of the export that already exist in ``out``.

    Raises
    ------
    OutputExistsError
        When a file of the export exists in ``out`` and ``force`` is not set.
    InputError
        When ``out`` is a file, or the mesh has nothing to export.
    """
    out = Path(out).absolute()
    if out.exists() and not out.is_dir():
        raise InputError("is a file, not a folder to export into", out)
    split = split_mesh(mesh, cfg.by, instances, rooms, cfg.background, cfg.colours)
    if not split.parts:
        raise InputError(f"nothing to export: the mesh has {mesh.n_faces} faces and none of them "
                         f"belongs to a {cfg.by}" + ("" if cfg.background
                                                     else " (the background was left out)"),
                         scene or None)
    files = _file_names(split, cfg.format)
    names = [*sorted(set(files.values())), MANIFEST]
    existing = [n for n in names if os.path.lexists(out / n)] if out.exists() else []
    if existing and not force:
        raise OutputExistsError(f"already exists ({len(existing)} of the export's "
                                f"{len(names)} files do); use --force to overwrite",
                                out / existing[0])
    manifest = build_manifest(split, files, cfg.format, cfg.background, scene, features,
                              cfg.colours)
    if not out.exists() or not any(out.iterdir()):
        with atomic_folder(out, overwrite=False) as stage:
            _write_files(stage, split, files, cfg.format, progress, cancel)
            check(cancel)
            write_json(stage / MANIFEST, manifest)
    else:
        stale = [n for n in previous_export_files(out) if n not in names] if force else []
        stage = Path(tempfile.mkdtemp(prefix=".export.tmp-", dir=out))
        try:
            _write_files(stage, split, files, cfg.format, progress, cancel)
            check(cancel)
            write_json(stage / MANIFEST, manifest)
            _move_in(stage, out, names, stale)
        finally:
            shutil.rmtree(stage, ignore_errors=True)
    log.info("exported %d parts by %s as %s into %s", len(split.parts), cfg.by, cfg.format, out)
    return ExportResult(out=out, split=split, files=tuple(out / n for n in names),
                        manifest=manifest)


def export_prepared(prepared: PreparedScene, out: str | Path,
                    cfg: ExportConfig = ExportConfig(), *, force: bool = False,
                    progress: Progress | None = None,
                    cancel: CancelToken | None = None) -> ExportResult:
    """:func:`export_mesh` of a prepared scene's labelled mesh, instances and rooms."""
    if not isinstance(prepared, PreparedScene):
        raise InputError(f"expected a PreparedScene, got {type(prepared).__name__}")
    return export_mesh(prepared.mesh, out, cfg, instances=prepared.instances,
                       rooms=prepared.rooms, scene=str(prepared.root),
                       features=prepared.features, force=force, progress=progress,
                       cancel=cancel)
