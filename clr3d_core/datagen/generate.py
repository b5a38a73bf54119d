"""The ``generate`` job: build a house, capture it with the exploring agent, write a scene folder.

``generate_scene(cfg, out)`` ties the stages together: :func:`~clr3d_core.datagen.house.build_house`
(floor plan and furniture), :class:`~clr3d_core.datagen.raycast.RaycastRenderer` (one ray-casting
scene per house), :class:`~clr3d_core.datagen.agent.Explorer` (navigable points, paths, the depth
keep rule) and :class:`~clr3d_core.datagen.writer.SceneWriter` (the scene folder), all inside
:func:`~clr3d_core.storage.atomic_folder`: ``out`` appears only when the scene is complete.
The camera has a 90 degree horizontal field of view (``fx = width / 2``) and square pixels.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import storage
from ..errors import InputError, SceneError
from ..jobs import CancelToken, Progress, check, report
from ..options import config_key, option
from ..scene.structures import GroundTruth, Intrinsics
from .agent import AgentConfig
from .config import LEVELS
from .raycast import ShadingConfig
from .structures import House

log = logging.getLogger(__name__)

DEFAULT_VIEWS = {"single-room": 100, "multi-room": 300, "house": 600}
"""Kept views per level when ``GenerateConfig.views`` is None."""

PREVIEW_VIEWS = 16
"""Number of sample views on the contact sheet."""

GENERATOR_JSON = "generator.json"
"""The settings a generated scene folder was made with (:meth:`GenerateConfig.record`)."""


@dataclass(frozen=True)
class GenerateConfig:
    """One generated scene: which house, how many views, at what size."""

    level: str = option("single-room", '"single-room", "multi-room" or "house"')
    seed: int = option(0, "seed of the house and of the agent (same seed, same scene)")
    views: int | None = option(None, "number of kept views; None = the level's default "
                                     "(100 / 300 / 600)")
    width: int = option(256, "image width (px)")
    height: int = option(256, "image height (px)")
    preview: bool = option(False, "also write preview/floorplan.png and preview/views.png")
    questions: bool = option(True, "also write questions.json: templated questions about the "
                                   "ground truth, answered on it")
    agent: AgentConfig = option(AgentConfig(), "how the camera agent explores")
    shading: ShadingConfig = option(ShadingConfig(), "how the ray caster shades")

    def __post_init__(self) -> None:
        if self.level not in LEVELS:
            raise InputError(f"level must be one of {', '.join(LEVELS)}, not {self.level!r}")
        if not isinstance(self.seed, int) or self.seed < 0:
            raise InputError(f"seed must be a non-negative integer, not {self.seed!r}")
        if self.views is not None and self.views < 1:
            raise InputError(f"views must be at least 1, not {self.views}")
        if not (8 <= self.width <= 4096 and 8 <= self.height <= 4096):
            raise InputError(f"image size must be between 8 and 4096 px a side, "
                             f"not {self.width}x{self.height}")

    def record(self) -> dict[str, Any]:
        """What decides the scene folder's content, as JSON (``generator.json``; compared by a
        resumed ``clr3d dataset`` run): level, seed, views, size, the agent and shading settings,
        and the question generator's version (None without questions)."""
        from .questions import QUESTIONS_VERSION

        return {"level": self.level, "seed": self.seed, "views": self.n_views,
                "size": f"{self.width}x{self.height}", "agent": config_key(self.agent),
                "shading": config_key(self.shading),
                "questions": QUESTIONS_VERSION if self.questions else None}

    @property
    def n_views(self) -> int:
        return self.views if self.views is not None else DEFAULT_VIEWS[self.level]

    @property
    def intrinsics(self) -> Intrinsics:
        """90 degree horizontal field of view, square pixels, principal point at the centre."""
        f = self.width / 2.0
        return Intrinsics(f, f, (self.width - 1) / 2.0, (self.height - 1) / 2.0, self.width,
                          self.height)


def parse_size(text: str) -> tuple[int, int]:
    """``"WxH"`` (or a single number for a square) -> (width, height); InputError if malformed."""
    parts = text.lower().split("x")
    try:
        if len(parts) == 1:
            w = h = int(parts[0])
        elif len(parts) == 2:
            w, h = int(parts[0]), int(parts[1])
        else:
            raise ValueError
    except ValueError:
        raise InputError(f"size must look like 256x256 (width x height), not {text!r}") from None
    return w, h


@dataclass(frozen=True)
class GenerateResult:
    """What :func:`generate_scene` made; ``frames`` may be below ``views`` (see the log).

    capture_points : navigable points with at least one kept view; ``points_visited`` counts
        every point the agent stood on (some give no view that passes the depth rule).
    """

    path: Path
    scene_id: str
    level: str
    seed: int
    frames: int
    views: int
    n_objects: int
    n_rooms: int
    triangles: int
    capture_points: int
    points_visited: int
    width: int
    height: int
    seconds: float
    previews: tuple[Path, ...] = ()
    questions: int = 0

    def to_dict(self) -> dict[str, Any]:
        return {"path": str(self.path), "scene_id": self.scene_id, "level": self.level,
                "seed": self.seed, "frames": self.frames, "views": self.views,
                "n_objects": self.n_objects, "n_rooms": self.n_rooms,
                "triangles": self.triangles, "capture_points": self.capture_points,
                "points_visited": self.points_visited,
                "size": f"{self.width}x{self.height}", "seconds": round(self.seconds, 3),
                "previews": [str(p) for p in self.previews], "questions": self.questions}


def add_pixel_counts(counts: np.ndarray, ids: np.ndarray) -> None:
    """Add the pixels of one (H, W) int instance-id frame to ``counts`` (n,) int64, indexed
    by instance id (ids >= n and id 0 are ignored)."""
    flat = ids.reshape(-1)
    flat = flat[(flat > 0) & (flat < len(counts))]
    counts += np.bincount(flat, minlength=len(counts))


def with_pixel_counts(gt: GroundTruth, counts: np.ndarray, frame_pixels: int) -> GroundTruth:
    """``gt`` with every object's ``seen`` set from ``counts`` (see :func:`add_pixel_counts`,
    sized :func:`id_count` of ``gt``) over ``frame_pixels``, the pixels of one frame."""
    return dataclasses.replace(gt, objects=tuple(
        dataclasses.replace(o, seen=round(float(counts[o.id]) / frame_pixels, 6))
        for o in gt.objects))


def id_count(gt: GroundTruth) -> int:
    """One more than the largest instance id of ``gt`` (the length of a pixel-count array)."""
    return 1 + max((o.id for o in (*gt.objects, *gt.structures)), default=0)


def _sample_slots(n_views: int, k: int) -> set[int]:
    return set(np.unique(np.linspace(0, n_views - 1, min(k, n_views)).round().astype(int)))


def generate_scene(cfg: GenerateConfig, out: str | Path, progress: Progress | None = None,
                   cancel: CancelToken | None = None, *, overwrite: bool = False,
                   house: House | None = None) -> GenerateResult:
    """Generate one scene folder at ``out`` (see :mod:`clr3d_core.datagen.writer`).

    An existing non-empty ``out`` is refused (:class:`~clr3d_core.errors.OutputExistsError`)
    unless ``overwrite``; it is then replaced only once the new scene is complete.
    ``progress(done, total)`` counts kept views; ``cancel`` is polled between views.
    ``house`` captures a house built elsewhere instead of ``build_house(level, seed)``
    (``cfg.seed`` still seeds the agent).
    """
    from ..storage import atomic_folder
    from .agent import Explorer
    from .config import HouseConfig
    from .preview import write_previews
    from .raycast import RaycastRenderer
    from .writer import SceneWriter

    t0 = time.perf_counter()
    out = Path(out)
    n_views = cfg.n_views
    with atomic_folder(out, overwrite=overwrite) as tmp:
        report(progress, 0, n_views, "building the house")
        if house is None:
            from .house import build_house

            house = build_house(HouseConfig(level=cfg.level, seed=cfg.seed))
        check(cancel)
        gt = house.ground_truth
        renderer = RaycastRenderer(house.mesh, house.face_ids, cfg.shading)
        explorer = Explorer(house, renderer, cfg.agent, seed=cfg.seed)
        writer = SceneWriter(tmp, cfg.intrinsics)
        slots = _sample_slots(n_views, PREVIEW_VIEWS) if cfg.preview else set()
        samples = []
        pixels = np.zeros(id_count(gt), np.int64)
        for pose, view in explorer.views(n_views, cfg.intrinsics, cancel):
            frame = writer.add(view, pose.c2w, pose.capture_point)
            add_pixel_counts(pixels, view.ids)
            if frame.index in slots:
                samples.append((f"#{frame.index} point {pose.capture_point} ({pose.kind})", view))
            report(progress, len(writer.frames), n_views, "capturing")
        if not writer.frames:
            raise SceneError(f"no view of scene {gt.scene_id} passes the depth rule")
        check(cancel)
        gt = with_pixel_counts(gt, pixels, cfg.width * cfg.height)
        house = dataclasses.replace(house, ground_truth=gt)
        questions = None
        if cfg.questions:
            from .questions import QuestionConfig, generate_questions

            report(progress, len(writer.frames), n_views, "writing questions")
            questions = generate_questions(gt, cfg.seed, QuestionConfig())
        writer.finish(house, questions)
        storage.write_json(tmp / GENERATOR_JSON, cfg.record())
        previews: tuple[Path, ...] = ()
        if cfg.preview:
            plan, sheet = write_previews(tmp / "preview", gt, explorer.grid, explorer.route(),
                                         np.array(explorer.points), samples)
            previews = tuple(out / p.relative_to(tmp) for p in (plan, sheet) if p is not None)
        check(cancel)
    seconds = time.perf_counter() - t0
    log.info("scene %s: %d views in %.1f s", gt.scene_id, len(writer.frames), seconds)
    return GenerateResult(
        path=out.absolute(), scene_id=gt.scene_id, level=cfg.level, seed=cfg.seed,
        frames=len(writer.frames), views=n_views, n_objects=len(gt.objects),
        n_rooms=len(gt.rooms), triangles=renderer.n_triangles,
        capture_points=len({f.capture_point for f in writer.frames}),
        points_visited=len(explorer.points), width=cfg.width,
        height=cfg.height, seconds=seconds, previews=previews,
        questions=len(questions) if questions is not None else 0)
