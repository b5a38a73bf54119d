"""The offscreen renderer: Open3D ray casting over a scene's labelled mesh (no display, no GPU).

:class:`MeshRenderer` builds an Open3D ``RaycastingScene`` of a
:class:`~clr3d_core.prepare.structures.LabelledMesh` once and renders a
:class:`~clr3d_core.render.camera.Camera` with one ``cast_rays`` call over all pixels. Every
pixel's ray has camera-frame z component 1 (:meth:`Camera.rays`), so the hit distance is the
depth along the camera z axis. A hit on triangle (a, b, c) with Open3D's ``primitive_uvs``
(u, v) lies at ``(1 - u - v) a + u b + v c``; per-vertex values (colours, heat) are interpolated
with these weights, and the hit's *nearest vertex* is the corner of largest weight (labels are
read there).

Modes (:data:`MODES`):

* ``colour``: vertex colours, shaded by a headlight (``ambient + diffuse * |n . d|`` on the face
  normal, lit from the camera).
* ``concept`` / ``instance`` / ``room``: a fixed colour per label
  (:mod:`clr3d_core.render.palette`; unlabelled is grey) with a little headlight shading so that
  shapes read; the legend lists the labels seen in the picture.
* ``highlight``: the instances in ``highlight`` tinted with their instance colour and outlined
  (a band where the image's instance mask changes), everything else dimmed and desaturated.
* ``heatmap``: ``heat`` (V,) in [0, 1] as a red-yellow overlay on the colour picture.
* ``depth``: depth on a ramp from the nearest to the farthest visible surface.

``hidden`` holds ``(layer, id)`` pairs (layer "concept", "instance" or "room"; a concept id is
its index in ``mesh.concept_names`` or its name): those surfaces are taken out of the scene, so
what lies behind them shows. A face is hidden when at least two of its three corners are.
"""

from __future__ import annotations

import logging
from collections import OrderedDict
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..options import option
from ..prepare.structures import LabelledMesh
from . import palette
from .camera import Camera, rotate
from .shading import dimmed, headlight, heat_overlay, label_edges

log = logging.getLogger(__name__)

MODES = ("colour", "concept", "instance", "room", "highlight", "heatmap", "depth")
"""The render modes (see the module docstring)."""

LAYERS = ("concept", "instance", "room")
"""The label layers of a mesh that ``hidden`` and the label modes name."""

_MISS = np.uint32(0xFFFFFFFF)
_SCENE_CACHE = 4  # ray-casting scenes kept per renderer (one per set of hidden labels)

Legend = tuple[tuple[str, tuple[int, int, int]], ...]


@dataclass(frozen=True)
class RenderConfig:
    """How the renderer shades and marks a picture."""

    background: tuple[int, int, int] = option(palette.BACKGROUND_RGB,
                                              "RGB where a ray hits nothing")
    ambient: float = option(0.35, "light every surface receives in colour mode")
    diffuse: float = option(0.65, "weight of the headlight term |n . d| in colour mode")
    label_shading: float = option(
        0.3, "how much the headlight darkens flat label colours (0: perfectly flat)")
    dim_brightness: float = option(0.5, "brightness of what is not highlighted (highlight mode)")
    dim_saturation: float = option(0.2, "saturation of what is not highlighted (0: grey)")
    highlight_tint: float = option(
        0.55, "how far a highlighted instance's pixels move towards its instance colour")
    outline_radius: int = option(
        2, "half width (pixels) of the outline drawn where a highlighted instance's mask changes")
    heat_alpha: float = option(0.75, "opacity of the heat overlay where heat is 1")

    def __post_init__(self) -> None:
        for name in ("ambient", "diffuse", "label_shading", "dim_brightness", "dim_saturation",
                     "highlight_tint", "heat_alpha"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise InputError(f"render option {name} must lie in [0, 1], got {value}")
        if int(self.outline_radius) < 1:
            raise InputError(f"outline_radius must be at least 1, got {self.outline_radius}")
        if len(self.background) != 3 or not all(0 <= int(c) <= 255 for c in self.background):
            raise InputError(f"background must be an RGB triple in 0..255, got {self.background}")


@dataclass(frozen=True, eq=False)
class Rendering:
    """One rendered picture.

    image : (H, W, 3) uint8 RGB.
    depth : (H, W) float32 metres along the camera z axis, 0 where nothing was hit.
    vertex : (H, W) int64 the hit's nearest mesh vertex, -1 where nothing was hit (look labels
        up with ``mesh.instance[vertex]`` where ``vertex >= 0``).
    legend : (name, (r, g, b)) of what the colours mean, in a fixed order.
    mode : the mode it was rendered in.
    """

    image: np.ndarray
    depth: np.ndarray
    vertex: np.ndarray
    legend: Legend
    mode: str = "colour"

    @property
    def hit(self) -> np.ndarray:
        """(H, W) bool: pixels whose ray hit the mesh."""
        return self.vertex >= 0


@dataclass(frozen=True, eq=False)
class _Hits:
    """Ray-cast results of n rays: t (n,) float32 (inf: miss), face (n,) int64 (-1), uv (n, 2),
    normal (n, 3) unit face normals."""

    t: np.ndarray
    face: np.ndarray
    uv: np.ndarray
    normal: np.ndarray


class MeshRenderer:
    """Renders a :class:`LabelledMesh` from any :class:`Camera` (see the module docstring).

    Parameters
    ----------
    mesh : the labelled scene mesh, world frame.
    config : shading options.
    instance_names, room_names : names for legends (instance id -> "chair 3"); by default an
        instance is named by the most common concept of its vertices and its id, a room
        "room <id>".

    A renderer caches its ray-casting scenes (one per set of hidden labels, a few kept) and the
    ray directions of the last camera size: call it from one thread at a time.
    """

    def __init__(self, mesh: LabelledMesh, config: RenderConfig = RenderConfig(),
                 instance_names: dict[int, str] | None = None,
                 room_names: dict[int, str] | None = None) -> None:
        if not isinstance(mesh, LabelledMesh):
            raise InputError(f"MeshRenderer needs a LabelledMesh, got {type(mesh).__name__}")
        if not isinstance(config, RenderConfig):
            raise InputError(f"config must be a RenderConfig, got {type(config).__name__}")
        self.mesh = mesh
        self.config = config
        self._faces = np.asarray(mesh.faces, dtype=np.int64)
        self._vertices = np.ascontiguousarray(mesh.vertices, dtype=np.float32)
        self._colors = np.asarray(mesh.colors, dtype=np.float32)
        self._face_colors = self._colors[self._faces]  # (F, 3 corners, 3 rgb)
        self._labels = {"concept": np.asarray(mesh.concept, np.int64),
                        "instance": np.asarray(mesh.instance, np.int64),
                        "room": np.asarray(mesh.room, np.int64)}
        self._instance_names = dict(instance_names or {})
        self._room_names = dict(room_names or {})
        self._label_rgb: dict[str, np.ndarray] = {}
        self._scenes: OrderedDict[bytes, tuple[object, np.ndarray]] = OrderedDict()
        self._directions: tuple[object, np.ndarray, np.ndarray] | None = None
        self._scene_for(np.ones(len(self._faces), bool))  # build the full scene once, now

    @classmethod
    def from_prepared(cls, prepared, config: RenderConfig = RenderConfig()) -> "MeshRenderer":
        """The renderer of a :class:`~clr3d_core.prepare.structures.PreparedScene`'s mesh, with
        its instances' labels and rooms' types as legend names."""
        inst = {i.id: f"{i.label} {i.id}" for i in prepared.instances}
        rooms = {r.id: (f"room {r.id}" if r.type in ("", "room") else f"{r.type} {r.id}")
                 for r in prepared.rooms}
        return cls(prepared.mesh, config, instance_names=inst, room_names=rooms)

    # ---------------------------------------------------------------- names and colours

    def label_name(self, layer: str, label: int) -> str:
        """The legend name of ``label`` in ``layer`` ("concept", "instance" or "room")."""
        label = int(label)
        if layer == "concept":
            names = self.mesh.concept_names
            return names[label] if 0 <= label < len(names) else f"concept {label}"
        if layer == "instance":
            if label not in self._instance_names:
                self._instance_names[label] = self._default_instance_name(label)
            return self._instance_names[label]
        if layer == "room":
            return self._room_names.get(label, f"room {label}")
        raise InputError(f"unknown layer {layer!r}; choose from {', '.join(LAYERS)}")

    def label_color(self, layer: str, label: int) -> tuple[int, int, int]:
        """The colour ``label`` of ``layer`` is drawn in (fixed per id; concepts named wall,
        floor, ceiling, door or window get muted structure tones)."""
        if layer == "concept":
            names = self.mesh.concept_names
            label = int(label)
            return palette.concept_color(label, names[label] if 0 <= label < len(names) else "")
        if layer in ("instance", "room"):
            return palette.label_color(label)
        raise InputError(f"unknown layer {layer!r}; choose from {', '.join(LAYERS)}")

    def _default_instance_name(self, label: int) -> str:
        concepts = self._labels["concept"][self._labels["instance"] == label]
        concepts = concepts[concepts >= 0]
        if len(concepts) == 0:
            return f"instance {label}"
        best = int(np.bincount(concepts).argmax())
        return f"{self.label_name('concept', best)} {label}"

    def _vertex_rgb(self, layer: str) -> np.ndarray:
        """(V, 3) float32 label colour of every vertex in ``layer``."""
        if layer not in self._label_rgb:
            labels = self._labels[layer]
            uniq, inv = np.unique(labels, return_inverse=True)
            table = np.array([self.label_color(layer, k) if k >= 0 else palette.UNLABELLED_RGB
                              for k in uniq], np.float32).reshape(-1, 3)
            self._label_rgb[layer] = table[inv.reshape(-1)]
        return self._label_rgb[layer]

    # ---------------------------------------------------------------- ray casting

    def hidden_vertices(self, hidden: Iterable[tuple[str, object]]) -> np.ndarray:
        """(V,) bool: vertices carrying a hidden ``(layer, id)`` label (see the module
        docstring); InputError for an unknown layer or a concept name the mesh does not have."""
        mask = np.zeros(self.mesh.n_vertices, bool)
        ids: dict[str, set[int]] = {layer: set() for layer in LAYERS}
        for item in hidden:
            try:
                layer, label = item
            except (TypeError, ValueError):
                raise InputError(f"hidden entries must be (layer, id) pairs, got {item!r}") \
                    from None
            if layer not in ids:
                raise InputError(f"hidden layer {layer!r} is not one of {', '.join(LAYERS)}")
            if layer == "concept" and isinstance(label, str):
                if label not in self.mesh.concept_names:
                    raise InputError(f"hidden concept {label!r} is not in the mesh's concepts "
                                     f"({', '.join(self.mesh.concept_names)})")
                label = self.mesh.concept_names.index(label)
            ids[layer].add(int(label))
        for layer, labels in ids.items():
            if labels:
                mask |= np.isin(self._labels[layer], sorted(labels))
        return mask

    def _visible_faces(self, hidden) -> np.ndarray:
        hidden = tuple(hidden)
        if not hidden:
            return np.ones(len(self._faces), bool)
        off = self.hidden_vertices(hidden)
        return off[self._faces].sum(axis=1) < 2

    def _scene_for(self, visible: np.ndarray) -> tuple[object, np.ndarray]:
        """The ray-casting scene of the ``visible`` faces and their indices in the full mesh."""
        key = np.packbits(visible).tobytes()
        if key in self._scenes:
            self._scenes.move_to_end(key)
            return self._scenes[key]
        import open3d as o3d

        index = np.flatnonzero(visible).astype(np.int64)
        scene = None
        if len(index):
            scene = o3d.t.geometry.RaycastingScene()
            scene.add_triangles(o3d.core.Tensor(self._vertices),
                                o3d.core.Tensor(np.ascontiguousarray(self._faces[index],
                                                                     dtype=np.uint32)))
            # Open3D builds its BVH on the first query: do it now, not in the first render
            scene.cast_rays(o3d.core.Tensor(np.array([[0, 0, 0, 0, 0, 1]], np.float32)))
        self._scenes[key] = (scene, index)
        while len(self._scenes) > _SCENE_CACHE:
            self._scenes.popitem(last=False)
        log.debug("ray-casting scene of %d of %d faces", len(index), len(self._faces))
        return scene, index

    def _cast(self, rays: np.ndarray, hidden=()) -> _Hits:
        rays = np.ascontiguousarray(rays, dtype=np.float32).reshape(-1, 6)
        scene, index = self._scene_for(self._visible_faces(hidden))
        n = len(rays)
        if scene is None or n == 0:
            return _Hits(np.full(n, np.inf, np.float32), np.full(n, -1, np.int64),
                         np.zeros((n, 2), np.float32), np.zeros((n, 3), np.float32))
        import open3d as o3d

        out = scene.cast_rays(o3d.core.Tensor(rays))
        prim = out["primitive_ids"].numpy()
        ok = prim != _MISS
        face = np.full(n, -1, np.int64)
        face[ok] = index[prim[ok].astype(np.int64)]
        return _Hits(np.where(ok, out["t_hit"].numpy(), np.inf).astype(np.float32), face,
                     out["primitive_uvs"].numpy(), out["primitive_normals"].numpy())

    @staticmethod
    def _weights(hits: _Hits) -> np.ndarray:
        """(n, 3) float32 barycentric weights of each hit's triangle corners."""
        u, v = hits.uv[:, 0], hits.uv[:, 1]
        return np.stack([1.0 - u - v, u, v], axis=1).astype(np.float32)

    def _nearest_vertex(self, hits: _Hits, weights: np.ndarray | None = None) -> np.ndarray:
        ok = hits.face >= 0
        w = self._weights(hits) if weights is None else weights
        corner = np.argmax(w[ok], axis=1)
        vertex = np.full(len(ok), -1, np.int64)
        vertex[ok] = self._faces[hits.face[ok], corner]
        return vertex

    def _interpolate(self, values: np.ndarray, hits: _Hits,
                     weights: np.ndarray | None = None) -> np.ndarray:
        """Per-vertex ``values`` (V,) or (V, C) float at each hit: (n,) or (n, C) float32, 0
        where nothing was hit."""
        ok = hits.face >= 0
        w = self._weights(hits) if weights is None else weights
        values = np.asarray(values, np.float32)
        out = np.zeros((len(ok),) + values.shape[1:], np.float32)
        if values is self._colors:  # the per-face corner colours are kept, one gather less
            corners = self._face_colors[hits.face[ok]]
        else:
            corners = values[self._faces[hits.face[ok]]]  # (k, 3) or (k, 3, C)
        spec = "nk,nk->n" if values.ndim == 1 else "nk,nkc->nc"
        out[ok] = np.einsum(spec, w[ok], corners)
        return out

    def cast(self, origins: np.ndarray, directions: np.ndarray,
             hidden: Iterable[tuple[str, object]] = ()) -> tuple[np.ndarray, np.ndarray]:
        """The first surface along arbitrary rays.

        origins, directions : (n, 3) world frame (directions need not be unit length).
        Returns (n,) float32 hit distance in units of each direction's length (inf: no hit)
        and (n,) int64 the hit's nearest vertex (-1: no hit).
        """
        o = np.asarray(origins, np.float64).reshape(-1, 3)
        d = np.asarray(directions, np.float64).reshape(-1, 3)
        if o.shape != d.shape:
            raise InputError(f"origins {o.shape} and directions {d.shape} differ in shape")
        hits = self._cast(np.concatenate([o, d], 1), hidden)
        return hits.t, self._nearest_vertex(hits)

    # ---------------------------------------------------------------- rendering

    def render(self, camera: Camera, mode: str = "colour", highlight: Iterable[int] = (),
               heat: np.ndarray | None = None,
               hidden: Iterable[tuple[str, object]] = ()) -> Rendering:
        """Render ``camera``'s view in ``mode`` (see the module docstring).

        highlight : instance ids lit in ``highlight`` mode.
        heat : (V,) float per-vertex value in [0, 1], required in ``heatmap`` mode.
        hidden : ``(layer, id)`` pairs whose surfaces are left out.
        """
        if not isinstance(camera, Camera):
            raise InputError(f"render needs a Camera, got {type(camera).__name__}")
        if mode not in MODES:
            raise InputError(f"unknown render mode {mode!r}; choose from {', '.join(MODES)}")
        highlight = tuple(int(i) for i in highlight)
        if mode == "heatmap":
            heat = self._check_heat(heat)
        h, w = camera.height, camera.width
        rays, unit = self._rays(camera)
        hits = self._cast(rays, hidden)
        ok = hits.face >= 0
        weights = self._weights(hits)
        vertex = self._nearest_vertex(hits, weights)
        depth = np.where(ok, hits.t, 0.0).astype(np.float32)
        shade = headlight(hits.normal[None], unit[None], 0.0, 1.0)[0]
        cfg = self.config
        legend: Legend = ()
        drawn = ok  # pixels that keep their colour; the rest show the background
        if mode in ("colour", "highlight", "heatmap"):
            rgb = self._interpolate(self._colors, hits, weights) * \
                (cfg.ambient + cfg.diffuse * shade)[:, None]
            if mode == "highlight":
                rgb, legend, outline = self._highlight(rgb, vertex, highlight, (h, w))
                drawn = ok | outline  # an outline may run onto the background
            elif mode == "heatmap":
                rgb = heat_overlay(rgb[None], self._interpolate(heat, hits, weights)[None],
                                   cfg.heat_alpha)[0]
                legend = (("low", tuple(int(c) for c in palette.heat_colors(0.0))),
                          ("high", tuple(int(c) for c in palette.heat_colors(1.0))))
        elif mode == "depth":
            rgb, legend = self._depth_picture(depth.reshape(-1), ok)
        else:
            rgb = np.zeros((len(vertex), 3), np.float32)
            rgb[ok] = self._vertex_rgb(mode)[vertex[ok]] * \
                (1.0 - cfg.label_shading * (1.0 - shade[ok]))[:, None]
            legend = self._legend(mode, self._labels[mode][vertex[ok]])
        rgb[~drawn] = cfg.background
        image = np.clip(np.rint(rgb), 0, 255).astype(np.uint8).reshape(h, w, 3)
        return Rendering(image=image, depth=depth.reshape(h, w), vertex=vertex.reshape(h, w),
                         legend=legend, mode=mode)

    def _rays(self, camera: Camera) -> tuple[np.ndarray, np.ndarray]:
        """(H*W, 6) float32 rays of ``camera`` (as :meth:`Camera.rays`) and (H*W, 3) float32
        unit ray directions; the camera-frame directions are cached per intrinsics."""
        key = camera.intrinsics
        if self._directions is None or self._directions[0] != key:
            d = Camera(camera.K, np.eye(4), camera.width, camera.height).rays()[..., 3:]
            d = d.reshape(-1, 3).astype(np.float32)
            self._directions = (key, d, d / np.linalg.norm(d, axis=1, keepdims=True))
        _, d, unit = self._directions
        R = camera.c2w[:3, :3].astype(np.float32)
        rays = np.empty((len(d), 6), np.float32)
        rays[:, :3] = camera.c2w[:3, 3]
        rays[:, 3:] = rotate(d, R)
        return rays, rotate(unit, R)

    def _check_heat(self, heat) -> np.ndarray:
        if heat is None:
            raise InputError("heatmap mode needs heat: one value in [0, 1] per mesh vertex")
        heat = np.asarray(heat, dtype=np.float32)
        if heat.shape != (self.mesh.n_vertices,):
            raise InputError(f"heat must hold one value per mesh vertex "
                             f"({self.mesh.n_vertices},), got {heat.shape}")
        if not np.all(np.isfinite(heat)) or heat.min(initial=0) < -1e-6 or \
                heat.max(initial=0) > 1 + 1e-6:
            raise InputError("heat values must be finite and lie in [0, 1]")
        return np.clip(heat, 0.0, 1.0)

    def _legend(self, layer: str, labels: np.ndarray) -> Legend:
        seen = np.unique(labels)
        return tuple((self.label_name(layer, k), self.label_color(layer, k))
                     for k in seen if k >= 0)

    def _highlight(self, rgb: np.ndarray, vertex: np.ndarray, highlight: tuple[int, ...],
                   shape: tuple[int, int]) -> tuple[np.ndarray, Legend, np.ndarray]:
        """Dimmed picture with the ``highlight`` instances tinted and outlined, its legend and
        the (n,) bool outline pixels."""
        cfg = self.config
        inst = np.full(len(vertex), -1, np.int64)
        ok = vertex >= 0
        inst[ok] = self._labels["instance"][vertex[ok]]
        lit = np.isin(inst, highlight) & (inst >= 0) if highlight else np.zeros(len(inst), bool)
        out = dimmed(rgb, cfg.dim_brightness, cfg.dim_saturation)
        band = np.zeros(len(vertex), bool)
        if lit.any():
            tint = self._vertex_rgb("instance")[vertex[lit]]
            out[lit] = rgb[lit] * (1.0 - cfg.highlight_tint) + tint * cfg.highlight_tint
            marked = np.where(lit, inst, -1).reshape(shape)
            band, owner = label_edges(marked, cfg.outline_radius)
            band, owner = band.reshape(-1), owner.reshape(-1)
            owners, which = np.unique(owner[band], return_inverse=True)
            edge_rgb = np.array([self.label_color("instance", k) for k in owners], np.float32)
            out[band] = edge_rgb.reshape(-1, 3)[which.reshape(-1)]
        return out, self._legend("instance", inst[lit]), band

    def _depth_picture(self, depth: np.ndarray, ok: np.ndarray) -> tuple[np.ndarray, Legend]:
        rgb = np.zeros((len(depth), 3), np.float32)
        if not ok.any():
            return rgb, ()
        near, far = np.percentile(depth[ok], (1.0, 99.0))
        span = max(float(far - near), 1e-6)
        rgb[ok] = palette.depth_ramp((depth[ok] - near) / span)
        ticks = np.unique(np.round(np.linspace(near, far, 5), 1))
        legend = tuple((f"{d:.1f} m", tuple(int(c) for c in palette.depth_ramp((d - near) / span)))
                       for d in ticks)
        return rgb, legend
