"""A CPU ray caster for generated houses (Open3D ``RaycastingScene``).

One :class:`RaycastRenderer` holds one ``RaycastingScene`` per house; a frame is rendered with a
single ``cast_rays`` call over all its pixels. Cameras follow the project's convention
(:mod:`clr3d_core.scene.structures`): OpenCV camera-to-world ``c2w`` (x right, y down, z forward),
pixel (0, 0) is the centre of the top-left pixel. The ray through pixel (u, v) has the camera-frame
direction ``((u - cx) / fx, (v - cy) / fy, 1)``; because its z component is 1, Open3D's hit
distance (measured in units of the direction's length) *is* the depth along the camera z axis.

Outputs per frame:

* colour (H, W, 3) uint8: the vertex colours interpolated with the hit's barycentric coordinates
  (Open3D's ``primitive_uvs`` (u, v): hit = (1 - u - v) a + u b + v c for triangle (a, b, c)),
  times ``ambient + diffuse * max(0, n . l)`` for a fixed light direction ``l`` (the normal is
  turned towards the camera, so faces are lit from either side), times a soft distance falloff
  ``1 / (1 + (d / falloff_m)^2)``; the background colour where no triangle is hit.
* depth (H, W) float32 metres along the camera z axis, 0 where no triangle is hit.
* ids (H, W) int32 instance id of the hit face (``House.face_ids``), 0 where nothing is hit.

**Surface detail** (opt-in, ``ShadingConfig.surface_detail > 0``; off by default, and then the
colour is exactly as above). Real captures see fine texture everywhere: plaster, wood grain,
fabric, scratches; the generator's own colours only vary per mesh cell (centimetres to
decimetres), so its renders have large uniform patches where feature detectors such as SIFT
find nothing to match. With surface detail the albedo of every pixel is multiplied by
``1 + surface_detail * n(p)``, where ``n`` is a deterministic solid noise of the world-space hit
point ``p`` (fractal value noise, wavelengths 16 cm down to 1 cm; see :func:`surface_detail`),
seeded by ``surface_detail_seed`` and the hit's instance id. It is a function of the surface
point alone, so every view sees the same pattern on the same surface; octaves finer than two
pixels of the view are faded out (like a mip-mapped texture), so the pattern does not alias
differently from view to view. Depth and ids are unchanged.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..scene.structures import Intrinsics
from .appearance import _hash01
from .structures import PartMesh

log = logging.getLogger(__name__)

_INVALID_ID = np.uint32(0xFFFFFFFF)


@dataclass(frozen=True)
class ShadingConfig:
    """How the ray caster shades a hit."""

    light_direction: tuple[float, float, float] = field(
        default=(0.35, 0.55, 1.0),
        metadata={"help": "direction towards the light in the world frame (z up); normalised"})
    ambient: float = field(default=0.5, metadata={"help": "light every surface receives"})
    diffuse: float = field(default=0.5, metadata={"help": "weight of the Lambert term n.l"})
    falloff_m: float = field(
        default=7.0, metadata={"help": "distance (m) at which brightness has dropped to one half"})
    background: tuple[int, int, int] = field(
        default=(0, 0, 0), metadata={"help": "RGB where a ray hits nothing"})
    surface_detail: float = field(
        default=0.0, metadata={"help": "contrast of the fine solid-noise surface detail (plaster, "
                                       "grain) that real captures have and flat renders lack: "
                                       "albedo x (1 + surface_detail * noise), noise in [-1, 1]; "
                                       "0 = off (the default; renders stay as before), 0.3 is "
                                       "typical"})
    surface_detail_seed: int = field(
        default=0, metadata={"help": "seed of the surface-detail noise (the scene seed)"})

    def __post_init__(self) -> None:
        if not 0.0 <= self.surface_detail <= 1.0:
            raise InputError(f"surface_detail must be in [0, 1], got {self.surface_detail}")


DETAIL_WAVELENGTHS_M = (0.16, 0.08, 0.04, 0.02, 0.01)
"""Octaves of the surface-detail noise (lattice spacing, metres), coarsest first."""
DETAIL_MIN_PIXELS = 2.0
"""An octave whose wavelength covers fewer pixels than this is faded out entirely; one covering
twice as many is fully shown (in between, linearly)."""
GRAIN_STRETCH = 4.0
"""Grain-patterned instances: the noise is stretched this much along their grain axis."""
DETAIL_STD = 0.5
"""Standard deviation of the surface-detail noise before ``ShadingConfig.surface_detail``
scales it."""


def value_noise(points: np.ndarray, seed: int) -> np.ndarray:
    """Smooth value noise on the unit lattice.

    points : (n, 3) float64 lattice coordinates. Random values in [0, 1) at the integer lattice
    points (a hash of the cell and ``seed``) are blended with quintic-smoothstep weights, so the
    noise is C2-continuous. Returns (n,) float64 in [-1, 1].
    """
    base = np.floor(points)
    f = points - base
    w = f * f * f * (f * (f * 6.0 - 15.0) + 10.0)
    weights = (np.ascontiguousarray((1.0 - w).T), np.ascontiguousarray(w.T))  # [side][axis]
    cell = base.astype(np.int64)
    out = np.zeros(len(points))
    for corner in range(8):
        side = (corner & 1, (corner >> 1) & 1, (corner >> 2) & 1)
        weight = weights[side[0]][0] * weights[side[1]][1] * weights[side[2]][2]
        out += weight * _hash01(cell + np.array(side), seed)
    return 2.0 * out - 1.0


def surface_detail(points: np.ndarray, footprint: np.ndarray, instance_ids: np.ndarray,
                   seed: int) -> np.ndarray:
    """Fine surface detail at world points: fractal value noise, per-instance pattern.

    Parameters
    ----------
    points : (n, 3) float64 hit points, world frame (metres).
    footprint : (n,) float64 size of one pixel on the surface at each point (metres); octaves
        finer than ``DETAIL_MIN_PIXELS`` pixels are faded out (anti-aliasing).
    instance_ids : (n,) int instance id of each hit; each instance gets its own noise offset and
        either an isotropic pattern (plaster, stone, fabric) or a grain stretched along one
        world axis (wood, brushed metal), chosen by a hash of ``seed`` and the id.
    seed : the scene's seed (the same seed and points give the same detail).

    Returns
    -------
    (n,) float64 in [-1, 1]: the relative albedo change (scaled by
    ``ShadingConfig.surface_detail``).
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    ids = np.asarray(instance_ids, dtype=np.int64).reshape(-1)
    uniq, inverse = np.unique(ids, return_inverse=True)
    keys = np.stack([uniq, np.full_like(uniq, 7), np.zeros_like(uniq)], axis=1)
    kind = _hash01(keys, seed)  # < 2/3: isotropic; else grain along axis int((kind - 2/3) * 9)
    offsets = np.stack([_hash01(keys + [0, j + 1, 0], seed) for j in range(3)], axis=1) * 1000.0
    stretch = np.ones((len(uniq), 3))
    grain = kind >= 2.0 / 3.0
    axis = np.minimum(((kind[grain] - 2.0 / 3.0) * 9.0).astype(np.int64), 2)
    stretch[np.flatnonzero(grain), axis] = 1.0 / GRAIN_STRETCH
    p = points * stretch[inverse] + offsets[inverse]
    px = np.maximum(np.asarray(footprint, dtype=np.float64).reshape(-1), 1e-9)
    total = np.zeros(len(points))
    for octave, wavelength in enumerate(DETAIL_WAVELENGTHS_M):
        fade = np.clip(wavelength / (px * DETAIL_MIN_PIXELS) - 1.0, 0.0, 1.0)
        shown = fade > 0
        if not shown.any():
            continue
        # each octave's lattice is turned by its own rotation, so that no lattice axis lines
        # up with the walls (value noise shows its lattice as faint blocks otherwise)
        turn = _octave_rotation(seed, octave)
        total[shown] += fade[shown] * value_noise(p[shown] @ turn.T / wavelength,
                                                  seed + 101 * octave)
    # one octave has a standard deviation of about 0.4: the scaled sum has about 0.5 and is
    # clipped at +-1 in a few per cent of the points
    return np.clip(total * (DETAIL_STD / (0.4 * np.sqrt(len(DETAIL_WAVELENGTHS_M)))), -1.0, 1.0)


def _octave_rotation(seed: int, octave: int) -> np.ndarray:
    """(3, 3) a proper rotation drawn from ``seed`` and ``octave`` (QR of a Gaussian matrix)."""
    q, r = np.linalg.qr(np.random.default_rng([seed, octave]).normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


@dataclass(frozen=True)
class RenderedView:
    """One rendered frame (see the module docstring for the meaning of each array).

    color : (H, W, 3) uint8 RGB.
    depth : (H, W) float32 metres along the camera z axis, 0 where nothing was hit.
    ids : (H, W) int32 instance ids, 0 where nothing (or an id-less face) was hit.
    """

    color: np.ndarray
    depth: np.ndarray
    ids: np.ndarray


def _camera_directions(intrinsics: Intrinsics) -> np.ndarray:
    """(H, W, 3) float64 camera-frame ray directions with z = 1 (see the module docstring)."""
    w, h = intrinsics.width, intrinsics.height
    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    return np.stack([(u - intrinsics.cx) / intrinsics.fx, (v - intrinsics.cy) / intrinsics.fy,
                     np.ones_like(u)], axis=-1)


def camera_rays(c2w: np.ndarray, intrinsics: Intrinsics,
                directions: np.ndarray | None = None) -> np.ndarray:
    """Rays through every pixel centre of a pinhole camera (distortion is ignored).

    Parameters
    ----------
    c2w : (4, 4) float64 OpenCV camera-to-world, world frame.
    intrinsics : the camera's pinhole intrinsics.
    directions : the camera-frame directions of ``intrinsics`` if already computed.

    Returns
    -------
    (H, W, 6) float32 rays ``[ox, oy, oz, dx, dy, dz]`` in the world frame; each direction has
    camera-frame z component 1 (not unit length).
    """
    c2w = np.asarray(c2w, dtype=np.float64)
    if c2w.shape != (4, 4) or not np.all(np.isfinite(c2w)):
        raise InputError(f"camera pose must be a finite 4x4 matrix, got shape {c2w.shape}")
    d_cam = _camera_directions(intrinsics) if directions is None else directions
    rays = np.empty(d_cam.shape[:2] + (6,), dtype=np.float32)
    rays[..., :3] = c2w[:3, 3]
    rays[..., 3:] = d_cam @ c2w[:3, :3].T
    return rays


class RaycastRenderer:
    """Renders colour, depth and instance ids of one triangle mesh.

    Parameters
    ----------
    mesh : the scene mesh in the world frame (vertices (n, 3), faces (m, 3), colours (n, 3)).
    face_ids : (m,) int instance id of each face (0 = none).
    shading : how hits are shaded.
    """

    def __init__(self, mesh: PartMesh, face_ids: np.ndarray,
                 shading: ShadingConfig = ShadingConfig()) -> None:
        import open3d as o3d

        faces = np.asarray(mesh.faces)
        if faces.ndim != 2 or faces.shape[1] != 3 or len(faces) == 0:
            raise InputError(f"the mesh must have (m, 3) faces and at least one, got {faces.shape}")
        face_ids = np.asarray(face_ids)
        if face_ids.shape != (len(faces),):
            raise InputError(f"face_ids must have one id per face ({len(faces)}), "
                             f"got shape {face_ids.shape}")
        self.shading = shading
        self._faces = faces.astype(np.int64)
        colors = np.clip(np.asarray(mesh.colors, dtype=np.float32), 0.0, 1.0)
        self._face_colors = colors[self._faces] * np.float32(255.0)  # (m, 3 corners, 3 rgb)
        self._face_ids = face_ids.astype(np.int32)
        light = np.asarray(shading.light_direction, dtype=np.float64)
        self._light = (light / np.linalg.norm(light)).astype(np.float32)
        self._scene = o3d.t.geometry.RaycastingScene()
        self._scene.add_triangles(
            o3d.core.Tensor(np.ascontiguousarray(mesh.vertices, dtype=np.float32)),
            o3d.core.Tensor(np.ascontiguousarray(faces, dtype=np.uint32)))
        self._o3d = o3d
        self._camera: tuple[Intrinsics, np.ndarray, np.ndarray] | None = None
        log.debug("ray-casting scene with %d triangles", len(faces))

    @property
    def n_triangles(self) -> int:
        return len(self._faces)

    def _directions(self, intrinsics: Intrinsics) -> tuple[np.ndarray, np.ndarray]:
        """Camera-frame directions (H, W, 3) and their lengths (H, W), cached per camera."""
        if self._camera is None or self._camera[0] != intrinsics:
            d = _camera_directions(intrinsics)
            self._camera = (intrinsics, d, np.linalg.norm(d, axis=-1).astype(np.float32))
        return self._camera[1], self._camera[2]

    def _cast(self, c2w: np.ndarray, intrinsics: Intrinsics) -> tuple[np.ndarray, dict]:
        rays = camera_rays(c2w, intrinsics, self._directions(intrinsics)[0])
        out = self._scene.cast_rays(self._o3d.core.Tensor(rays))
        return rays, {k: v.numpy() for k, v in out.items()}

    def depth(self, c2w: np.ndarray, intrinsics: Intrinsics) -> np.ndarray:
        """(H, W) float32 depth in metres along the camera z axis, 0 where nothing is hit."""
        t = self._cast(c2w, intrinsics)[1]["t_hit"]
        return np.where(np.isfinite(t), t, 0.0).astype(np.float32)

    def _detail_factor(self, rays: np.ndarray, t: np.ndarray, normal: np.ndarray, ok: np.ndarray,
                       prim: np.ndarray, intrinsics: Intrinsics) -> np.ndarray:
        """(H, W) float32 albedo factor ``1 + surface_detail * n`` of the hits (1 elsewhere)."""
        r = rays[ok].astype(np.float64)
        d = r[:, 3:]
        length = np.linalg.norm(d, axis=1)
        points = r[:, :3] + t[ok][:, None] * d
        cos = np.abs(np.einsum("nc,nc->n", normal[ok], d)) / length
        # one pixel spans 1/f radians at the centre; a grazing surface stretches it by 1/cos
        footprint = t[ok] * length / (min(intrinsics.fx, intrinsics.fy) * np.maximum(cos, 0.2))
        n = surface_detail(points, footprint, self._face_ids[prim[ok]],
                           self.shading.surface_detail_seed)
        factor = np.ones(ok.shape, dtype=np.float32)
        factor[ok] = 1.0 + self.shading.surface_detail * n
        return factor

    def render(self, c2w: np.ndarray, intrinsics: Intrinsics) -> RenderedView:
        """Render one frame; see the module docstring for the outputs and the shading."""
        rays, hit = self._cast(c2w, intrinsics)
        t = hit["t_hit"]
        prim = hit["primitive_ids"]
        ok = prim != _INVALID_ID
        p = np.where(ok, prim, 0).astype(np.int64)
        uv = hit["primitive_uvs"]
        corner = self._face_colors[p]  # (H, W, 3, 3)
        u, v = uv[..., 0:1], uv[..., 1:2]
        albedo = corner[..., 0, :] * (1.0 - u - v) + corner[..., 1, :] * u + corner[..., 2, :] * v
        normal = hit["primitive_normals"]
        direction = rays[..., 3:]
        if self.shading.surface_detail > 0:
            albedo = albedo * self._detail_factor(rays, t, normal, ok, p, intrinsics)[..., None]
        # turn each normal towards the camera: faces are lit from whichever side is seen
        sign = np.where(np.einsum("hwc,hwc->hw", normal, direction) > 0, -1.0, 1.0)
        lambert = np.clip((normal @ self._light) * sign, 0.0, None)
        s = self.shading
        distance = np.where(ok, t, 0.0) * self._directions(intrinsics)[1]
        light = (s.ambient + s.diffuse * lambert) / (1.0 + (distance / s.falloff_m) ** 2)
        color = np.clip(albedo * light[..., None] + 0.5, 0, 255).astype(np.uint8)
        color[~ok] = np.asarray(s.background, dtype=np.uint8)
        depth = np.where(ok, t, 0.0).astype(np.float32)
        ids = np.where(ok, self._face_ids[p], 0).astype(np.int32)
        return RenderedView(color=color, depth=depth, ids=ids)
