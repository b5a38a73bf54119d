"""The per-scene task of a batch run: each stage, and the check that its outputs are current.

:func:`run_scene` is the one function every executor calls, in-process or on a Ray worker, so
both give the same outputs. It loads the scene, and for each stage of the config (in pipeline
order) skips the stage when its outputs are complete and current, and runs it otherwise:

``fit``
    current when ``SCENE/.clr3d/field/field.npz`` is a field checkpoint of this CLR3D, fitted in
    the scene's mode (depth-guided when it has depth) with the requested preset settings, and
    finished (its step reached the requested iterations). A checkpoint left by an interrupted
    fit (fewer steps) is resumed; one fitted with other settings is an error unless ``force``.
``prepare``
    current when :func:`clr3d_core.prepare.load_prepared` accepts the cache (built from this
    checkpoint, with these features and this method).
``eval``
    current when the scene's cached answers carry the current key
    (:mod:`clr3d_core.batch.evaluation`).

Any exception of a scene (a corrupt folder, a failed fit) becomes a ``failed`` outcome with
the error text; only cancellation and interrupts propagate.
"""

from __future__ import annotations

import contextlib
import logging
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import Cancelled, SceneError
from ..jobs import CancelToken, check
from ..storage import array_json
from .config import BatchConfig
from .outcome import DONE, FAILED, SKIPPED, SceneOutcome

log = logging.getLogger(__name__)


def field_config(scene, cfg: BatchConfig):
    """The :class:`~clr3d_core.field.FieldConfig` a batch fit of ``scene`` uses."""
    from ..field import preset

    fcfg = preset(cfg.preset, rgb_only=not scene.has_depth)
    if cfg.iterations is not None:
        fcfg = fcfg.replace(iterations=cfg.iterations)
    if cfg.voxel_size is not None:
        fcfg = fcfg.replace(voxel_size=cfg.voxel_size)
    return fcfg


def _checkpoint_meta(path: Path) -> dict | None:
    """The JSON header of a field checkpoint (its arrays are not read), or None."""
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = array_json(z["meta"])
    except (OSError, ValueError, KeyError, UnicodeDecodeError):
        return None
    return meta if isinstance(meta, dict) else None


def _same_settings(a, b) -> bool:
    loose = {"iterations": 0, "checkpoint_every": 1}  # what a resumed fit may change
    return a.replace(**loose) == b.replace(**loose)


def fit_state(scene, cfg: BatchConfig) -> str:
    """``"current"``, ``"partial"`` (an interrupted fit to resume), ``"other"`` (fitted with
    other settings or another mode) or ``"missing"`` for the scene's field checkpoint."""
    from ..field.checkpoint import FORMAT, VERSION, checkpoint_path
    from ..field.config import FieldConfig

    ckpt = checkpoint_path(scene.root)
    if not ckpt.is_file():
        return "missing"
    meta = _checkpoint_meta(ckpt)
    if meta is None or meta.get("format") != FORMAT or meta.get("version") != VERSION:
        return "other"
    try:
        saved = FieldConfig.from_dict(meta["config"])
        step = int(meta["step"])
    except (KeyError, TypeError, ValueError):
        return "other"
    want = field_config(scene, cfg)
    mode = "depth-guided" if scene.has_depth else "rgb-only"
    if meta.get("mode") != mode or not _same_settings(saved, want):
        return "other"
    return "current" if step >= want.iterations else "partial"


def run_fit(scene, cfg: BatchConfig, cancel: CancelToken | None = None) -> dict[str, Any]:
    """Fit (or resume) the scene's field into its checkpoint; returns figures."""
    from ..field import checkpoint_path, fit, frame_data_from_scene, split_frames

    state = fit_state(scene, cfg)
    ckpt = checkpoint_path(scene.root)
    if state == "other" and not cfg.force:
        raise SceneError("the field checkpoint was fitted with other settings (or is not "
                         "readable); rerun with --force to refit it", ckpt)
    data = frame_data_from_scene(scene)
    res = fit(data, field_config(scene, cfg), split_frames(data, cfg.holdout), cancel=cancel,
              checkpoint=ckpt, resume=state == "partial" and not cfg.force,
              device=cfg.device, evaluate=cfg.holdout > 0)
    figures = {"mode": res.mode, "steps": res.steps, "seconds": round(res.seconds, 3),
               "resumed_from": res.resumed_from}
    figures.update({k: v for k, v in res.metrics.items()
                    if k in ("psnr_train_last", "psnr_heldout", "depth_err_median_m")})
    return figures


def prepare_current(scene, cfg: BatchConfig) -> bool:
    """Whether the scene's prepared cache is current for ``cfg``."""
    from ..prepare import load_prepared

    return load_prepared(scene.root, cfg.features, cfg.method) is not None


def run_prepare(scene, cfg: BatchConfig, cancel: CancelToken | None = None) -> dict[str, Any]:
    """Prepare the scene (features, segmentation, labelled mesh); returns figures."""
    from ..prepare import prepare_scene

    p = prepare_scene(scene, cfg.features, cfg.method, cfg.preset, cfg.iterations,
                      cfg.voxel_size, force=True, cancel=cancel)
    return {"instances": len(p.instances), "rooms": len(p.rooms), "faces": p.mesh.n_faces}


def eval_current(scene, cfg: BatchConfig) -> bool:
    """Whether the scene's cached answers are current for ``cfg``."""
    from .evaluation import read_scene_eval

    return read_scene_eval(scene.root, cfg) is not None


def run_eval(scene, cfg: BatchConfig, cancel: CancelToken | None = None) -> dict[str, Any]:
    """Answer the scene's questions and keep the answers; returns figures."""
    from .evaluation import evaluate_scene, scene_figures, write_scene_eval

    check(cancel)
    rows = evaluate_scene(scene.root, cfg.features, cfg.parser, method=cfg.method,
                          relations=cfg.relations)
    write_scene_eval(scene.root, cfg, rows)
    return scene_figures(rows)


_STAGES = {
    "fit": (lambda scene, cfg: fit_state(scene, cfg) == "current", run_fit),
    "prepare": (prepare_current, run_prepare),
    "eval": (eval_current, run_eval),
}
"""Stage name -> (outputs current?, run it)."""


TASK_SEED = 0
"""Seed of torch's global random generator at the start of every scene's task. Parts of the fit
draw from that generator (the sampling jitter of the renderer), whose default seed differs per
process; seeding it per task makes a scene's outputs the same whichever worker, and whichever
scene before it, ran it."""


@contextlib.contextmanager
def torch_task(threads: int | None) -> Iterator[None]:
    """Within the block: torch with ``threads`` CPU threads (None: unchanged) and its global
    generator seeded with :data:`TASK_SEED`; both are restored afterwards."""
    import torch

    before, state = torch.get_num_threads(), torch.get_rng_state()
    if threads is not None:
        torch.set_num_threads(threads)
    torch.manual_seed(TASK_SEED)
    try:
        yield
    finally:
        torch.set_num_threads(before)
        torch.set_rng_state(state)


def run_scene(scene_dir: str | Path, cfg: BatchConfig, threads: int | None = None,
              cancel: CancelToken | None = None) -> SceneOutcome:
    """Run the stages of ``cfg`` on one scene folder, skipping those that are current.

    Parameters
    ----------
    scene_dir : the scene folder.
    cfg : what to do.
    threads : torch CPU threads while this task runs; None leaves them (see
        :func:`torch_task`, which also seeds torch's global generator).
    cancel : polled between and inside stages; cancelling raises :class:`Cancelled`.

    Returns
    -------
    SceneOutcome : ``failed`` with the error text when any stage raised; later stages do not
        run.
    """
    from ..scene import load_scene

    path = Path(scene_dir).absolute()
    t0 = time.perf_counter()
    stages: list[tuple[str, str]] = []
    figures: dict[str, Any] = {}
    try:
        with torch_task(threads):
            scene = load_scene(path)
            for stage in cfg.stages:
                check(cancel)
                current, run = _STAGES[stage]
                if not cfg.force and current(scene, cfg):
                    stages.append((stage, SKIPPED))
                    continue
                stages.append((stage, FAILED))
                figures[stage] = run(scene, cfg, cancel)
                stages[-1] = (stage, DONE)
    except (Cancelled, KeyboardInterrupt):
        raise
    except Exception as exc:  # noqa: BLE001 - one scene's failure must not stop the others
        log.warning("scene %s failed: %s: %s", path.name, type(exc).__name__, exc)
        log.debug("traceback of %s", path.name, exc_info=True)
        return SceneOutcome(path.name, str(path), FAILED, tuple(stages),
                            f"{type(exc).__name__}: {exc}", time.perf_counter() - t0, figures)
    status = DONE if any(s == DONE for _, s in stages) else SKIPPED
    return SceneOutcome(path.name, str(path), status, tuple(stages), "",
                        time.perf_counter() - t0, figures)
