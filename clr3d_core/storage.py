"""Atomic writes: a reader never sees a half-written file or folder.

Every file is written to a temporary sibling and renamed into place (``os.replace`` is atomic on
one filesystem), which protects against interrupted processes (Ctrl-C, a crash, a killed job).
Files are not fsync'ed one by one: a generated house writes ~1,800 of them, and per-file fsync
cost ~15 s. Whole output folders (a generated scene, an export) are built in a temporary
sibling folder and renamed at the end with :func:`atomic_folder`, so an interrupted run leaves
either nothing or the complete result, and the previous result is kept until the new one is whole.
Beside them, :func:`file_digest` names a file by its content for the keys of caches.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import io
import json
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from .errors import OutputExistsError


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _tmp_sibling(path: Path, suffix: str = "") -> Path:
    """A new empty file beside ``path`` with the permissions a plain ``open`` would give."""
    fd, name = tempfile.mkstemp(prefix=f".{path.name}.tmp-", suffix=suffix, dir=path.parent)
    os.close(fd)
    os.chmod(name, 0o666 & ~_umask())  # mkstemp makes 0600 files
    return Path(name)


def file_digest(path: str | Path) -> str:
    """First 16 hex digits of the SHA-256 of the file at ``path`` (a model or weights file, for
    cache keys: unlike its size and mtime, a copy or a fresh clone keeps it). Read once per
    process while the file's size and mtime stay the same."""
    path = Path(path).resolve()
    st = path.stat()
    return _digest(path, st.st_size, st.st_mtime_ns)


@functools.lru_cache(maxsize=64)
def _digest(path: Path, size: int, mtime_ns: int) -> str:
    """The digest of ``path``; ``size`` and ``mtime_ns`` only key the cache."""
    return hashlib.sha256(path.read_bytes()).hexdigest()[:16]


def write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (creating parent folders)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _tmp_sibling(path)
    try:
        with open(tmp, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_text(path: str | Path, text: str) -> None:
    """Write UTF-8 ``text`` to ``path`` atomically."""
    write_bytes(path, text.encode("utf-8"))


def write_json(path: str | Path, obj: Any, indent: int | None = 2) -> None:
    """Write ``obj`` as JSON atomically."""
    write_text(path, json.dumps(obj, indent=indent) + "\n")


def write_npz(path: str | Path, *, compress: bool = True, **arrays: np.ndarray) -> None:
    """Write arrays as an ``.npz`` atomically (load with ``allow_pickle=False``), compressed
    unless ``compress`` is false (for arrays that compress little, such as float features)."""
    buf = io.BytesIO()
    (np.savez_compressed if compress else np.savez)(buf, **arrays)
    write_bytes(path, buf.getvalue())


def json_array(obj: Any) -> np.ndarray:
    """``obj`` as UTF-8 JSON in a (n,) uint8 array: a metadata entry of an ``.npz`` file that
    loads without pickle (read back with :func:`array_json`)."""
    return np.frombuffer(json.dumps(obj).encode("utf-8"), dtype=np.uint8)


def array_json(array: np.ndarray) -> Any:
    """The object :func:`json_array` stored; ValueError when the bytes are not UTF-8 JSON."""
    return json.loads(np.asarray(array, np.uint8).tobytes().decode("utf-8"))


def write_png(path: str | Path, image: np.ndarray) -> None:
    """Write an image atomically as PNG.

    image : (H, W, 3) or (H, W, 4) uint8, or (H, W) uint8 / uint16 (16-bit grey).
    """
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(image)).save(buf, format="PNG")
    write_bytes(path, buf.getvalue())


@contextlib.contextmanager
def atomic_folder(path: str | Path, overwrite: bool = False) -> Iterator[Path]:
    """Build a folder in a temporary sibling and move it to ``path`` when the block succeeds.

    Yields the temporary folder to write into. If ``path`` exists and is not empty, raises
    :class:`OutputExistsError` unless ``overwrite``; with ``overwrite`` the old folder is replaced
    only after the new one is complete. If the block raises, the temporary folder is removed and
    ``path`` is untouched.
    """
    path = Path(path).absolute()
    if path.exists() and (not path.is_dir() or any(path.iterdir())) and not overwrite:
        raise OutputExistsError("already exists and is not empty (use --force to replace it)", path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.tmp-", dir=path.parent))
    os.chmod(tmp, 0o777 & ~_umask())  # mkdtemp makes 0700 folders
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    old = None
    if path.exists():
        old = path.parent / f".{path.name}.old-{os.getpid()}"
        os.replace(path, old)
    os.replace(tmp, path)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True) if old.is_dir() else old.unlink()
