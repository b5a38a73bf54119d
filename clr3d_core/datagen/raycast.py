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
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..scene.structures import Intrinsics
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
