"""The paper's learned relation modules: one small 3D conv net per relation over voxel grids.

3D-CLR decides each relation with a small 3D convolutional network over the concatenated voxel
grids of the instances involved (one grid for large/small, two for binary relations, three for
between and for left/right with the viewer). This module builds those grids, defines the nets and
the relation back-end ``"learned"`` (:class:`LearnedRelations`) that runs them; training lives in
:mod:`clr3d_core.reason.relation_train`.

**Input grids.** Every net sees a ``(C, G, G, G)`` float32 occupancy grid (``G`` =
:attr:`RelationNetConfig.grid`, 24 by default), one channel per instance in the order
``subject, anchor 1, anchor 2`` (for left/right: subject, the target looked at, the viewer).
Conventions, written once here:

* world frame of :mod:`clr3d_core.scene.structures` (metres, z up);
* index order **x, y, z**: ``grid[c, i, j, k]`` is the cell
  ``[origin + (i, j, k) * cell, origin + (i + 1, j + 1, k + 1) * cell)``, ``cell`` being the
  (3,) side lengths of a cell per axis (cell centres at ``origin + (index + 0.5) * cell``), in
  the grid's frame: the world frame, or for the ``view`` framing the world turned about z
  (``p_grid = rotation @ p_world``);
* a value is the fraction of the cell's volume the instance occupies, in [0, 1]. An instance with
  ``points`` (occupied voxel centres, e.g. of a prepared scene) occupies a cube of side
  :attr:`RelationNetConfig.point_size_m` around each point; one without (a ground-truth scene
  graph) occupies its axis-aligned box, widened to at least ``point_size_m`` along each axis.
  Occupancy is computed exactly per axis (separable overlaps), so sub-cell positions show; in a
  turned (``view``) grid a box is cut into pieces of half a cell, each counted as a cube of the
  same volume around its turned centre.

Where the grid sits (the *framing*) depends on what decides the relation (:data:`NET_SPECS`):

* ``box``: the union box of the instances, padded, each axis stretched to ``G`` cells
  independently. inside / above / below / on_top_of compare box faces axis by axis, which
  per-axis scaling leaves unchanged, and thin contact gaps get the finest resolution.
* ``cube``: the union box, padded, made a cube (one cell size on every axis) so that angles and
  ratios of distances stay true: close, far.
* ``view``: a cube like ``cube`` in a frame turned about z so that its +x axis points from one
  instance to another (``NetSpec.axis``): from the viewer to the target for left/right (an
  egocentric grid: +y is the viewer's left), from the first anchor to the second for between.
  The grid's own x, y, z index then run along that frame's axes.
* ``fixed``: a cube of fixed side (metres) centred on the subject: large, small (its volume is
  the sum of its channel times the cell volume).

Metric scale matters (close is "within 1 m", on top of "within 5 cm"), so each net also gets six
scalars: ``log(cell / 0.05 m)`` and ``cell / 0.1 m`` per axis (:meth:`GridFrame.scalars`).

**Nets** (:func:`build_relation_net`): the input channels plus three coordinate channels
(cell centres in [-1, 1]) -> ``len(widths)`` stride-2 3x3x3 convolutions with ReLU (24^3 -> 3^3
with the default three) -> flattened, concatenated with the scalars -> a hidden layer of
``hidden`` units -> one logit. ``sigmoid(logit)`` is P(relation holds); the back-end's signed
score is the logit itself (holds iff > 0), and for comparatives and superlatives the logit is the
measure too. Training targets are ``sigmoid(geometric score / temperature)`` (see
:mod:`.relation_train`), so the logit approximates the geometric margin over ``temperature``
and orders candidates the way the geometric measure does near the threshold.

**Weights** ship as ``assets/models/relations.pt`` (a ``torch.save`` of one state dict, keys
``<relation>.<parameter>``, read with ``torch.load(weights_only=True)``) with ``relations.json``
beside it (format, config, framing per relation, how they were trained, held-out accuracy);
``$CLR3D_RELATION_WEIGHTS`` names other weights.
"""

from __future__ import annotations

import json
import logging
import threading
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..options import option
from .relations import COMPARATIVES, RELATIONS, relation_spec
from .sceneview import Instance

log = logging.getLogger(__name__)

FORMAT = "clr3d-relation-nets"
VERSION = 1
WEIGHTS_NAME = "relations.pt"
WEIGHTS_ENV = "CLR3D_RELATION_WEIGHTS"
"""Environment variable naming other ``.pt`` weights for the ``learned`` back-end."""

FRAMINGS = ("box", "cube", "view", "fixed")
N_SCALARS = 6


@dataclass(frozen=True)
class NetSpec:
    """How one relation's net frames its input and how soft its training targets are."""

    framing: str = option("box", "Where the grid sits: box, cube or fixed (module docstring).")
    side_m: float = option(0.0, "Side of the grid in metres for the fixed framing.")
    temperature_m: float = option(0.05, "Training target sigmoid(score / temperature): metres "
                                        "of geometric margin per unit of logit.")
    axis: tuple[int, ...] = option((), "For the view framing: (from, to) positions in "
                                       "(subject, anchors...) of the instances whose centres "
                                       "give the grid's +x direction.")

    def __post_init__(self) -> None:
        if self.framing not in FRAMINGS:
            raise InputError(f"unknown framing {self.framing!r}; choose {', '.join(FRAMINGS)}")
        if self.framing == "fixed" and not self.side_m > 0:
            raise InputError("the fixed framing needs side_m > 0")
        if not self.temperature_m > 0:
            raise InputError("temperature_m must be > 0")
        if self.framing == "view" and (len(self.axis) != 2 or self.axis[0] == self.axis[1]):
            raise InputError("the view framing needs axis = (from, to), two distinct positions")


NET_SPECS: dict[str, NetSpec] = {
    "inside": NetSpec("box", temperature_m=0.01),
    "above": NetSpec("box", temperature_m=0.02),
    "below": NetSpec("box", temperature_m=0.02),
    "on_top_of": NetSpec("box", temperature_m=0.01),
    "close": NetSpec("cube", temperature_m=0.2),
    "far": NetSpec("cube", temperature_m=0.3),
    "large": NetSpec("fixed", side_m=2.4, temperature_m=0.1),
    "small": NetSpec("fixed", side_m=2.4, temperature_m=0.1),
    "between": NetSpec("view", temperature_m=0.05, axis=(1, 2)),
    "left": NetSpec("view", temperature_m=0.15, axis=(2, 1)),
    "right": NetSpec("view", temperature_m=0.15, axis=(2, 1)),
}
"""The framing and target temperature of each relation's net (defaults of new weights; shipped
weights carry their own in the ``.json``)."""


@dataclass(frozen=True)
class RelationNetConfig:
    """Shape of the relation nets and of their input grids (saved beside the weights)."""

    grid: int = option(24, "Cells per axis of the input grid.")
    widths: tuple[int, ...] = option((16, 32, 64), "Channels of the stride-2 convolutions; the "
                                                   "grid must be divisible by 2**len(widths).")
    hidden: int = option(64, "Units of the hidden fully-connected layer.")
    point_size_m: float = option(0.04, "Side of the cube each instance point (voxel centre) "
                                       "occupies, and the least thickness of a box.")
    pad_fraction: float = option(0.1, "Padding of the union box on each side, as a fraction "
                                      "of its extent (box and cube framings).")
    min_side_m: float = option(0.3, "Least side of the grid along any axis (box and cube).")

    def __post_init__(self) -> None:
        if self.grid < 4 or not self.widths or min(self.widths) < 1 or self.hidden < 1:
            raise InputError("RelationNetConfig: grid >= 4, widths and hidden must be positive")
        if self.grid % (2 ** len(self.widths)):
            raise InputError(f"RelationNetConfig: grid {self.grid} is not divisible by "
                             f"2**{len(self.widths)} (one halving per convolution)")
        if not (self.point_size_m > 0 and self.min_side_m > 0 and self.pad_fraction >= 0):
            raise InputError("RelationNetConfig: point_size_m, min_side_m > 0, pad_fraction >= 0")

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["widths"] = list(self.widths)
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "RelationNetConfig":
        names = ("grid", "widths", "hidden", "point_size_m", "pad_fraction", "min_side_m")
        known = {k: d[k] for k in names if k in d}
        if "widths" in known:
            known["widths"] = tuple(int(w) for w in known["widths"])
        return cls(**known)


# --- grids ----------------------------------------------------------------------------------------

@dataclass(frozen=True)
class GridFrame:
    """Where a grid sits: ``origin`` (3,) float64 min corner in the grid's frame, ``cell`` (3,)
    float64 cell sides in metres, ``size`` cells per axis (index order x, y, z), ``rotation``
    (3, 3) float64 world -> grid frame (a turn about z; None: the world frame itself)."""

    origin: np.ndarray
    cell: np.ndarray
    size: int
    rotation: np.ndarray | None = None

    def to_grid(self, p: np.ndarray) -> np.ndarray:
        """(n, 3) world-frame points in the grid's frame."""
        return p if self.rotation is None else p @ self.rotation.T

    def scalars(self) -> np.ndarray:
        """(6,) float32: ``log(cell / 0.05 m)`` then ``cell / 0.1 m``, per axis x, y, z."""
        return np.concatenate([np.log(self.cell / 0.05), self.cell / 0.1]).astype(np.float32)


def _union_box(instances: Sequence[Instance]) -> tuple[np.ndarray, np.ndarray]:
    lo = np.min([np.asarray(i.box_min, float) for i in instances], axis=0)
    hi = np.max([np.asarray(i.box_max, float) for i in instances], axis=0)
    return lo, hi


def view_rotation(start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """(3, 3) float64 turn about z taking the xy direction ``start -> end`` to +x (identity
    when the two coincide in xy)."""
    d = np.asarray(end, float)[:2] - np.asarray(start, float)[:2]
    n = float(np.linalg.norm(d))
    c, s = (d / n) if n > 1e-9 else (1.0, 0.0)
    return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])


def _box_corners(inst: Instance) -> np.ndarray:
    lo, hi = np.asarray(inst.box_min, float), np.asarray(inst.box_max, float)
    sel = np.array([[i >> 2 & 1, i >> 1 & 1, i & 1] for i in range(8)], bool)
    return np.where(sel, hi, lo)


def grid_frame(spec: NetSpec, instances: Sequence[Instance], cfg: RelationNetConfig) -> GridFrame:
    """The frame of the grid of ``instances`` (subject first) under ``spec``'s framing."""
    g = cfg.grid
    rotation = None
    if spec.framing == "fixed":
        side = np.full(3, float(spec.side_m))
        centre = instances[0].center
    else:
        if spec.framing == "view":
            rotation = view_rotation(instances[spec.axis[0]].center,
                                     instances[spec.axis[1]].center)
            corners = np.concatenate([_box_corners(i) for i in instances]) @ rotation.T
            lo, hi = corners.min(0), corners.max(0)
        else:
            lo, hi = _union_box(instances)
        ext = hi - lo
        side = np.maximum(ext * (1.0 + 2.0 * cfg.pad_fraction), cfg.min_side_m)
        if spec.framing in ("cube", "view"):
            side = np.full(3, float(side.max()))
        centre = (lo + hi) / 2.0
        if rotation is not None:
            return GridFrame(centre - side / 2.0, side / g, g, rotation)
    return GridFrame(centre - side / 2.0, side / g, g)


def _axis_overlap(lo: np.ndarray, hi: np.ndarray, origin: float, cell: float, size: int,
                  span: int) -> tuple[np.ndarray, np.ndarray]:
    """Per interval ``[lo, hi)`` (n,), the first ``span`` cells it may touch along one axis:
    (n, span) int64 cell indices and (n, span) float64 overlap fractions of a cell (0 outside)."""
    first = np.floor((lo - origin) / cell).astype(np.int64)
    idx = first[:, None] + np.arange(span)[None, :]
    edges = origin + idx * cell
    frac = np.clip(np.minimum(hi[:, None], edges + cell) - np.maximum(lo[:, None], edges),
                   0.0, cell) / cell
    frac[(idx < 0) | (idx >= size)] = 0.0
    return np.clip(idx, 0, size - 1), frac


def cuboid_occupancy(frame: GridFrame, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(G, G, G) float32 occupied volume fraction per cell of the union of cuboids.

    lo, hi : (n, 3) float64 world-frame min and max corners. Overlapping cuboids add up and the
    sum is clipped to 1.
    """
    g = frame.size
    out = np.zeros(g * g * g, np.float64)
    lo = np.atleast_2d(np.asarray(lo, float))
    hi = np.atleast_2d(np.asarray(hi, float))
    if not len(lo):
        return out.reshape(g, g, g).astype(np.float32)
    span = [min(g, int(np.ceil(float(np.max(hi[:, a] - lo[:, a])) / frame.cell[a])) + 1)
            for a in range(3)]
    ix, fx = _axis_overlap(lo[:, 0], hi[:, 0], frame.origin[0], frame.cell[0], g, span[0])
    iy, fy = _axis_overlap(lo[:, 1], hi[:, 1], frame.origin[1], frame.cell[1], g, span[1])
    iz, fz = _axis_overlap(lo[:, 2], hi[:, 2], frame.origin[2], frame.cell[2], g, span[2])
    w = fx[:, :, None, None] * fy[:, None, :, None] * fz[:, None, None, :]
    flat = (ix[:, :, None, None] * g + iy[:, None, :, None]) * g + iz[:, None, None, :]
    keep = w > 0
    np.add.at(out, flat[keep], w[keep])
    return np.minimum(out, 1.0).reshape(g, g, g).astype(np.float32)


def instance_occupancy(frame: GridFrame, inst: Instance, cfg: RelationNetConfig) -> np.ndarray:
    """(G, G, G) float32 occupancy of one instance: its points if it has any, else its box."""
    half = cfg.point_size_m / 2.0
    if inst.points is not None and len(inst.points):
        pts = frame.to_grid(np.asarray(inst.points, float).reshape(-1, 3))
        return cuboid_occupancy(frame, pts - half, pts + half)
    lo, hi = np.asarray(inst.box_min, float), np.asarray(inst.box_max, float)
    c, e = (lo + hi) / 2.0, np.maximum(hi - lo, cfg.point_size_m) / 2.0
    if frame.rotation is None:
        return cuboid_occupancy(frame, (c - e)[None], (c + e)[None])
    # a turned grid: the box cut into pieces of at most half a cell, each piece an equal-volume
    # cube around its turned centre (the volume is kept, positions to a quarter of a cell)
    n = np.maximum(1, np.ceil(2.0 * e / (frame.cell.min() / 2.0))).astype(np.int64)
    piece = 2.0 * e / n
    axes = [c[a] - e[a] + (np.arange(n[a]) + 0.5) * piece[a] for a in range(3)]
    centres = frame.to_grid(np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3))
    half_side = float(np.prod(piece)) ** (1.0 / 3.0) / 2.0
    return cuboid_occupancy(frame, centres - half_side, centres + half_side)


def relation_input(relation: str, x: Instance, anchors: Sequence[Instance],
                   cfg: RelationNetConfig | None = None,
                   specs: Mapping[str, NetSpec] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The input of ``relation``'s net for subject ``x`` and its anchors.

    Returns
    -------
    grid : (1 + anchors, G, G, G) float32, channels subject then anchors, index order x, y, z.
    scalars : (6,) float32, see :meth:`GridFrame.scalars`.
    """
    spec_r = relation_spec(relation)
    if len(anchors) != spec_r.anchors:
        raise InputError(f"relation {relation!r} takes {spec_r.anchors} anchor(s), "
                         f"got {len(anchors)}")
    cfg = cfg or RelationNetConfig()
    spec = (specs or NET_SPECS)[relation]
    insts = (x, *anchors)
    frame = grid_frame(spec, insts, cfg)
    grid = np.stack([instance_occupancy(frame, i, cfg) for i in insts])
    return grid, frame.scalars()


# --- nets -------------------------------------------------------------------------------------

def build_relation_net(in_channels: int, cfg: RelationNetConfig):
    """A torch module ``net(grid (B, C, G, G, G), scalars (B, 6)) -> (B,) logits``."""
    import torch
    from torch import nn

    class RelationNet(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            g = cfg.grid
            axis = (torch.arange(g, dtype=torch.float32) + 0.5) / g * 2.0 - 1.0
            coords = torch.stack(torch.meshgrid(axis, axis, axis, indexing="ij"))
            self.register_buffer("coords", coords[None], persistent=False)
            layers: list[nn.Module] = []
            c = in_channels + 3
            for w in cfg.widths:
                layers += [nn.Conv3d(c, w, 3, stride=2, padding=1), nn.ReLU(inplace=True)]
                c = w
            self.trunk = nn.Sequential(*layers)
            side = g // 2 ** len(cfg.widths)
            self.head = nn.Sequential(nn.Linear(c * side ** 3 + N_SCALARS, cfg.hidden),
                                      nn.ReLU(inplace=True), nn.Linear(cfg.hidden, 1))

        def forward(self, grid, scalars):
            b = grid.shape[0]
            z = self.trunk(torch.cat([grid, self.coords.expand(b, -1, -1, -1, -1)], 1))
            return self.head(torch.cat([z.flatten(1), scalars], 1))[:, 0]

    return RelationNet()


class RelationModules:
    """One net per relation (torch modules), their config and how they were made.

    nets : relation name -> module; specs : relation name -> :class:`NetSpec`; meta : what the
    ``.json`` records besides the config (training figures).
    """

    def __init__(self, cfg: RelationNetConfig | None = None,
                 relations: Sequence[str] = tuple(RELATIONS),
                 specs: Mapping[str, NetSpec] | None = None,
                 meta: dict[str, Any] | None = None) -> None:
        self.cfg = cfg or RelationNetConfig()
        unknown = [r for r in relations if r not in RELATIONS]
        if unknown:
            raise InputError(f"unknown relation(s) {unknown}; known: {', '.join(RELATIONS)}")
        specs = dict(specs or NET_SPECS)
        self.specs = {r: specs[r] for r in relations}
        self.nets = {r: build_relation_net(1 + RELATIONS[r].anchors, self.cfg) for r in relations}
        self.meta = dict(meta or {})
        self._lock = threading.Lock()

    @property
    def relations(self) -> tuple[str, ...]:
        return tuple(self.nets)

    def n_parameters(self) -> int:
        return sum(p.numel() for n in self.nets.values() for p in n.parameters())

    def inputs(self, relation: str, x: Instance, anchors: Sequence[Instance]
               ) -> tuple[np.ndarray, np.ndarray]:
        """:func:`relation_input` with these modules' config and framing."""
        return relation_input(relation, x, anchors, self.cfg, self.specs)

    def logits(self, relation: str, grids: np.ndarray, scalars: np.ndarray) -> np.ndarray:
        """(B,) float64 logits of ``relation``'s net for (B, C, G, G, G) grids, (B, 6) scalars."""
        import torch

        net = self._net(relation)
        with self._lock, torch.inference_mode():
            net.eval()
            out = net(torch.as_tensor(grids, dtype=torch.float32),
                      torch.as_tensor(scalars, dtype=torch.float32))
        return out.double().numpy()

    def _net(self, relation: str):
        try:
            return self.nets[relation]
        except KeyError:
            raise InputError(f"these relation nets have no net for {relation!r}; they have "
                             f"{', '.join(self.nets)}") from None

    def state_dict(self) -> dict[str, Any]:
        return {f"{r}.{k}": v.detach().cpu() for r, n in self.nets.items()
                for k, v in n.state_dict().items()}

    def save(self, path: str | Path, overwrite: bool = False) -> tuple[Path, Path]:
        """Write ``path`` (.pt state dict) and ``path.with_suffix('.json')`` atomically.

        Raises OutputExistsError when either exists and ``overwrite`` is false.
        """
        import io

        import torch

        from ..errors import OutputExistsError
        from ..storage import write_bytes, write_json

        path = Path(path)
        if path.suffix != ".pt":
            raise InputError("relation-net weights must be a .pt file", path)
        meta_path = path.with_suffix(".json")
        for p in (path, meta_path):
            if p.exists() and not overwrite:
                raise OutputExistsError("already exists (use --force to replace it)", p)
        buf = io.BytesIO()
        torch.save(self.state_dict(), buf)
        write_bytes(path, buf.getvalue())
        write_json(meta_path, {"format": FORMAT, "version": VERSION,
                               "config": self.cfg.to_dict(), "relations": list(self.nets),
                               "specs": {r: asdict(s) for r, s in self.specs.items()},
                               **self.meta})
        return path, meta_path


def shipped_weights_path() -> Path:
    """The weights of the ``learned`` back-end: ``$CLR3D_RELATION_WEIGHTS``, else the shipped
    ``assets/models/relations.pt`` (found as the ``lseg`` weights are)."""
    from ..features.lseg import shipped_weights_path as find

    return find(WEIGHTS_NAME, WEIGHTS_ENV)


def load_relation_modules(path: str | Path | None = None) -> RelationModules:
    """Read weights written by :meth:`RelationModules.save` (``torch.load(weights_only=True)``).

    path : the ``.pt`` file; None uses :func:`shipped_weights_path`. Raises InputError naming
    the file when the weights or the ``.json`` beside them are missing, unreadable or mismatched.
    """
    import torch

    path = Path(path) if path is not None else shipped_weights_path()
    meta_path = path.with_suffix(".json")
    if not path.is_file():
        raise InputError("relation-net weights not found; train them with 'clr3d train "
                         "relations DATASET' or pass another path", path)
    if not meta_path.is_file():
        raise InputError("the relation nets' config file is missing beside their weights",
                         meta_path)
    try:
        meta = json.loads(meta_path.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise InputError(f"unreadable relation-net config ({exc})", meta_path) from exc
    if not isinstance(meta, dict) or meta.get("format") != FORMAT \
            or meta.get("version") != VERSION:
        raise InputError(f"not a version-{VERSION} relation-net config", meta_path)
    try:
        cfg = RelationNetConfig.from_dict(meta.get("config", {}))
        specs = {r: NetSpec(**s) for r, s in meta.get("specs", {}).items()}
        relations = tuple(meta.get("relations", ()))
        missing = [r for r in relations if r not in specs]
        if missing or not relations:
            raise InputError(f"no framing for relation(s) {missing or 'none listed'}")
        extra = {k: v for k, v in meta.items()
                 if k not in ("format", "version", "config", "relations", "specs")}
        modules = RelationModules(cfg, relations, specs, extra)
    except (InputError, TypeError, ValueError) as exc:
        raise InputError(f"bad relation-net config ({exc})", meta_path) from exc
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001 - any unreadable file is the user's to fix
        raise InputError(f"unreadable relation-net weights ({exc})", path) from exc
    if not isinstance(state, dict):
        raise InputError("relation-net weights must hold a state dict", path)
    for r, net in modules.nets.items():
        own = {k[len(r) + 1:]: v for k, v in state.items() if k.startswith(f"{r}.")}
        try:
            net.load_state_dict(own)
        except (RuntimeError, TypeError) as exc:
            raise InputError(f"weights of {r!r} do not match their config ({exc})", path) from exc
        net.eval()
    return modules


_LOADED: dict[tuple[str, float], RelationModules] = {}
_LOAD_LOCK = threading.Lock()


def cached_relation_modules(path: str | Path | None = None) -> RelationModules:
    """:func:`load_relation_modules`, once per process, path and file modification time."""
    path = Path(path) if path is not None else shipped_weights_path()
    try:
        key = (str(path.resolve()), path.stat().st_mtime)
    except OSError:
        return load_relation_modules(path)  # raises the InputError naming the file
    with _LOAD_LOCK:
        if key not in _LOADED:
            _LOADED[key] = load_relation_modules(path)
        return _LOADED[key]


# --- the back-end ---------------------------------------------------------------------------------

class LearnedRelations:
    """The relation back-end ``"learned"``: the relation nets' logits as signed scores.

    ``score`` is the logit of the relation's net (the relation holds iff > 0); ``measure`` (for
    comparatives and superlatives) is the same logit. Scores are not metres (``metric`` is
    false), so the executor's ambiguity control does not apply. Results are cached per back-end
    object (one program execution), keyed by the instances.

    Parameters
    ----------
    weights : the ``.pt`` file, or loaded :class:`RelationModules`; None: the shipped weights.
    """

    name = "learned"
    metric = False

    def __init__(self, weights: "str | Path | RelationModules | None" = None) -> None:
        self.modules = (weights if isinstance(weights, RelationModules)
                        else cached_relation_modules(weights))
        self._cache: dict[tuple, float] = {}

    @staticmethod
    def _key(relation: str, x: Instance, anchors: Sequence[Instance]) -> tuple:
        return (relation,) + tuple((i.id, tuple(map(float, i.box_min)),
                                    tuple(map(float, i.box_max)), i.points is not None)
                                   for i in (x, *anchors))

    def score(self, relation: str, x: Instance, anchors: tuple[Instance, ...]) -> float:
        key = self._key(relation, x, anchors)
        if key not in self._cache:
            grid, scalars = self.modules.inputs(relation, x, anchors)
            self._cache[key] = float(self.modules.logits(relation, grid[None], scalars[None])[0])
        return self._cache[key]

    def scores(self, relation: str, xs: Sequence[Instance],
               anchors: tuple[Instance, ...]) -> np.ndarray:
        """(n,) float64 logits of several subjects against the same anchors, in one batch."""
        todo = [x for x in xs if self._key(relation, x, anchors) not in self._cache]
        if todo:
            inputs = [self.modules.inputs(relation, x, anchors) for x in todo]
            out = self.modules.logits(relation, np.stack([g for g, _ in inputs]),
                                      np.stack([s for _, s in inputs]))
            for x, v in zip(todo, out):
                self._cache[self._key(relation, x, anchors)] = float(v)
        return np.array([self._cache[self._key(relation, x, anchors)] for x in xs], float)

    def measure(self, relation: str, x: Instance, anchors: tuple[Instance, ...]) -> float:
        if relation not in COMPARATIVES:
            raise InputError(f"relation {relation!r} has no comparative form; those that do: "
                             f"{', '.join(COMPARATIVES)}")
        return self.score(relation, x, anchors)

