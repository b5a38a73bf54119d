"""What a batch run does to each scene (:class:`BatchConfig`) and how it runs them
(:class:`ExecutorConfig`).

Stages, in pipeline order (each runs the earlier ones a scene still lacks, as ``clr3d prepare``
fits and ``clr3d ask`` prepares on the way):

``fit``
    the field checkpoint ``SCENE/.clr3d/field/field.npz`` (what ``clr3d fit`` makes);
``prepare``
    the prepared scene ``SCENE/.clr3d/prepared/<features>/`` (what ``clr3d prepare`` makes);
``eval``
    the answers to the scene's questions, ``SCENE/.clr3d/eval/<features>-<method>-<parser>.json``,
    merged over the dataset into accuracy per question family;
``all``
    every stage (the same work as ``eval``, named for people who want "everything").
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from ..errors import InputError
from ..options import option

STAGES = ("fit", "prepare", "eval", "all")
"""Stage names accepted by ``clr3d batch --stage``."""

PIPELINE = ("fit", "prepare", "eval")
"""The per-scene stages in the order they run."""


def stages_up_to(stage: str) -> tuple[str, ...]:
    """The pipeline stages that ``stage`` runs, in order (``all``: every one)."""
    if stage not in STAGES:
        raise InputError(f"unknown stage {stage!r}; choose one of {', '.join(STAGES)}")
    if stage == "all":
        return PIPELINE
    return PIPELINE[:PIPELINE.index(stage) + 1]


@dataclass(frozen=True)
class BatchConfig:
    """The per-scene work of a batch run; the same config gives the same outputs on every
    executor."""

    stage: str = option("all", "fit, prepare, eval or all (each runs the earlier stages a "
                               "scene still lacks)")
    preset: str = option("fast", "field preset (clr3d_core.field.config.PRESETS)")
    iterations: int | None = option(None, "override the preset's optimisation steps")
    voxel_size: float | None = option(None, "override the preset's final voxel size, metres")
    holdout: int = option(0, "hold out every N-th frame from fitting and score it (0: fit on "
                             "every frame, no scoring)")
    device: str = option("cpu", "torch device of the fit: cpu or cuda")
    features: str = option("lseg", "pixel features of the prepared scene: lseg or semantic")
    method: str = option("default", "instance segmentation method: default or dbscan")
    parser: str = option("grammar", "question parser (clr3d_core.reason.parsers)")
    relations: str = option("geometric", "relation back-end (clr3d_core.reason.relations)")
    force: bool = option(False, "redo every stage even when its outputs are current (refits "
                                "the field from scratch)")

    def __post_init__(self) -> None:
        stages_up_to(self.stage)
        if self.iterations is not None and self.iterations < 0:
            raise InputError(f"iterations must be >= 0, got {self.iterations}")
        if self.voxel_size is not None and not self.voxel_size > 0:
            raise InputError(f"voxel size must be > 0, got {self.voxel_size}")
        if self.holdout < 0 or self.holdout == 1:
            raise InputError(f"holdout must be 0 or >= 2, got {self.holdout}")
        if self.device != "cpu" and not self.device.startswith("cuda"):
            raise InputError(f"device must be cpu or cuda, not {self.device!r}")

    @property
    def stages(self) -> tuple[str, ...]:
        return stages_up_to(self.stage)

    def replace(self, **changes) -> "BatchConfig":
        return dataclasses.replace(self, **changes)


@dataclass(frozen=True)
class ExecutorConfig:
    """Where and how many scenes run at once."""

    jobs: int | None = option(None, "scenes processed at once (default: 1 without Ray; with Ray "
                                    "the machine's cores, or the cluster's CPUs / threads)")
    address: str | None = option(None, "Ray cluster to join: 'auto' or HOST:PORT (default: "
                                       "start a local Ray instance)")
    threads: int | None = option(None, "torch threads per scene (default: cores // jobs, at "
                                       "least 1); on a cluster each task reserves this many "
                                       "CPUs")
    use_ray: bool | None = option(None, "True: require Ray; False: run in this process; None: "
                                        "Ray when it is installed and more than one job runs")

    def __post_init__(self) -> None:
        if self.jobs is not None and self.jobs < 1:
            raise InputError(f"--jobs must be >= 1, got {self.jobs}")
        if self.threads is not None and self.threads < 1:
            raise InputError(f"--threads must be >= 1, got {self.threads}")
        if self.address is not None and not self.address.strip():
            raise InputError("--address must be 'auto' or HOST:PORT, not empty")
