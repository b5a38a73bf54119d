"""A learned 3D context head: superpoint features refined from their geometry and neighbours.

A 2D pixel encoder at 160 px cannot tell a pillow from a sofa or a cup from a bowl; the 3D field
can: a coffee table is low, a pillow lies on a sofa or bed, a cup sits on a table. The head maps
each superpoint (:mod:`clr3d_core.grounding.superpoints`) to a refined feature **in the same
text space** as the pooled pixel features, so grounding stays the dot product with text
embeddings and a typed concept never seen in training is still grounded through its text.

Inputs of superpoint ``s`` (:func:`superpoint_inputs`; world frame, metres, z up):

* ``f_s`` (D,): the unit direction of the rendering-weighted mean of its voxels' fused features;
* geometry (:data:`GEOMETRY_NAMES`): heights of its centroid, bottom and top above the scene's
  floor level (the 2nd percentile of all voxel heights) and of its top below the ceiling level
  (the 98th percentile), its vertical extent and its two horizontal PCA extents (standard
  deviations), log voxel count, mean ``|n_z|`` and spread of the density-gradient normals
  (:func:`~clr3d_core.grounding.superpoints.density_normals`), mean field colour
  (:func:`~clr3d_core.grounding.superpoints.node_colours`), and the pooled feature's length
  (how much its voxels agree);
* its neighbours: superpoints joined to it by a 26-neighbour lattice edge
  (:func:`~clr3d_core.grounding.superpoints.lattice_edges`), split into those whose centroid
  lies lower, higher, or at about the same height (within ``level_band`` metres).

Network (:func:`build_module`): an MLP embeds ``[f_s, geometry]`` to ``hidden`` channels, then
``rounds`` rounds of message passing ``h <- h + MLP([h, mean_all, mean_below, mean_above])``
(means over the graph neighbours, zero when none), and a linear map to a residual ``delta`` (D,)
initialised to zero. The output is ``normalize(f_s + delta)``: a unit feature in text space that
equals the pooled direction until training teaches it otherwise.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import InputError
from ..storage import file_digest

if TYPE_CHECKING:
    from .head_guard import SmallObjectGuard

log = logging.getLogger(__name__)

FORMAT = "clr3d-context-head"
VERSION = 1
WEIGHTS_NAME = "context_head.pt"
WEIGHTS_ENV = "CLR3D_CONTEXT_HEAD_WEIGHTS"
"""Environment variable naming other ``.pt`` weights for the context head."""

GEOMETRY_NAMES = ("z_centroid", "z_bottom", "z_top", "below_ceiling", "extent_z", "extent_h1",
                  "extent_h2", "log_voxels", "normal_z", "normal_spread", "red", "green", "blue",
                  "agreement")
"""Names of the columns of :func:`superpoint_geometry`."""

HEAD_CHOICES = ("default", "none")
"""``head`` values besides a weights path: ``default`` applies the shipped weights when they
exist, ``none`` never applies a head (the pooled features, for the ablation)."""


@dataclass(frozen=True)
class ContextHeadConfig:
    """Shape of the context head."""

    feature_dim: int = field(default=384, metadata={
        "help": "dimension D of the pixel features and text embeddings (MiniLM: 384)"})
    hidden: int = field(default=128, metadata={"help": "channels of the superpoint embedding"})
    rounds: int = field(default=2, metadata={
        "help": "rounds of message passing over the superpoint adjacency graph"})
    level_band: float = field(default=0.1, metadata={
        "help": "neighbours whose centroid height differs by less than this (m) are 'beside', "
                "others 'below' or 'above'"})

    def __post_init__(self) -> None:
        if self.feature_dim < 1 or self.hidden < 1:
            raise InputError("context head feature_dim and hidden must be positive")
        if self.rounds < 0:
            raise InputError(f"context head rounds must be >= 0, got {self.rounds}")
        if not self.level_band >= 0:
            raise InputError(f"context head level_band must be >= 0, got {self.level_band}")

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "ContextHeadConfig":
        known = {k: d[k] for k in cls.__dataclass_fields__ if k in d}
        return cls(**known)


@dataclass(frozen=True)
class VoxelContext:
    """What the head reads about one scene's superpoints (world frame, metres, z up).

    points : (M, 3) float64 voxel centres; ijk : (M, 3) int64 their lattice indices.
    segment : (M,) int64 superpoint of each voxel, ``0 .. count - 1``.
    normals : (M, 3) unit density-gradient normals (zero where flat); colours : (M, 3) in [0, 1].
    pooled : (count, D) float32 rendering-weighted mean feature of each superpoint (not unit).
    """

    points: np.ndarray
    ijk: np.ndarray
    segment: np.ndarray
    count: int
    normals: np.ndarray
    colours: np.ndarray
    pooled: np.ndarray


@dataclass(frozen=True)
class SuperpointInputs:
    """The head's input for S superpoints.

    features : (S, D) float32 unit pooled directions (zero rows stay zero).
    geometry : (S, G) float32 columns :data:`GEOMETRY_NAMES`.
    pairs : (P, 2) int64 adjacent superpoints, each undirected pair once.
    heights : (S,) float32 centroid height above the floor level (m).
    """

    features: np.ndarray
    geometry: np.ndarray
    pairs: np.ndarray
    heights: np.ndarray


def voxel_context(field, grid, sp) -> VoxelContext:
    """The :class:`VoxelContext` of a fused ``grid``
    (:class:`~clr3d_core.features.fusion.FeatureGrid`) over superpoints ``sp`` of ``field``."""
    from .superpoints import density_normals, node_colours, pool_rows

    if len(sp.segment) != len(grid.rows):
        raise InputError(f"{len(sp.segment)} superpoint indices for {len(grid.rows)} voxels")
    ijk = grid.geometry.unflat_index(np.asarray(grid.rows, np.int64)).astype(np.int64)
    normals = density_normals(field.node_sigma().cpu().numpy(), ijk)
    colours = node_colours(field, grid.rows)
    pooled = pool_rows(grid.features, sp.segment, grid.weight, sp.count)
    return VoxelContext(grid.points(), ijk, np.asarray(sp.segment, np.int64), int(sp.count),
                        normals, colours, pooled)


def superpoint_geometry(ctx: VoxelContext) -> np.ndarray:
    """(S, G) float32 geometry columns :data:`GEOMETRY_NAMES` (see the module docstring)."""
    seg, s = ctx.segment, ctx.count
    pts = np.asarray(ctx.points, np.float64)
    n = np.bincount(seg, minlength=s).astype(np.float64)
    safe = np.maximum(n, 1.0)
    z = pts[:, 2]
    floor, ceiling = (np.percentile(z, (2, 98)) if len(z) else (0.0, 0.0))

    def mean(v):
        return np.bincount(seg, weights=v, minlength=s) / safe

    zc = mean(z)
    zmin = np.full(s, np.inf)
    np.minimum.at(zmin, seg, z)
    zmax = np.full(s, -np.inf)
    np.maximum.at(zmax, seg, z)
    zmin, zmax = np.where(n > 0, zmin, zc), np.where(n > 0, zmax, zc)
    # horizontal PCA extents: eigenvalues of the 2x2 covariance of x, y
    mx, my = mean(pts[:, 0]), mean(pts[:, 1])
    dx, dy = pts[:, 0] - mx[seg], pts[:, 1] - my[seg]
    cxx, cyy, cxy = mean(dx * dx), mean(dy * dy), mean(dx * dy)
    half_tr, det = 0.5 * (cxx + cyy), cxx * cyy - cxy ** 2
    disc = np.sqrt(np.maximum(half_tr ** 2 - det, 0.0))
    e1, e2 = np.sqrt(np.maximum(half_tr + disc, 0.0)), np.sqrt(np.maximum(half_tr - disc, 0.0))
    nrm = np.asarray(ctx.normals, np.float64)
    nz = mean(np.abs(nrm[:, 2]))
    # spread: 1 - |mean of sign-aligned normals| (0 for a flat patch, ~1 for a rough one)
    flip = np.where(nrm @ np.array([0.577, 0.577, 0.577]) < 0, -1.0, 1.0)
    al = nrm * flip[:, None]
    known = mean((np.abs(nrm).sum(1) > 0).astype(np.float64))
    mlen = np.linalg.norm(np.stack([mean(al[:, i]) for i in range(3)], 1), axis=1)
    spread = np.where(known > 0, 1.0 - mlen / np.maximum(known, 1e-9), 0.0)
    col = np.asarray(ctx.colours, np.float64)
    pooled = np.asarray(ctx.pooled, np.float64)
    agree = np.linalg.norm(pooled, axis=1)
    geo = np.stack([zc - floor, zmin - floor, zmax - floor, ceiling - zmax, zmax - zmin, e1, e2,
                    np.log1p(n), nz, spread, mean(col[:, 0]), mean(col[:, 1]), mean(col[:, 2]),
                    agree], 1)
    return geo.astype(np.float32)


def superpoint_pairs(ijk: np.ndarray, segment: np.ndarray) -> np.ndarray:
    """(P, 2) int64 distinct unordered pairs of superpoints joined by a 26-neighbour lattice edge
    between two of their voxels (``ijk`` (M, 3) int64, ``segment`` (M,) int64)."""
    from .superpoints import lattice_edges

    e = lattice_edges(ijk)
    a, b = segment[e[:, 0]], segment[e[:, 1]]
    cross = a != b
    lo, hi = np.minimum(a[cross], b[cross]), np.maximum(a[cross], b[cross])
    if not len(lo):
        return np.zeros((0, 2), np.int64)
    return np.unique(np.stack([lo, hi], 1), axis=0).astype(np.int64)


def superpoint_inputs(ctx: VoxelContext) -> SuperpointInputs:
    """The head's :class:`SuperpointInputs` of a scene's :class:`VoxelContext`."""
    pooled = np.asarray(ctx.pooled, np.float32)
    norm = np.linalg.norm(pooled, axis=1, keepdims=True)
    feats = np.where(norm > 0, pooled / np.maximum(norm, 1e-12), 0.0).astype(np.float32)
    geo = superpoint_geometry(ctx)
    return SuperpointInputs(feats, geo, superpoint_pairs(ctx.ijk, ctx.segment), geo[:, 0].copy())


def build_module(cfg: ContextHeadConfig):
    """The torch module of the head (see the module docstring): ``forward(features (S, D),
    geometry (S, G), pairs (P, 2) int64, heights (S,)) -> (S, D)`` unit features."""
    import torch
    from torch import nn

    g = len(GEOMETRY_NAMES)

    class Net(nn.Module):
        def __init__(self):
            super().__init__()
            # fixed scales bring the geometry columns to about unit range
            self.register_buffer("geo_scale", torch.tensor(
                [1.0, 1.0, 1.0, 1.0, 1.0, 2.0, 2.0, 0.2, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]))
            h = cfg.hidden
            self.embed = nn.Sequential(nn.Linear(cfg.feature_dim + g, h), nn.GELU(),
                                       nn.Linear(h, h))
            self.rounds = nn.ModuleList(
                nn.Sequential(nn.LayerNorm(4 * h), nn.Linear(4 * h, h), nn.GELU(),
                              nn.Linear(h, h)) for _ in range(cfg.rounds))
            self.out = nn.Sequential(nn.LayerNorm(h), nn.Linear(h, cfg.feature_dim))
            nn.init.zeros_(self.out[1].weight)
            nn.init.zeros_(self.out[1].bias)

        def forward(self, features, geometry, pairs, heights):
            s = features.shape[0]
            h = self.embed(torch.cat([features, geometry * self.geo_scale], 1))
            src = torch.cat([pairs[:, 0], pairs[:, 1]])
            dst = torch.cat([pairs[:, 1], pairs[:, 0]])
            dz = heights[src] - heights[dst]
            groups = [torch.ones_like(dz, dtype=torch.bool), dz < -cfg.level_band,
                      dz > cfg.level_band]
            for layer in self.rounds:
                means = []
                for m in groups:
                    acc = h.new_zeros(s, h.shape[1]).index_add_(0, dst[m], h[src[m]])
                    cnt = h.new_zeros(s).index_add_(0, dst[m], h.new_ones(int(m.sum())))
                    means.append(acc / cnt.clamp(min=1.0)[:, None])
                h = h + layer(torch.cat([h, *means], 1))
            out = features + self.out(h)
            return out / out.norm(dim=1, keepdim=True).clamp(min=1e-12)

    return Net()


class ContextHead:
    """A context head: config, torch module and metadata (training figures, vocabulary)."""

    def __init__(self, cfg: ContextHeadConfig | None = None, meta: dict | None = None) -> None:
        self.cfg = cfg or ContextHeadConfig()
        self.module = build_module(self.cfg)
        self.meta = dict(meta or {})
        self.path: Path | None = None

    @property
    def guard(self) -> "SmallObjectGuard | None":
        """The :class:`~clr3d_core.grounding.head_guard.SmallObjectGuard` its metadata's
        ``"guard"`` entry describes, or None (applied unguarded)."""
        from .head_guard import SmallObjectGuard

        return SmallObjectGuard.from_meta(self.meta.get("guard"))

    @property
    def vocabulary(self) -> tuple[str, ...]:
        """The labels it was trained on (metadata ``"vocabulary"``; the default vocabulary
        when absent)."""
        from .concepts import default_vocabulary

        return tuple(self.meta.get("vocabulary") or default_vocabulary())

    def tensors(self, inputs: SuperpointInputs):
        """The torch tensors of ``inputs`` for :attr:`module`."""
        import torch

        if inputs.features.shape[1] != self.cfg.feature_dim:
            raise InputError(f"the context head takes {self.cfg.feature_dim}-d features, got "
                             f"{inputs.features.shape[1]}-d ones")
        return (torch.from_numpy(np.ascontiguousarray(inputs.features, np.float32)),
                torch.from_numpy(np.ascontiguousarray(inputs.geometry, np.float32)),
                torch.from_numpy(np.ascontiguousarray(inputs.pairs, np.int64)),
                torch.from_numpy(np.ascontiguousarray(inputs.heights, np.float32)))

    def refine(self, inputs: SuperpointInputs) -> np.ndarray:
        """(S, D) float32 unit refined features of the superpoints (rows whose pooled feature
        is zero stay zero: no pixel reached them)."""
        import torch

        if len(inputs.features) == 0:
            return np.zeros((0, self.cfg.feature_dim), np.float32)
        self.module.eval()
        with torch.no_grad():
            out = self.module(*self.tensors(inputs)).numpy()
        empty = ~(np.abs(inputs.features).sum(1) > 0)
        out[empty] = 0.0
        return out.astype(np.float32)

    def save(self, path: str | Path, overwrite: bool = False) -> tuple[Path, Path]:
        """Write ``path`` (.pt state dict) and its ``.json`` (config, metadata) atomically
        (:func:`~clr3d_core.model_files.save_model_files`: OutputExistsError when either exists
        and ``overwrite`` is false)."""
        from ..model_files import save_model_files

        return save_model_files(self.module, path, {
            "format": FORMAT, "version": VERSION, "config": self.cfg.to_dict(), **self.meta},
            overwrite)


def shipped_head_path() -> Path:
    """The shipped weights ``assets/models/context_head.pt`` (``$CLR3D_CONTEXT_HEAD_WEIGHTS``
    when set)."""
    from ..features.lseg import shipped_weights_path

    return shipped_weights_path(WEIGHTS_NAME, WEIGHTS_ENV)


_LOADED: dict[tuple, ContextHead] = {}


def load_context_head(path: str | Path | None = None) -> ContextHead:
    """Read weights written by :meth:`ContextHead.save`
    (:func:`~clr3d_core.model_files.read_model_files`, ``torch.load(weights_only=True)``);
    None: :func:`shipped_head_path`. InputError naming the file when missing or wrong."""
    from ..model_files import load_state, read_model_files

    path = Path(path) if path is not None else shipped_head_path()
    meta, state = read_model_files(path, FORMAT, VERSION, "train them with 'clr3d train "
                                   "context-head DATASET' or pass another path")
    head = ContextHead(ContextHeadConfig.from_dict(meta.get("config", {})),
                       {k: v for k, v in meta.items() if k not in ("format", "version",
                                                                   "config")})
    load_state(head.module, state, path)
    from .head_guard import SmallObjectGuard

    try:  # a malformed guard entry is refused on loading, not at the first refinement
        SmallObjectGuard.from_meta(head.meta.get("guard"))
    except InputError as exc:
        raise InputError(str(exc), path.with_suffix(".json")) from None
    head.module.eval()
    head.path = path
    return head


def resolve_head(spec: str | Path | None = "default") -> ContextHead | None:
    """The head to apply: ``"none"`` (or None) -> no head; ``"default"`` -> the shipped weights
    when the file exists, else no head; anything else -> the weights at that path (InputError
    when missing). Loaded once per process, path and file digest."""
    if spec is None or str(spec) == "none":
        return None
    if str(spec) == "default":
        path = shipped_head_path()
        if not path.is_file():
            return None
    else:
        path = Path(spec)
        if not path.is_file():
            raise InputError("context-head weights not found", path)
    key = (str(path.resolve()), file_digest(path))
    if key not in _LOADED:
        _LOADED[key] = load_context_head(path)
    return _LOADED[key]


def head_key(head: ContextHead | None) -> dict:
    """JSON cache-key entry naming ``head`` by its weights' digest and its guard (None: no
    head)."""
    if head is None:
        return {"context_head": None}
    digest = file_digest(head.path) if head.path is not None else "unsaved"
    return _key(digest, head.meta.get("guard"))


def _key(digest: str, guard: dict | None) -> dict:
    return {"context_head": digest} if guard is None else {"context_head": digest,
                                                           "head_guard": guard}


def default_head_key(features: str = "lseg") -> dict:
    """:func:`head_key` of the head that ``head="default"`` applies to ``features`` (the shipped
    weights when present; only ``lseg`` features are refined), reading only its metadata."""
    from ..model_files import read_metadata

    if features != "lseg":
        return {}
    path = shipped_head_path()
    if not path.is_file():
        return {"context_head": None}
    return _key(file_digest(path), read_metadata(path).get("guard"))


def refine_voxel_features(head: ContextHead, ctx: VoxelContext,
                          embed: Callable[[Sequence[str]], np.ndarray],
                          fused: np.ndarray | None = None) -> np.ndarray:
    """(M, D) float32 per-voxel features: every voxel takes its superpoint's refined unit
    feature (:meth:`ContextHead.refine` of :func:`superpoint_inputs`), or its pooled one where
    the head's guard keeps it (:class:`~clr3d_core.grounding.head_guard.SmallObjectGuard`;
    ``embed``: words -> (K, D) unit text embeddings of the pixel features' text space), or,
    given the (M, D) per-voxel ``fused`` features, its own fused direction where the guard
    keeps the voxel (:meth:`~clr3d_core.grounding.head_guard.SmallObjectGuard.keep_voxels`)."""
    inputs = superpoint_inputs(ctx)
    out = head.refine(inputs)
    guard = head.guard
    if guard is None:
        return out[ctx.segment]
    kept = guard.keep(inputs.features, out, head.vocabulary, embed)
    out[kept] = inputs.features[kept]
    if kept.any():
        log.info("the head's guard kept the pooled small-object label of %d of %d "
                 "superpoints", int(kept.sum()), len(kept))
    out = out[ctx.segment]
    if fused is not None:
        fused = np.asarray(fused, np.float32)
        own = guard.keep_voxels(fused, out, head.vocabulary, embed)
        norms = np.linalg.norm(fused[own], axis=1, keepdims=True)
        out[own] = fused[own] / np.maximum(norms, 1e-12)
        if own.any():
            log.info("the head's guard kept the fused small-object label of %d of %d voxels",
                     int(own.sum()), len(own))
    return out
