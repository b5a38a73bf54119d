"""Resolving paths written inside scene files, relative to the scene root.

A path inside a scene file (``transforms.json``'s ``file_path``, a COLMAP image name,
``scene.json``'s ``mesh``) must be relative and must stay inside the scene folder once resolved
(symbolic links included): ``../../etc/passwd`` and ``/etc/passwd`` are refused with a
:class:`~clr3d_core.errors.SceneError` that names the file that contained them.
"""

from __future__ import annotations

import re
from pathlib import Path, PurePosixPath, PureWindowsPath

from ..errors import SceneError

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".PNG", ".JPG", ".JPEG")

_DRIVE = re.compile(r"^[A-Za-z]:[\\/]")


def resolve_in_root(value: str, root: Path, source: Path, what: str = "path",
                    base: Path | None = None) -> Path:
    """Resolve ``value`` (a path written in ``source``) against ``base`` (default ``root``).

    Parameters
    ----------
    value : the path as written in the file (POSIX or Windows separators, ``./`` allowed).
    root : the scene folder; the result must lie inside it.
    source : the file that contained ``value``, named in errors.
    what : what the path is, for messages ("frames[3].file_path").
    base : folder ``value`` is relative to (must itself be inside ``root``).

    Returns
    -------
    Path : absolute path inside ``root`` (not checked for existence).
    """
    if not isinstance(value, str) or not value.strip():
        raise SceneError(f"{what} must be a non-empty string", source)
    if (value.startswith(("/", "\\", "~")) or _DRIVE.match(value)
            or PurePosixPath(value).is_absolute() or PureWindowsPath(value).is_absolute()):
        raise SceneError(f"{what} {value!r} is an absolute path; paths must be relative to the "
                         f"scene folder", source)
    root_abs = root.resolve()
    parts = value.replace("\\", "/")
    candidate = ((base or root) / parts).resolve()
    if not candidate.is_relative_to(root_abs):
        raise SceneError(f"{what} {value!r} leaves the scene folder {root}", source)
    return candidate


def find_with_suffix(path: Path) -> Path:
    """``path`` itself if it exists, else ``path`` plus the first image suffix that exists.

    nerf-synthetic style ``transforms.json`` files write ``"./train/r_0"`` for ``train/r_0.png``.
    Returns ``path`` unchanged when nothing matches (the caller reports it missing).
    """
    if path.exists() or path.suffix.lower() in IMAGE_SUFFIXES:
        return path
    for suffix in IMAGE_SUFFIXES:
        candidate = path.with_name(path.name + suffix)
        if candidate.exists():
            return candidate
    return path


def relative_posix(path: Path, root: Path) -> str:
    """``path`` relative to ``root`` with forward slashes (for writing into scene files)."""
    path, root = Path(path), Path(root)
    if not path.is_absolute():
        return PurePosixPath(path).as_posix()
    for p, r in ((path, root), (path.resolve(), root.resolve())):
        if p.is_relative_to(r) and ".." not in p.parts:
            return p.relative_to(r).as_posix()
    raise SceneError(f"is not inside the scene folder {root}", path)
