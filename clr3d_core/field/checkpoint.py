"""Field checkpoints: one ``.npz`` of plain arrays plus a JSON header, never a pickle.

Layout (format ``clr3d-field``, version 1)::

    meta        uint8 bytes of a JSON object: {"format", "version", "config", "geometry",
                "step", "mode", "seconds"}
    density     (n_nodes, 1) float32 raw density
    colour      (n_nodes, C) float32 raw colour grid
    occupancy   (n_nodes,) bool
    mlp.<name>  float32 parameters of the colour MLP ('mlp' mode only)

Loaded with ``np.load(..., allow_pickle=False)``; written atomically
(:func:`clr3d_core.storage.write_npz`), so an interrupted save keeps the previous checkpoint.
The optimiser state is not stored: a resumed fit restarts Adam's moments at the saved step.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import SceneError
from ..storage import array_json, json_array, write_npz
from .config import FieldConfig
from .grid import GridGeometry

FORMAT = "clr3d-field"
VERSION = 1
FILE_NAME = "field.npz"


def checkpoint_path(scene_root: str | Path) -> Path:
    """Where the field of a scene folder is stored: ``SCENE/.clr3d/field/field.npz``."""
    return Path(scene_root) / ".clr3d" / "field" / FILE_NAME


@dataclass(frozen=True)
class CheckpointInfo:
    """The header of a checkpoint: config, grid geometry, optimisation step, fitting mode."""

    config: FieldConfig
    geometry: GridGeometry
    step: int
    mode: str
    seconds: float


def save_checkpoint(path: str | Path, field, cfg: FieldConfig, step: int, mode: str,
                    seconds: float = 0.0) -> None:
    """Write ``field`` with its config and progress to ``path`` atomically."""
    meta = {"format": FORMAT, "version": VERSION, "config": cfg.to_dict(),
            "geometry": field.geometry.to_dict(), "step": int(step), "mode": mode,
            "seconds": float(seconds)}
    arrays = {
        "meta": json_array(meta),
        "density": field.density.detach().cpu().numpy().astype(np.float32),
        "colour": field.colour.detach().cpu().numpy().astype(np.float32),
        "occupancy": field.occupancy.cpu().numpy().astype(bool),
    }
    if field.mlp is not None:
        for name, p in field.mlp.state_dict().items():
            arrays[f"mlp.{name}"] = p.detach().cpu().numpy().astype(np.float32)
    write_npz(path, **arrays)


def load_checkpoint(path: str | Path, device: str = "cpu"):
    """Load a field checkpoint; returns ``(field, CheckpointInfo)``.

    Raises :class:`SceneError` naming the file when it is missing, not a field checkpoint, of
    another format version, or inconsistent.
    """
    import torch

    from .model import make_field

    path = Path(path)
    if not path.is_file():
        raise SceneError("no field checkpoint here; run 'clr3d fit' first", path)
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
        meta = array_json(arrays["meta"])
    except (OSError, ValueError, KeyError) as exc:
        raise SceneError(f"not a readable field checkpoint ({exc})", path) from exc
    if meta.get("format") != FORMAT:
        raise SceneError(f"not a field checkpoint (format {meta.get('format')!r})", path)
    if meta.get("version") != VERSION:
        raise SceneError(f"field checkpoint version {meta.get('version')} is not supported "
                         f"(this CLR3D reads version {VERSION}); fit the scene again", path)
    cfg = FieldConfig.from_dict(meta["config"])
    geom = GridGeometry.from_dict(meta["geometry"])
    field = make_field(geom, cfg, "cpu")
    try:
        with torch.no_grad():
            field.density.copy_(torch.from_numpy(arrays["density"]))
            field.colour.copy_(torch.from_numpy(arrays["colour"]))
            field.occupancy.copy_(torch.from_numpy(arrays["occupancy"]))
            if field.mlp is not None:
                state = {k[4:]: torch.from_numpy(v) for k, v in arrays.items()
                         if k.startswith("mlp.")}
                field.mlp.load_state_dict(state)
    except (RuntimeError, KeyError) as exc:
        raise SceneError(f"field checkpoint arrays do not match its header ({exc})", path) from exc
    info = CheckpointInfo(cfg, geom, int(meta["step"]), str(meta["mode"]),
                          float(meta.get("seconds", 0.0)))
    return field.to(device), info
