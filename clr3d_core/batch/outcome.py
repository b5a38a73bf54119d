"""What happened to one scene in a batch run (the value a task returns to the driver)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

DONE, SKIPPED, FAILED = "done", "skipped", "failed"


@dataclass(frozen=True)
class SceneOutcome:
    """The result of one scene's task.

    scene : the scene folder's name (the scene id of a generated dataset).
    path : the scene folder, absolute.
    status : ``done`` (some stage ran), ``skipped`` (every stage's outputs were current) or
        ``failed`` (``error`` says why; later stages did not run).
    stages : ``(stage, status)`` for each stage reached, in pipeline order.
    seconds : wall time of the task on its worker.
    figures : per-stage figures for people (fit steps, instances found, questions answered).
    """

    scene: str
    path: str
    status: str
    stages: tuple[tuple[str, str], ...] = ()
    error: str = ""
    seconds: float = 0.0
    figures: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"scene": self.scene, "path": self.path, "status": self.status,
                "stages": dict(self.stages), "error": self.error,
                "seconds": round(self.seconds, 3), "figures": self.figures}
