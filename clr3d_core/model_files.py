"""Trained model files: a torch state dict ``NAME.pt`` and its JSON description ``NAME.json``
beside it (``format``, ``version``, the network config, vocabularies and the figures of the run
that made it) — how every shipped model of CLR3D (``assets/models/``) is stored.

Weights are read with ``torch.load(weights_only=True)``, so a file never unpickles arbitrary
objects, and both files are written atomically (:mod:`clr3d_core.storage`).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from .errors import InputError, OutputExistsError


def save_model_files(net, path: str | Path, meta: dict[str, Any], overwrite: bool = False
                     ) -> tuple[Path, Path]:
    """Write ``path`` (.pt state dict) and the ``.json`` beside it (``meta``), atomically.

    Raises :class:`OutputExistsError` if either exists and ``overwrite`` is false.
    """
    import io

    import torch

    from . import storage

    path = Path(path)
    if path.suffix != ".pt":
        raise InputError("weights must be saved to a .pt file", path)
    meta_path = path.with_suffix(".json")
    for p in (path, meta_path):
        if p.exists() and not overwrite:
            raise OutputExistsError("already exists (use --force to replace it)", p)
    buf = io.BytesIO()
    # contiguous: a channels-last module's weights are saved in the standard layout
    torch.save({k: v.detach().cpu().contiguous() for k, v in net.state_dict().items()}, buf)
    storage.write_bytes(path, buf.getvalue())
    storage.write_text(meta_path, json.dumps(meta, indent=1) + "\n")
    return path, meta_path


def read_model_files(path: str | Path, fmt: str, version: int, missing_hint: str = ""
                     ) -> tuple[dict, dict]:
    """Read a ``.pt`` state dict and its ``.json``; check the format and version.

    Returns ``(meta, state_dict)``. Raises :class:`InputError` naming the file for a missing
    file (its message ending with ``missing_hint``, e.g. how to make the weights), a file that
    is not a weights file of this kind, or another format or version.
    """
    import torch

    path = Path(path)
    meta_path = path.with_suffix(".json")
    for p in (path, meta_path):
        if not p.is_file():
            raise InputError(f"not found (the {fmt} weights need the .pt and the .json beside "
                             f"it){'; ' + missing_hint if missing_hint else ''}", p)
    try:
        meta = json.loads(meta_path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"not readable JSON ({exc})", meta_path) from None
    if not isinstance(meta, dict) or meta.get("format") != fmt:
        got = meta.get("format") if isinstance(meta, dict) else type(meta).__name__
        raise InputError(f"not a {fmt} file (format {got!r})", meta_path)
    if meta.get("version") != version:
        raise InputError(f"{fmt} version {meta.get('version')!r} is not supported (this CLR3D "
                         f"reads version {version})", meta_path)
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many kinds for a corrupt or foreign file
        raise InputError(f"not a readable weights file ({type(exc).__name__}: {exc})",
                         path) from None
    if not isinstance(state, dict) or not all(isinstance(k, str) for k in state):
        raise InputError("does not hold a state dict", path)
    return meta, state


def read_metadata(path: str | Path) -> dict:
    """The ``.json`` beside weights ``path``, or ``{}`` when it is missing or not a JSON object
    (for cache keys, read without loading the weights; loading them reports what is wrong)."""
    try:
        meta = json.loads(Path(path).with_suffix(".json").read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return {}
    return meta if isinstance(meta, dict) else {}


def load_state(net, state: dict, path: str | Path) -> None:
    """``net.load_state_dict(state)``; a mismatch becomes an :class:`InputError` on ``path``."""
    try:
        net.load_state_dict(state, strict=True)
    except (RuntimeError, KeyError) as exc:
        first = str(exc).strip().splitlines()[0:3]
        raise InputError("weights do not match the network described by the .json beside "
                         "them (" + " ".join(first) + ")", path) from None
