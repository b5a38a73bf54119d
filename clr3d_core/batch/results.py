"""The result of a batch run over a dataset, and the report it leaves in the dataset folder.

The report of the last run of each stage is ``DATASET/.clr3d/batch/<stage>.json`` (replaced by
every run: it is a log, the scenes' own outputs are the results). With the eval stage it also
holds the dataset-level evaluation, merged from every scene's current answers.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..storage import write_json
from .outcome import DONE, FAILED, SKIPPED, SceneOutcome

REPORT_DIR = Path(".clr3d") / "batch"


@dataclass(frozen=True)
class BatchResult:
    """What a batch run did.

    dataset : the dataset folder.
    stage : the stage asked for.
    outcomes : one per scene, in the dataset's scene order.
    executor : "ray" or "sequential"; jobs, threads : scenes at once and torch threads each.
    seconds : wall time of the whole run.
    evaluation : the merged evaluation (:func:`clr3d_core.batch.evaluation.merge_evaluations`)
        when the stage includes eval, else None.
    """

    dataset: Path
    stage: str
    outcomes: tuple[SceneOutcome, ...]
    executor: str
    jobs: int
    threads: int
    seconds: float
    evaluation: dict[str, Any] | None = None
    report: Path | None = field(default=None, compare=False)

    def _with(self, status: str) -> list[SceneOutcome]:
        return [o for o in self.outcomes if o.status == status]

    @property
    def done(self) -> list[SceneOutcome]:
        return self._with(DONE)

    @property
    def skipped(self) -> list[SceneOutcome]:
        return self._with(SKIPPED)

    @property
    def failed(self) -> list[SceneOutcome]:
        return self._with(FAILED)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: ``scenes``, ``done``, ``skipped`` (counts), ``failed`` (a list of
        ``{"scene", "error"}``), ``seconds``, and the details."""
        return {"dataset": str(self.dataset), "stage": self.stage,
                "scenes": len(self.outcomes), "done": len(self.done),
                "skipped": len(self.skipped),
                "failed": [{"scene": o.scene, "error": o.error} for o in self.failed],
                "seconds": round(self.seconds, 3), "executor": self.executor,
                "jobs": self.jobs, "threads": self.threads, "evaluation": self.evaluation,
                "per_scene": [o.to_dict() for o in self.outcomes],
                "report": str(self.report) if self.report is not None else None}


def write_report(result: BatchResult) -> Path:
    """Write ``DATASET/.clr3d/batch/<stage>.json`` atomically; returns its path."""
    path = result.dataset / REPORT_DIR / f"{result.stage}.json"
    write_json(path, {**result.to_dict(), "report": str(path)})
    return path
