"""The renderer's pinhole camera: intrinsics ``K`` and an OpenCV camera-to-world pose.

Conventions are those of :mod:`clr3d_core.scene.structures`: world frame metres, z up; ``c2w``
maps camera coordinates (x right, y down, z forward) to the world; pixel (0, 0) is the centre of
the top-left pixel, so the image centre is ``((width - 1) / 2, (height - 1) / 2)``. Lens
distortion is not modelled (a frame's distortion coefficients are ignored).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..scene.structures import Frame, Intrinsics


def look_at(eye: np.ndarray, target: np.ndarray,
            up: tuple[float, float, float] = (0.0, 0.0, 1.0)) -> np.ndarray:
    """(4, 4) float64 OpenCV camera-to-world of a camera at ``eye`` (3,) looking at ``target``
    (3,), both world frame, with world ``up`` pointing up in the picture.

    Raises InputError when ``eye`` equals ``target``; a view straight along ``up`` uses world +y
    as the picture's up direction instead.
    """
    eye = np.asarray(eye, dtype=np.float64)
    forward = np.asarray(target, dtype=np.float64) - eye
    n = np.linalg.norm(forward)
    if not n > 1e-12:
        raise InputError("a camera cannot look at its own position")
    forward /= n
    up_v = np.asarray(up, dtype=np.float64)
    right = np.cross(forward, up_v)
    if np.linalg.norm(right) < 1e-9:  # looking straight up or down
        right = np.cross(forward, (0.0, 1.0, 0.0))
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    c2w = np.eye(4)
    c2w[:3, 0], c2w[:3, 1], c2w[:3, 2], c2w[:3, 3] = right, down, forward, eye
    return c2w


def rotate(vectors: np.ndarray, R: np.ndarray) -> np.ndarray:
    """``vectors @ R.T`` for (n, 3) vectors and a (3, 3) matrix, as three fused multiply-adds
    per column (a BLAS call for this shape is several times slower and spins threads)."""
    v = np.asarray(vectors)
    out = np.empty(v.shape, np.result_type(v, np.float32))
    for j in range(3):
        out[:, j] = v[:, 0] * R[j, 0] + v[:, 1] * R[j, 1] + v[:, 2] * R[j, 2]
    return out


@dataclass(frozen=True, eq=False)
class Camera:
    """A pinhole camera.

    K : (3, 3) float64 camera matrix (no skew), pixels.
    c2w : (4, 4) float64 OpenCV camera-to-world, world frame.
    width, height : image size in pixels.
    """

    K: np.ndarray
    c2w: np.ndarray
    width: int
    height: int

    def __post_init__(self) -> None:
        K = np.array(self.K, dtype=np.float64)
        c2w = np.array(self.c2w, dtype=np.float64)
        if K.shape != (3, 3) or not np.all(np.isfinite(K)):
            raise InputError(f"camera K must be a finite 3x3 matrix, got shape {K.shape}")
        if not (K[0, 0] > 0 and K[1, 1] > 0) or abs(K[0, 1]) > 1e-9 or \
                not np.allclose(K[2], (0.0, 0.0, 1.0)) or abs(K[1, 0]) > 1e-9:
            raise InputError(f"camera K must be [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] with "
                             f"positive focal lengths, got {K.tolist()}")
        if c2w.shape != (4, 4) or not np.all(np.isfinite(c2w)):
            raise InputError(f"camera c2w must be a finite 4x4 matrix, got shape {c2w.shape}")
        R = c2w[:3, :3]
        if not np.allclose(R.T @ R, np.eye(3), atol=1e-5) or np.linalg.det(R) < 0:
            raise InputError("camera c2w must hold a rotation (orthonormal, det +1)")
        if int(self.width) < 1 or int(self.height) < 1:
            raise InputError(f"camera size must be positive, got {self.width}x{self.height}")
        K.setflags(write=False)
        c2w.setflags(write=False)
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "c2w", c2w)
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Camera):
            return NotImplemented
        return (self.width, self.height) == (other.width, other.height) and \
            np.array_equal(self.K, other.K) and np.array_equal(self.c2w, other.c2w)

    __hash__ = None  # holds arrays

    @property
    def position(self) -> np.ndarray:
        """(3,) float64 camera centre, world frame."""
        return self.c2w[:3, 3].copy()

    @property
    def intrinsics(self) -> Intrinsics:
        """The pinhole :class:`Intrinsics` of ``K`` and the image size."""
        K = self.K
        return Intrinsics(fx=float(K[0, 0]), fy=float(K[1, 1]), cx=float(K[0, 2]),
                          cy=float(K[1, 2]), width=self.width, height=self.height)

    @classmethod
    def from_frame(cls, frame: Frame) -> "Camera":
        """The camera of a scene frame (its K, c2w and image size); InputError when the frame
        has no pose yet."""
        if frame.c2w is None:
            raise InputError(f"frame {frame.index} ({frame.name}) has no camera pose; estimate "
                             f"poses first (clr3d poses)", frame.image_path)
        k = frame.intrinsics
        return cls(k.K, frame.c2w, k.width, k.height)

    @classmethod
    def orbit(cls, center, radius: float, azimuth_deg: float, elevation_deg: float, width: int,
              height: int, fov_deg: float = 60.0) -> "Camera":
        """A camera on a sphere around ``center`` looking at it.

        center : (3,) world frame. The camera sits at
        ``center + radius * (cos(el) cos(az), cos(el) sin(az), sin(el))`` (azimuth from world +x
        towards +y, elevation above the xy plane), world z up in the picture. ``fov_deg`` is the
        horizontal field of view; pixels are square.
        """
        center = np.asarray(center, dtype=np.float64).reshape(-1)
        if center.shape != (3,) or not np.all(np.isfinite(center)):
            raise InputError(f"orbit centre must be 3 finite numbers, got {center.tolist()}")
        if not radius > 0:
            raise InputError(f"orbit radius must be positive, got {radius}")
        if not 0.0 < fov_deg < 180.0:
            raise InputError(f"field of view must lie in (0, 180) degrees, got {fov_deg}")
        if int(width) < 1 or int(height) < 1:
            raise InputError(f"camera size must be positive, got {width}x{height}")
        az, el = np.radians(float(azimuth_deg)), np.radians(float(elevation_deg))
        eye = center + radius * np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az),
                                          np.sin(el)])
        f = (width / 2.0) / np.tan(np.radians(fov_deg) / 2.0)
        K = np.array([[f, 0.0, (width - 1) / 2.0], [0.0, f, (height - 1) / 2.0], [0, 0, 1.0]])
        return cls(K, look_at(eye, center), int(width), int(height))

    def resized(self, width: int, height: int) -> "Camera":
        """The same view at another image size (K scaled per axis about the pixel grid)."""
        if int(width) < 1 or int(height) < 1:
            raise InputError(f"camera size must be positive, got {width}x{height}")
        sx, sy = width / self.width, height / self.height
        K = self.K.copy()
        K[0, 0] *= sx
        K[1, 1] *= sy
        K[0, 2] = (K[0, 2] + 0.5) * sx - 0.5
        K[1, 2] = (K[1, 2] + 0.5) * sy - 0.5
        return Camera(K, self.c2w, int(width), int(height))

    def rays(self) -> np.ndarray:
        """(H, W, 6) float32 world-frame rays ``[ox, oy, oz, dx, dy, dz]`` through every pixel
        centre; each direction has camera-frame z component 1, so a ray's hit distance is the
        depth along the camera z axis."""
        from ..datagen.raycast import camera_rays

        return camera_rays(self.c2w, self.intrinsics)

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates of world points.

        points : (n, 3) world frame. Returns (n, 2) float64 (u, v) pixels and (n,) float64
        depth along the camera z axis (<= 0: behind the camera).
        """
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        cam = rotate(p - self.c2w[:3, 3], self.c2w[:3, :3].T)
        z = cam[:, 2]
        safe = np.where(np.abs(z) > 1e-12, z, 1e-12)
        uv = np.stack([self.K[0, 0] * cam[:, 0] / safe + self.K[0, 2],
                       self.K[1, 1] * cam[:, 1] / safe + self.K[1, 2]], axis=1)
        return uv, z
