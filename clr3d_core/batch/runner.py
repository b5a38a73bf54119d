"""Run the per-scene task over a dataset: in this process, or one Ray task per scene.

Both executors call :func:`clr3d_core.batch.tasks.run_scene` with the same config, so they write
the same outputs; they differ only in where and how many scenes run at once.

* **sequential** (Ray not installed, ``jobs == 1``, or ``use_ray=False``): one scene after the
  other in this process, torch using ``threads`` (default every core).
* **Ray**: a local Ray instance with ``jobs * threads`` CPUs by default, or the cluster at
  ``address`` (``"auto"`` or ``HOST:PORT``; an instance this process already joined is reused).
  Each task reserves ``threads`` CPUs and sets torch to that many threads, so Ray never runs
  more tasks on a node than its cores allow; at most ``jobs`` tasks are in flight, and a new one
  is submitted as each finishes. Workers must have CLR3D installed and see the scene folders at
  the same absolute paths (a shared filesystem). A scene whose worker dies (out of memory, a lost
  node, or a worker still dying from an earlier cancel when Ray handed it this task) runs once
  more on a fresh worker; a second death marks the scene failed.

Cancellation (the cancel token, or Ctrl-C) stops submitting, force-cancels the tasks in flight
and raises :class:`~clr3d_core.errors.Cancelled`; outputs are written atomically, so the next
run resumes from what was complete.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import logging
import os
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

from ..errors import Cancelled, InputError
from ..jobs import CancelToken, Progress, check, report
from .config import BatchConfig, ExecutorConfig
from .outcome import FAILED, SceneOutcome
from .results import BatchResult, write_report
from .scenes import dataset_scenes
from .tasks import run_scene

log = logging.getLogger(__name__)

_POLL_S = 0.25  # how often the Ray loop looks at the cancel token
_RETRIES = 1  # reruns of a scene whose worker died (errors raised by the task are not retried)


def ray_installed() -> bool:
    """Whether the optional ``ray`` package can be imported here."""
    return importlib.util.find_spec("ray") is not None


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def threads_per_task(jobs: int, threads: int | None = None) -> int:
    """Torch threads per scene: ``threads`` if given, else this machine's cores // jobs."""
    return threads if threads is not None else max(1, _cores() // jobs)


def use_ray(ex: ExecutorConfig) -> bool:
    """Whether ``ex`` runs on Ray (see the module docstring); :class:`InputError` when Ray is
    required but not installed."""
    if ex.use_ray is False:
        if ex.address is not None:
            raise InputError("--address needs Ray; it cannot be combined with running in "
                             "process")
        return False
    if not ray_installed():
        if ex.use_ray or ex.address is not None:
            raise InputError("Ray is not installed: pip install 'clr3d[ray]' (or run without "
                             "--address, in this process)")
        return False
    return bool(ex.use_ray) or ex.address is not None or (ex.jobs or _cores()) > 1


@dataclass
class Plan:
    """How a run is executed, filled in by the executor once it knows (a cluster's size)."""

    executor: str
    jobs: int = 1
    threads: int = 1


Runner = Callable[[list[Path], BatchConfig, ExecutorConfig, Plan, CancelToken | None],
                  Iterator[SceneOutcome]]


def run_sequential(scenes: list[Path], cfg: BatchConfig, ex: ExecutorConfig, plan: Plan,
                   cancel: CancelToken | None = None) -> Iterator[SceneOutcome]:
    """Yield the outcome of each scene, one after the other, in this process."""
    threads = threads_per_task(1, ex.threads)
    plan.jobs, plan.threads = 1, threads
    for path in scenes:
        check(cancel)
        yield run_scene(path, cfg, threads, cancel)


def _crashed(path: Path, exc: BaseException) -> SceneOutcome:
    """The outcome of a scene whose Ray task died (worker crash, out of memory, lost node)."""
    return SceneOutcome(path.name, str(path), FAILED, (),
                        f"{type(exc).__name__}: {exc}".strip())


def _start_ray(ex: ExecutorConfig, jobs: int | None, threads: int) -> bool:
    """Join or start Ray; returns whether this call started it (and must shut it down)."""
    import ray

    if ray.is_initialized():
        return False
    if ex.address is not None:
        ray.init(address=ex.address, log_to_driver=False)
    else:
        ray.init(num_cpus=(jobs or _cores()) * threads, include_dashboard=False,
                 log_to_driver=False)
    return True


def _node_cpus() -> list[float]:
    import ray

    return [n.get("Resources", {}).get("CPU", 0.0) for n in ray.nodes() if n.get("Alive")]


def run_ray(scenes: list[Path], cfg: BatchConfig, ex: ExecutorConfig, plan: Plan,
            cancel: CancelToken | None = None) -> Iterator[SceneOutcome]:
    """Yield the outcome of each scene as its Ray task finishes (in finishing order)."""
    import ray
    from ray.exceptions import RayError

    local = ex.address is None
    # Locally, cores // jobs threads each; on a cluster one thread per task unless told.
    threads = threads_per_task(ex.jobs or _cores(), ex.threads) if local else (ex.threads or 1)
    started = _start_ray(ex, ex.jobs, threads)
    try:
        cpus = _node_cpus()
        if not cpus or max(cpus) < threads:
            raise InputError(f"no Ray node has {threads} CPUs for one task (nodes: "
                             f"{cpus or 'none'}); lower --threads")
        jobs = ex.jobs or max(1, int(sum(cpus) // threads))
        plan.jobs, plan.threads = jobs, threads
        log.info("Ray: %d node(s), %g CPUs; %d scenes at once, %d torch thread(s) each",
                 len(cpus), sum(cpus), jobs, threads)
        task = ray.remote(run_scene).options(num_cpus=threads, max_retries=_RETRIES)
        queue = list(scenes)
        pending: dict = {}
        try:
            while queue or pending:
                check(cancel)
                while queue and len(pending) < jobs:
                    path = queue.pop(0)
                    pending[task.remote(str(path), cfg, threads)] = path
                ready, _ = ray.wait(list(pending), num_returns=1, timeout=_POLL_S)
                check(cancel)
                for ref in ready:
                    path = pending.pop(ref)
                    try:
                        yield ray.get(ref)
                    except RayError as exc:
                        yield _crashed(path, exc)
        except (Cancelled, KeyboardInterrupt, GeneratorExit):
            for ref in pending:
                ray.cancel(ref, force=True)
            raise
    finally:
        if started:
            ray.shutdown()


def run_scenes(scenes: list[Path], cfg: BatchConfig, ex: ExecutorConfig,
               progress: Progress | None = None, cancel: CancelToken | None = None
               ) -> tuple[list[SceneOutcome], Plan]:
    """Run every scene with the executor ``ex`` picks; returns the outcomes in the order of
    ``scenes`` and how they ran.

    ``progress(done, total, "scene status")`` advances as each scene finishes.
    """
    ray_path = use_ray(ex)
    if not ray_path and (ex.jobs or 1) > 1:
        log.warning("Ray is not installed: running the %d scenes one after the other "
                    "(pip install 'clr3d[ray]' to run %d at once)", len(scenes), ex.jobs)
    plan = Plan("ray" if ray_path else "sequential")
    runner: Runner = run_ray if ray_path else run_sequential
    outcomes: dict[str, SceneOutcome] = {}
    report(progress, 0, len(scenes))
    for outcome in runner(scenes, cfg, ex, plan, cancel):
        outcomes[outcome.path] = outcome
        report(progress, len(outcomes), len(scenes), f"{outcome.scene} {outcome.status}")
    return [outcomes[str(p)] for p in scenes], plan


def _check_names(cfg: BatchConfig) -> None:
    """Refuse unknown features, parsers and relation back-ends before any scene runs (rather
    than failing every scene with the same error)."""
    from ..prepare.store import FEATURES
    from ..reason.parsers import parsers
    from ..reason.relations import relation_backends

    if cfg.features not in FEATURES:
        raise InputError(f"unknown pixel features {cfg.features!r}; choose "
                         f"{' or '.join(FEATURES)}")
    for what, name, known in (("parser", cfg.parser, parsers()),
                              ("relation back-end", cfg.relations, relation_backends())):
        if "eval" in cfg.stages and name not in known:
            raise InputError(f"unknown {what} {name!r}; registered: {', '.join(known)}")


def run_batch(dataset: str | Path, cfg: BatchConfig = BatchConfig(),
              ex: ExecutorConfig = ExecutorConfig(), split: str | None = None,
              progress: Progress | None = None, cancel: CancelToken | None = None
              ) -> BatchResult:
    """Run ``cfg``'s stages on every scene of ``dataset`` (one task per scene).

    Scenes whose outputs are current are skipped; a scene that fails is listed with its error
    and the others go on. With the eval stage, every scene's current answers are merged into
    accuracy per question family. The report goes to ``DATASET/.clr3d/batch/<stage>.json``.

    Parameters
    ----------
    dataset : a dataset folder (``DATASET/scenes/<scene_id>/``) or a folder of scene folders.
    cfg : the per-scene work; ex : the executor.
    split : only the scenes of this split of ``DATASET/splits.json``.
    progress : ``progress(done, total, message)``, once per finished scene.
    cancel : stops the run (:class:`~clr3d_core.errors.Cancelled`); finished scenes stay.
    """
    from .evaluation import merge_evaluations

    t0 = time.perf_counter()
    _check_names(cfg)
    root = Path(dataset).absolute()
    scenes = dataset_scenes(root, split)
    log.info("batch %s on %d scenes of %s", cfg.stage, len(scenes), root)
    outcomes, plan = run_scenes(scenes, cfg, ex, progress, cancel)
    evaluation = merge_evaluations(scenes, cfg) if "eval" in cfg.stages else None
    result = BatchResult(root, cfg.stage, tuple(outcomes), plan.executor, plan.jobs,
                         plan.threads, time.perf_counter() - t0, evaluation)
    path = write_report(result)
    return dataclasses.replace(result, report=path)
