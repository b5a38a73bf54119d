"""The field of a scene folder: its checkpoint when there is one, else a fit saved as one.

Later stages (grounding, segmentation) need a field but do not care whether it was fitted just
now; this is the one place that decides. :func:`checkpoint_key` identifies the checkpoint file's
current state, so caches derived from the field can tell when they are stale.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..errors import SceneError
from ..jobs import CancelToken, Progress


@dataclass
class SceneField:
    """A scene's field, the config it was fitted with, and a line saying where it came from."""

    field: object
    config: object
    checkpoint: Path
    note: str


def checkpoint_key(checkpoint: Path) -> dict:
    """Size and modification time of the checkpoint file (changes whenever it is rewritten)."""
    st = Path(checkpoint).stat()
    return {"checkpoint_size": st.st_size, "checkpoint_mtime_ns": st.st_mtime_ns}


def scene_field(scene, preset_name: str = "fast", iterations: int | None = None,
                voxel_size: float | None = None, device: str = "cpu", data=None,
                progress: Progress | None = None, cancel: CancelToken | None = None) -> SceneField:
    """Load ``SCENE/.clr3d/field/field.npz``, or fit one with preset ``preset_name`` (its
    ``iterations`` / ``voxel_size`` overridden when given) and save it there.

    data : the scene's :class:`~clr3d_core.field.frames.FrameData` if already loaded.
    """
    from .checkpoint import checkpoint_path, load_checkpoint
    from .config import preset
    from .fit import fit
    from .frames import frame_data_from_scene

    if not scene.has_poses:
        raise SceneError("a radiance field needs posed frames; estimate poses first "
                         "(clr3d poses)", scene.root)
    ckpt = checkpoint_path(scene.root)
    if ckpt.is_file():
        field, info = load_checkpoint(ckpt, device)
        return SceneField(field, info.config, ckpt,
                          f"reused the field checkpoint {ckpt} ({info.mode}, step {info.step})")
    cfg = preset(preset_name)
    if iterations is not None:
        cfg = cfg.replace(iterations=iterations)
    if voxel_size is not None:
        cfg = cfg.replace(voxel_size=voxel_size)
    data = data if data is not None else frame_data_from_scene(scene)
    res = fit(data, cfg, None, progress=progress, cancel=cancel, checkpoint=ckpt, device=device,
              evaluate=False)
    return SceneField(res.field, cfg, ckpt, f"fitted the field ({res.mode}, {res.steps} steps, "
                                            f"{res.seconds:.0f} s) and saved it to {ckpt}")
