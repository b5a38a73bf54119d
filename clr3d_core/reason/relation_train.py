"""Training data for the learned relation modules, their training and their scores.

**Data.** Scenes come from dataset folders written by ``clr3d dataset`` (their ``splits.json``);
only ``scene.json`` and the ground-truth mesh are read. Each ground-truth object becomes an
:class:`~clr3d_core.reason.sceneview.Instance` with its box and, as ``points``, its ground-truth
surface voxels (:func:`object_voxels`: its own faces of the mesh sampled with
:func:`clr3d_core.segment.sources.sample_surface` and snapped to a lattice of ``voxel_size``, as
the segmentation's ``mesh`` source does for whole scenes). Examples of a relation are the objects
(large, small), ordered pairs (binary relations) or ordered triples (between, left, right) of a
scene, labelled by the geometric definitions
(:class:`~clr3d_core.reason.relations.GeometricRelations`, what the question generator answers
with). Examples within the generator's ambiguity margin of the threshold
(``margin_m``, or ``contact_margin_m`` for the contact relations) are left out, as the generator
leaves such questions out.

**Training** (:func:`train_relation_modules`): one net per relation, trained in turn with AdamW
on batches that are half "yes", half "no" (half of the "no" drawn, when there are any, from
pairs whose boxes are within 0.5 m: the hard cases), each example shown as ground-truth boxes or
as voxel points (``points_fraction``), rotated about z by a random multiple of 90 degrees and
mirrored in x (not for left/right, which a mirror swaps). The loss is binary cross-entropy
against the soft target ``sigmoid(score / temperature)`` of the geometric score, so the logit
learns the geometric margin near the threshold (comparatives use it).

**Scores** (:func:`evaluate_relation_modules`, :func:`relation_question_accuracy`): per-relation
accuracy against the geometric definitions on balanced held-out examples, and the accuracy of
generated one-hop relation questions answered on ground-truth scene graphs with the learned
back-end.
"""

from __future__ import annotations

import logging
import math
import time
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError, SceneError
from ..jobs import CancelToken, Progress, check, report
from ..options import option
from ..scene.structures import GroundTruth
from .relation_nets import RelationModules, RelationNetConfig
from .relations import CONTACT_RELATIONS, RELATIONS, GeometricRelations, box_distance
from .sceneview import GroundTruthView, Instance

log = logging.getLogger(__name__)

NEAR_M = 0.5
"""Box distance under which a "no" example counts as a hard case."""


@dataclass(frozen=True)
class RelationTrainConfig:
    """How the relation nets are trained and scored."""

    relations: tuple[str, ...] = option(tuple(RELATIONS), "Relations to train (one net each).")
    steps: int = option(400, "Optimiser steps per relation.")
    batch_size: int = option(32, "Examples per step (half yes, half no).")
    lr: float = option(2e-3, "Peak learning rate (AdamW, cosine decay to 5 % over the steps or "
                             "the time budget, whichever ends first).")
    weight_decay: float = option(1e-4, "AdamW weight decay.")
    seed: int = option(0, "Seed of sampling, augmentation and initialisation.")
    threads: int = option(1, "torch CPU threads (0: torch's default).")
    max_minutes: float = option(0.0, "Stop after this many minutes in all, shared equally "
                                     "among the relations (0: no limit).")
    points_fraction: float = option(0.5, "Share of examples shown as voxel points rather than "
                                         "as boxes.")
    voxel_size: float = option(0.04, "Voxel size of the ground-truth surface voxels, metres.")
    margin_m: float = option(0.1, "Examples closer than this to a threshold are left out "
                                  "(the question generator's margin).")
    contact_margin_m: float = option(0.02, "The same for the contact relations.")
    max_tuples: int = option(3000, "Most triples drawn per scene for between/left/right.")
    train_splits: tuple[str, ...] = option(("train",), "Dataset splits trained on.")
    eval_split: str = option("test", "Held-out split scored after training ('' to skip).")
    eval_per_class: int = option(150, "Held-out yes and no examples scored per relation.")
    net: RelationNetConfig = field(default_factory=RelationNetConfig,
                                   metadata={"help": "Shape of the nets and their grids."})

    def __post_init__(self) -> None:
        unknown = [r for r in self.relations if r not in RELATIONS]
        if unknown or not self.relations:
            raise InputError(f"unknown relation(s) {unknown or 'none given'}; known: "
                             f"{', '.join(RELATIONS)}")
        if self.steps < 1 or self.batch_size < 2 or not self.lr > 0:
            raise InputError("steps >= 1, batch_size >= 2 and lr > 0 are needed")
        if not 0.0 <= self.points_fraction <= 1.0:
            raise InputError(f"points_fraction must be in [0, 1], got {self.points_fraction}")
        if self.max_minutes < 0 or self.threads < 0 or self.max_tuples < 1:
            raise InputError("max_minutes, threads >= 0 and max_tuples >= 1 are needed")

    def margin(self, relation: str) -> float:
        return self.contact_margin_m if relation in CONTACT_RELATIONS else self.margin_m


@dataclass(frozen=True)
class RelationScene:
    """One ground-truth scene: its graph and its objects as instances with surface points."""

    scene_id: str
    ground_truth: GroundTruth
    instances: tuple[Instance, ...]


@dataclass
class Examples:
    """Examples of one relation: rows ``(scene index, subject id, anchor ids...)``.

    yes, no : (n, 2 + anchors) int64 rows; yes_score, no_score : (n,) float64 geometric scores;
    hard : (n_no,) bool, the "no" rows whose subject is within ``NEAR_M`` of the first anchor.
    """

    relation: str
    yes: np.ndarray
    no: np.ndarray
    yes_score: np.ndarray
    no_score: np.ndarray
    hard: np.ndarray

    @property
    def counts(self) -> dict[str, int]:
        return {"yes": len(self.yes), "no": len(self.no), "hard_no": int(self.hard.sum())}


@dataclass(frozen=True)
class TrainResult:
    modules: RelationModules
    figures: dict[str, Any]


# --- data -------------------------------------------------------------------------------------

def load_relation_scenes(datasets: Sequence[str | Path], splits: Sequence[str],
                         voxel_size: float = 0.04, progress: Progress | None = None,
                         cancel: CancelToken | None = None) -> list[RelationScene]:
    """The scenes of ``splits`` of dataset folders, each object with its surface voxels.

    Raises InputError (naming the file) for a folder that is not a dataset or a scene without
    ground truth.
    """
    from ..features.labelled_frames import dataset_scene_dirs
    from ..scene import load_scene

    dirs = [d for ds in datasets for d in dataset_scene_dirs(ds, splits)]
    out = []
    for n, d in enumerate(dirs):
        check(cancel)
        scene = load_scene(d, check_images=False)
        gt = scene.ground_truth
        if gt is None:
            raise SceneError("no scene.json ground truth to learn relations from", d)
        pts = object_voxels(gt, voxel_size)
        insts = tuple(replace(i, points=pts.get(i.id)) for i in GroundTruthView(gt).instances())
        out.append(RelationScene(gt.scene_id, gt, insts))
        report(progress, n + 1, len(dirs), f"voxelised {gt.scene_id}")
    return out


def object_voxels(gt: GroundTruth, voxel_size: float = 0.04, seed: int = 0
                  ) -> dict[int, np.ndarray]:
    """Per object id, (n, 3) float64 world-frame centres of the lattice voxels (nodes at integer
    multiples of ``voxel_size``) its own faces of the ground-truth mesh pass through (sampled
    about four times per voxel side). Objects without a face range are left out."""
    import trimesh

    from ..segment.sources import sample_surface

    if gt.mesh_path is None or not gt.mesh_path.is_file():
        raise SceneError("the ground-truth mesh named in scene.json is missing",
                         gt.mesh_path or gt.scene_id)
    try:
        mesh = trimesh.load(gt.mesh_path, process=False, force="mesh")
    except Exception as exc:  # noqa: BLE001 - any parse failure is a bad file
        raise SceneError(f"cannot read the ground-truth mesh ({exc})", gt.mesh_path) from exc
    verts, faces = np.asarray(mesh.vertices, np.float64), np.asarray(mesh.faces, np.int64)
    out = {}
    for o in gt.objects:
        if o.mesh_faces is None or o.mesh_faces[1] <= o.mesh_faces[0]:
            continue
        pts, _ = sample_surface(verts, faces[o.mesh_faces[0]:o.mesh_faces[1]],
                                voxel_size / 2.0, seed)
        out[o.id] = np.unique(np.rint(pts / voxel_size).astype(np.int64), axis=0) * voxel_size
    return out


def relation_examples(scenes: Sequence[RelationScene], relation: str, cfg: RelationTrainConfig,
                      rng: np.random.Generator) -> Examples:
    """Every labelled example of ``relation`` in ``scenes`` (see the module docstring)."""
    geo = GeometricRelations()
    k = RELATIONS[relation].anchors
    margin = cfg.margin(relation)
    rows: list[tuple[int, ...]] = []
    scores: list[float] = []
    hard: list[bool] = []
    for s, sc in enumerate(scenes):
        insts = sc.instances
        n = len(insts)
        if n < k + 1:
            continue
        if k == 0:
            tuples = [(i,) for i in range(n)]
        elif k == 1:
            tuples = [(i, j) for i in range(n) for j in range(n) if i != j]
        else:
            total = n * (n - 1) * (n - 2)
            if total <= cfg.max_tuples:
                tuples = [(i, j, m) for i in range(n) for j in range(n) for m in range(n)
                          if len({i, j, m}) == 3]
            else:
                tuples = []
                seen = set()
                while len(tuples) < cfg.max_tuples:
                    t = tuple(int(v) for v in rng.choice(n, 3, replace=False))
                    if t not in seen:
                        seen.add(t)
                        tuples.append(t)
        for t in tuples:
            x, anchors = insts[t[0]], tuple(insts[j] for j in t[1:])
            score = float(geo.score(relation, x, anchors))
            if not math.isfinite(score):
                score = -10.0
            if abs(score) < margin:
                continue
            rows.append((s, *(insts[j].id for j in t)))
            scores.append(score)
            hard.append(bool(k) and box_distance(x, anchors[0]) < NEAR_M)
    arr = np.array(rows, np.int64).reshape(-1, 2 + k)
    sc_arr, hard_arr = np.array(scores, float), np.array(hard, bool)
    yes = sc_arr > 0
    return Examples(relation, arr[yes], arr[~yes], sc_arr[yes], sc_arr[~yes], hard_arr[~yes])


def augment(inst: Instance, quarter_turns: int, mirror: bool) -> Instance:
    """``inst`` rotated about the world z axis by ``quarter_turns`` x 90 degrees (about the
    origin), then mirrored in x when ``mirror``; boxes stay axis-aligned."""
    def move(p: np.ndarray) -> np.ndarray:
        p = np.array(p, float, copy=True)
        for _ in range(quarter_turns % 4):
            p[..., 0], p[..., 1] = -p[..., 1].copy(), p[..., 0].copy()
        if mirror:
            p[..., 0] = -p[..., 0]
        return p

    corners = move(np.stack([inst.box_min, inst.box_max]))
    pts = None if inst.points is None else move(inst.points)
    return replace(inst, box_min=tuple(corners.min(0)), box_max=tuple(corners.max(0)),
                   points=pts)


class BatchMaker:
    """Builds input batches of one relation's examples for :class:`RelationModules`."""

    def __init__(self, scenes: Sequence[RelationScene], modules: RelationModules,
                 cfg: RelationTrainConfig) -> None:
        self.modules = modules
        self.cfg = cfg
        self._inst = [{i.id: i for i in sc.instances} for sc in scenes]

    def instances(self, row: np.ndarray, as_points: bool) -> list[Instance]:
        insts = [self._inst[int(row[0])][int(i)] for i in row[1:]]
        if as_points and all(i.points is not None and len(i.points) for i in insts):
            return insts
        return [replace(i, points=None) for i in insts]

    def batch(self, relation: str, rows: np.ndarray, rng: np.random.Generator | None
              ) -> tuple[np.ndarray, np.ndarray]:
        """(B, C, G, G, G) grids and (B, 6) scalars; augmented and mixed when ``rng`` is given,
        else boxes unchanged (use :meth:`instances` with a representation to choose)."""
        grids, scalars = [], []
        for row in rows:
            if rng is None:
                insts = self.instances(row, False)
            else:
                insts = self.instances(row, rng.random() < self.cfg.points_fraction)
                turns = int(rng.integers(4))
                mirror = relation not in ("left", "right") and bool(rng.integers(2))
                insts = [augment(i, turns, mirror) for i in insts]
            g, s = self.modules.inputs(relation, insts[0], tuple(insts[1:]))
            grids.append(g)
            scalars.append(s)
        return np.stack(grids), np.stack(scalars)

    def batch_as(self, relation: str, rows: np.ndarray, as_points: bool
                 ) -> tuple[np.ndarray, np.ndarray]:
        """Un-augmented inputs, every example shown as points (where it has them) or boxes."""
        grids, scalars = [], []
        for row in rows:
            insts = self.instances(row, as_points)
            g, s = self.modules.inputs(relation, insts[0], tuple(insts[1:]))
            grids.append(g)
            scalars.append(s)
        return np.stack(grids), np.stack(scalars)


def _draw(ex: Examples, n_yes: int, n_no: int, rng: np.random.Generator
          ) -> tuple[np.ndarray, np.ndarray]:
    """Rows and scores: ``n_yes`` yes, ``n_no`` no (half of them hard when there are any)."""
    yi = rng.integers(len(ex.yes), size=n_yes)
    hard_idx = np.flatnonzero(ex.hard)
    n_hard = n_no // 2 if len(hard_idx) else 0
    ni = np.concatenate([rng.choice(hard_idx, n_hard) if n_hard else np.zeros(0, np.int64),
                         rng.integers(len(ex.no), size=n_no - n_hard)]).astype(np.int64)
    rows = np.concatenate([ex.yes[yi], ex.no[ni]])
    return rows, np.concatenate([ex.yes_score[yi], ex.no_score[ni]])


# --- training -----------------------------------------------------------------------------------

def train_relation_modules(datasets: Sequence[str | Path], cfg: RelationTrainConfig | None = None,
                           progress: Progress | None = None, cancel: CancelToken | None = None,
                           scenes: Sequence[RelationScene] | None = None) -> TrainResult:
    """Train one net per relation on the ``cfg.train_splits`` of dataset folders.

    ``scenes`` (already loaded training scenes) replaces reading ``datasets``. Returns the
    modules (``meta`` filled with the data sizes, losses and held-out accuracy) and the figures.
    Raises InputError when a relation has no "yes" or no "no" example in the data.
    """
    import torch

    cfg = cfg or RelationTrainConfig()
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    t0 = time.time()
    if scenes is None:
        scenes = load_relation_scenes(datasets, cfg.train_splits, cfg.voxel_size, progress, cancel)
    if not scenes:
        raise InputError(f"the datasets hold no scenes in split(s) {'/'.join(cfg.train_splits)}")
    modules = RelationModules(cfg.net, cfg.relations)
    maker = BatchMaker(scenes, modules, cfg)
    examples = {r: relation_examples(scenes, r, cfg, rng) for r in cfg.relations}
    empty = [f"{r} ({'yes' if not len(e.yes) else 'no'})" for r, e in examples.items()
             if not len(e.yes) or not len(e.no)]
    if empty:
        raise InputError(f"no examples of {', '.join(empty)} in the training scenes; use more "
                         f"or larger scenes")
    budget = cfg.max_minutes * 60.0 / len(cfg.relations) if cfg.max_minutes else math.inf
    total = cfg.steps * len(cfg.relations)
    per_relation: dict[str, dict[str, Any]] = {}
    done = 0
    for r in cfg.relations:
        net, ex, temp = modules.nets[r], examples[r], modules.specs[r].temperature_m
        net.train()
        opt = torch.optim.AdamW(net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
        start, losses, steps = time.time(), [], 0
        for step in range(cfg.steps):
            check(cancel)
            if time.time() - start > budget:
                break
            # cosine decay over the run, whichever of the step count or the clock ends it
            frac = max(step / cfg.steps, (time.time() - start) / budget)
            for group in opt.param_groups:
                group["lr"] = cfg.lr * (0.05 + 0.95 * 0.5 * (1 + math.cos(math.pi * frac)))
            half = cfg.batch_size // 2
            rows, score = _draw(ex, half, cfg.batch_size - half, rng)
            grids, scalars = maker.batch(r, rows, rng)
            target = torch.sigmoid(torch.as_tensor(score / temp, dtype=torch.float32))
            logits = net(torch.as_tensor(grids), torch.as_tensor(scalars))
            loss = torch.nn.functional.binary_cross_entropy_with_logits(logits, target)
            opt.zero_grad()
            loss.backward()
            opt.step()
            losses.append(float(loss.detach()))
            steps += 1
            done += 1
            report(progress, done, total, f"{r} loss {np.mean(losses[-20:]):.3f}")
        net.eval()
        per_relation[r] = {"steps": steps, "seconds": round(time.time() - start, 1),
                           "final_loss": round(float(np.mean(losses[-20:])), 4),
                           "examples": ex.counts}
        log.info("relation %s: %d steps in %.0f s, loss %.3f, %s", r, steps,
                 time.time() - start, per_relation[r]["final_loss"], ex.counts)
        total -= cfg.steps - steps
    figures: dict[str, Any] = {
        "train_scenes": len(scenes), "train_seconds": round(time.time() - t0, 1),
        "seed": cfg.seed, "threads": cfg.threads, "batch_size": cfg.batch_size, "lr": cfg.lr,
        "points_fraction": cfg.points_fraction, "voxel_size": cfg.voxel_size,
        "margin_m": cfg.margin_m, "contact_margin_m": cfg.contact_margin_m,
        "train_splits": list(cfg.train_splits), "datasets": [str(d) for d in datasets],
        "relations": per_relation,
        "n_parameters": modules.n_parameters()}
    if cfg.eval_split:
        held = load_relation_scenes(datasets, (cfg.eval_split,), cfg.voxel_size, None, cancel)
        figures["eval"] = {"split": cfg.eval_split, "scenes": len(held),
                           **evaluate_relation_modules(modules, held, cfg)}
    modules.meta["training"] = figures
    return TrainResult(modules, figures)


# --- scores -------------------------------------------------------------------------------------

def evaluate_relation_modules(modules: RelationModules, scenes: Sequence[RelationScene],
                              cfg: RelationTrainConfig | None = None) -> dict[str, Any]:
    """Accuracy of each net against the geometric definitions on held-out ``scenes``.

    Per relation, up to ``cfg.eval_per_class`` yes and as many no examples (half hard where
    there are any), un-augmented, shown once as boxes and once as voxel points. Returns
    ``{"per_relation": {rel: {"boxes": acc, "points": acc, "n": n}}, "mean_boxes": ...,
    "mean_points": ...}``.
    """
    cfg = cfg or RelationTrainConfig()
    rng = np.random.default_rng(cfg.seed + 1)
    maker = BatchMaker(scenes, modules, cfg)
    out: dict[str, Any] = {}
    for r in modules.relations:
        ex = relation_examples(scenes, r, cfg, rng)
        if not len(ex.yes) or not len(ex.no):
            out[r] = {"n": 0, "boxes": None, "points": None, "examples": ex.counts}
            continue
        m = min(cfg.eval_per_class, len(ex.yes), len(ex.no))
        yi = rng.choice(len(ex.yes), m, replace=False)
        hard_idx, easy_idx = np.flatnonzero(ex.hard), np.flatnonzero(~ex.hard)
        n_hard = min(m // 2, len(hard_idx))
        ni = np.concatenate([rng.choice(hard_idx, n_hard, replace=False),
                             rng.choice(easy_idx, min(m - n_hard, len(easy_idx)),
                                        replace=False)]).astype(np.int64)
        rows = np.concatenate([ex.yes[yi], ex.no[ni]])
        truth = np.r_[np.ones(len(yi), bool), np.zeros(len(ni), bool)]
        res: dict[str, Any] = {"n": int(len(rows)), "examples": ex.counts}
        for name, as_points in (("boxes", False), ("points", True)):
            pred = np.concatenate([modules.logits(r, *maker.batch_as(r, rows[i:i + 64],
                                                                     as_points)) > 0
                                   for i in range(0, len(rows), 64)])
            res[name] = round(float(np.mean(pred == truth)), 4)
        out[r] = res
    scored = [v for v in out.values() if v["n"]]
    return {"per_relation": out,
            "mean_boxes": round(float(np.mean([v["boxes"] for v in scored])), 4)
            if scored else None,
            "mean_points": round(float(np.mean([v["points"] for v in scored])), 4)
            if scored else None}


class _PointsView(GroundTruthView):
    """A ground-truth view whose instances carry their surface voxel points."""

    def __init__(self, scene: RelationScene) -> None:
        super().__init__(scene.ground_truth)
        self._instances = scene.instances


def relation_question_accuracy(scenes: Sequence[RelationScene], backend: Any,
                               families: tuple[int, ...] = (2,), max_hops: int = 1,
                               seed: int = 0, as_points: bool = False) -> dict[str, Any]:
    """Generated questions of ``families`` (relation by default, up to ``max_hops`` hops)
    answered on ground-truth scene graphs with ``backend``, against the generator's answers.

    ``as_points``: the instances carry their surface voxels (the learned nets see voxels rather
    than boxes). Returns ``{"n", "accuracy", "per_template": {tid: {"n", "accuracy"}},
    "errors"}`` (``errors``: questions whose execution failed, counted wrong).
    """
    from ..datagen.questions import QuestionConfig, generate_questions
    from .executor import ExecutionError, execute

    qcfg = QuestionConfig(families=families, max_hops=max_hops)
    per: dict[str, list[bool]] = defaultdict(list)
    errors = 0
    for i, sc in enumerate(scenes):
        view = _PointsView(sc) if as_points else GroundTruthView(sc.ground_truth)
        for q in generate_questions(sc.ground_truth, seed + i, qcfg):
            try:
                ok = execute(q.program, view, relations=backend).answer == q.answer
            except ExecutionError:
                ok, errors = False, errors + 1
            per[q.template].append(ok)
    n = sum(len(v) for v in per.values())
    return {"n": n, "accuracy": round(sum(sum(v) for v in per.values()) / n, 4) if n else None,
            "per_template": {t: {"n": len(v), "accuracy": round(float(np.mean(v)), 4)}
                             for t, v in sorted(per.items())},
            "errors": errors}
