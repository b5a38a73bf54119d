"""Similarity transforms, Umeyama alignment and gravity alignment of a reconstruction.

Conventions: poses are OpenCV camera-to-world (4, 4) matrices (camera x right, **y down**,
z forward; see :mod:`clr3d_core.scene.structures`), so a camera's "up" in the world is
``-c2w[:3, 1]``. A :class:`Sim3` maps old-world points ``x`` to ``scale * R @ x + t``; a camera
moves with the world: its centre is mapped like a point, its axes are rotated by ``R`` (not
scaled).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError

Z_UP = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class Sim3:
    """A similarity transform ``x -> scale * rotation @ x + translation``.

    scale : float > 0; rotation : (3, 3) float64 proper rotation; translation : (3,) float64.
    """

    scale: float
    rotation: np.ndarray
    translation: np.ndarray

    @staticmethod
    def identity() -> "Sim3":
        return Sim3(1.0, np.eye(3), np.zeros(3))

    def apply(self, points: np.ndarray) -> np.ndarray:
        """points : (n, 3) old world -> (n, 3) new world."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        return self.scale * p @ self.rotation.T + self.translation

    def apply_pose(self, c2w: np.ndarray) -> np.ndarray:
        """(4, 4) camera-to-world in the old world -> the same camera in the new world."""
        c2w = np.asarray(c2w, dtype=np.float64)
        out = np.eye(4)
        out[:3, :3] = self.rotation @ c2w[:3, :3]
        out[:3, 3] = self.scale * self.rotation @ c2w[:3, 3] + self.translation
        return out

    def compose(self, first: "Sim3") -> "Sim3":
        """The transform that applies ``first``, then ``self``."""
        return Sim3(self.scale * first.scale, self.rotation @ first.rotation,
                    self.scale * self.rotation @ first.translation + self.translation)

    def inverse(self) -> "Sim3":
        r_inv = self.rotation.T
        return Sim3(1.0 / self.scale, r_inv, -(r_inv @ self.translation) / self.scale)

    def matrix(self) -> np.ndarray:
        """(3, 4) ``[scale * R | t]`` (the layout of ``pycolmap.Sim3d(matrix)``)."""
        return np.hstack([self.scale * self.rotation, self.translation[:, None]])


def umeyama(src: np.ndarray, dst: np.ndarray, with_scale: bool = True) -> Sim3:
    """The least-squares similarity taking ``src`` onto ``dst`` (Umeyama 1991).

    src, dst : (n, 3) float, corresponding points (n >= 3, not all collinear).
    with_scale : estimate the scale (else it is 1: a rigid transform).

    Returns the :class:`Sim3` minimising ``sum |dst_i - (s R src_i + t)|^2``.
    """
    src = np.asarray(src, dtype=np.float64).reshape(-1, 3)
    dst = np.asarray(dst, dtype=np.float64).reshape(-1, 3)
    if src.shape != dst.shape or len(src) < 3:
        raise InputError(f"Umeyama alignment needs two (n, 3) point sets with n >= 3, got "
                         f"{src.shape} and {dst.shape}")
    mu_s, mu_d = src.mean(axis=0), dst.mean(axis=0)
    xs, xd = src - mu_s, dst - mu_d
    var_s = float((xs ** 2).sum() / len(src))
    if var_s <= 1e-18:
        raise InputError("Umeyama alignment: the source points all coincide")
    cov = xd.T @ xs / len(src)
    u, d, vt = np.linalg.svd(cov)
    s_fix = np.eye(3)
    if np.linalg.det(u) * np.linalg.det(vt) < 0:
        s_fix[2, 2] = -1.0
    rotation = u @ s_fix @ vt
    scale = float(np.trace(np.diag(d) @ s_fix) / var_s) if with_scale else 1.0
    translation = mu_d - scale * rotation @ mu_s
    return Sim3(scale, rotation, translation)


def rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(3, 3) the smallest rotation taking direction ``a`` (3,) onto direction ``b`` (3,)."""
    a = np.asarray(a, dtype=np.float64) / np.linalg.norm(a)
    b = np.asarray(b, dtype=np.float64) / np.linalg.norm(b)
    v = np.cross(a, b)
    c = float(np.dot(a, b))
    if c < -1.0 + 1e-12:  # opposite: turn half a circle about any axis normal to a
        axis = np.cross(a, [1.0, 0.0, 0.0])
        if np.linalg.norm(axis) < 1e-6:
            axis = np.cross(a, [0.0, 1.0, 0.0])
        axis /= np.linalg.norm(axis)
        return 2.0 * np.outer(axis, axis) - np.eye(3)
    vx = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    return np.eye(3) + vx + vx @ vx / (1.0 + c)


def rotation_angle_deg(r: np.ndarray) -> float:
    """Angle of the (3, 3) rotation ``r``, degrees."""
    cos = (float(np.trace(r)) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))


def camera_up_mean(c2ws: np.ndarray) -> np.ndarray:
    """(3,) unit mean of the cameras' up directions ``-c2w[:3, 1]``; c2ws : (n, 4, 4)."""
    ups = -np.asarray(c2ws, dtype=np.float64)[:, :3, 1]
    mean = ups.sum(axis=0)
    norm = np.linalg.norm(mean)
    if norm < 1e-9:
        raise InputError("cannot tell up from the cameras: their up directions cancel out")
    return mean / norm


def plane_normal(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Least-squares plane through ``points`` (n, 3): (unit normal (3,), flatness).

    flatness is the smallest over the middle singular value of the centred points: near 0 when
    the points lie on a plane and spread in two directions, near 1 when they do not.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    _, s, vt = np.linalg.svd(p - p.mean(axis=0), full_matrices=False)
    if len(s) < 3 or s[1] <= 1e-12:
        return vt[-1], 1.0
    return vt[-1], float(s[2] / s[1])


@dataclass(frozen=True)
class Floor:
    """A floor plane found in the sparse points: unit normal (3,) pointing up, ``offset`` such
    that ``normal @ x = offset`` on the floor, and the number of inlier points."""

    normal: np.ndarray
    offset: float
    inliers: int


def find_floor(points: np.ndarray, up: np.ndarray, cameras: np.ndarray, *,
               max_tilt_deg: float = 15.0, min_inliers: int = 20, min_fraction: float = 0.03,
               trials: int = 300, seed: int = 0) -> Floor | None:
    """The floor: the lowest well-supported plane roughly normal to ``up`` below the cameras.

    points : (n, 3) sparse points; up : (3,) unit up estimate; cameras : (m, 3) camera centres
    (the floor is below all of them). RANSAC over planes whose normal is within
    ``max_tilt_deg`` of ``up``; the inlier band is 1% of the camera-to-lowest-point height span.
    Returns None when no plane has ``max(min_inliers, min_fraction * n)`` inliers.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    up = np.asarray(up, dtype=np.float64) / np.linalg.norm(up)
    if len(p) < min_inliers or len(cameras) == 0:
        return None
    h = p @ up
    cam_low = float(np.min(np.asarray(cameras, dtype=np.float64).reshape(-1, 3) @ up))
    below = p[h < cam_low]
    if len(below) < min_inliers:
        return None
    span = cam_low - float(np.percentile(below @ up, 1))
    band = max(0.01 * span, 1e-9)
    need = max(min_inliers, int(min_fraction * len(p)))
    rng = np.random.default_rng(seed)
    cos_tilt = np.cos(np.radians(max_tilt_deg))
    candidates: list[Floor] = []
    for _ in range(trials):
        a, b, c = below[rng.choice(len(below), 3, replace=False)]
        n = np.cross(b - a, c - a)
        norm = np.linalg.norm(n)
        if norm < 1e-12:
            continue
        n = n / norm
        if n @ up < 0:
            n = -n
        if n @ up < cos_tilt:
            continue
        inl = below[np.abs(below @ n - n @ a) < band]
        if len(inl) < need:
            continue
        normal, _ = plane_normal(inl)
        if normal @ up < 0:
            normal = -normal
        candidates.append(Floor(normal=normal, offset=float(np.median(inl @ normal)),
                                inliers=len(inl)))
    if not candidates:
        return None
    # Among the well-supported planes (at least half the best support) the lowest is the floor:
    # a table top is horizontal too but higher; a plane grazing the lowest points of several
    # surfaces is low but thinly supported.
    most = max(c.inliers for c in candidates)
    strong = [c for c in candidates if c.inliers >= 0.5 * most]
    lowest = min(c.offset for c in strong)
    near = [c for c in strong if c.offset <= lowest + 3 * band]
    return max(near, key=lambda c: c.inliers)


@dataclass(frozen=True)
class Gravity:
    """The rotation taking the reconstruction to the z-up world, and how up was found.

    rotation : (3, 3) maps the reconstruction's up direction onto +z.
    up : (3,) unit up direction in the reconstruction's frame.
    source : "floor plane", "camera plane" or "camera up vectors".
    floor : the floor plane (reconstruction frame), or None when none was found.
    """

    rotation: np.ndarray
    up: np.ndarray
    source: str
    floor: Floor | None


def estimate_gravity(c2ws: np.ndarray, points: np.ndarray, *, max_flatness: float = 0.05,
                     max_disagreement_deg: float = 10.0, max_floor_disagreement_deg: float = 5.0,
                     seed: int = 0) -> Gravity:
    """Up from the sparse floor plane, else the plane of the camera centres, else the mean of the
    cameras' up vectors.

    c2ws : (n, 4, 4) camera-to-world of the registered cameras (reconstruction frame).
    points : (m, 3) sparse points (reconstruction frame).

    The cameras' mean up vector decides the sign and guards the other two estimates: a camera
    plane whose normal is more than ``max_disagreement_deg`` away from it, or a floor more than
    ``max_floor_disagreement_deg`` away (sparse points of flat renders also line up on tilted
    planes), is not trusted. The camera centres are used when they spread over a plane (a
    capture at constant height; ``flatness`` below ``max_flatness``).
    """
    c2ws = np.asarray(c2ws, dtype=np.float64)
    if c2ws.ndim != 3 or c2ws.shape[1:] != (4, 4) or len(c2ws) == 0:
        raise InputError(f"gravity alignment needs (n, 4, 4) poses, got {c2ws.shape}")
    up0 = camera_up_mean(c2ws)
    centres = c2ws[:, :3, 3]
    cos_max = np.cos(np.radians(max_disagreement_deg))
    up, source = up0, "camera up vectors"
    if len(centres) >= 4:
        normal, flatness = plane_normal(centres)
        normal = normal if normal @ up0 >= 0 else -normal
        if flatness < max_flatness and normal @ up0 > cos_max:
            up, source = normal, "camera plane"
    floor = find_floor(points, up, centres, max_tilt_deg=max_floor_disagreement_deg, seed=seed)
    if floor is not None and floor.normal @ up > np.cos(np.radians(max_floor_disagreement_deg)):
        up, source = floor.normal, "floor plane"
    return Gravity(rotation=rotation_between(up, Z_UP), up=up, source=source, floor=floor)


def wall_yaw(points_xy: np.ndarray, bins: int = 256) -> float:
    """The turn about the up axis that lines walls up with the x and y axes (Manhattan world).

    points_xy : (n, 2) horizontal coordinates of sparse points (already gravity-aligned, any
    unit). Points on a wall project onto a line; once the walls lie along x and y, the
    histograms of the x and of the y coordinates are most peaked. Returns the angle ``a``
    (radians, in [0, pi/2)) maximising the sum of squared histogram counts of the points
    rotated by ``-a`` (1 degree steps, then 0.05 degree steps around the best); 0 for fewer
    than 10 points.
    """
    p = np.asarray(points_xy, dtype=np.float64).reshape(-1, 2)
    if len(p) < 10:
        return 0.0
    p = p - np.median(p, axis=0)
    lo, hi = np.percentile(p, [1, 99], axis=0)
    extent = float(np.max(hi - lo)) * 1.2 + 1e-12
    edges = np.linspace(-extent, extent, 2 * bins + 1)

    def score(a: float) -> float:
        c, s = np.cos(a), np.sin(a)
        x = p[:, 0] * c + p[:, 1] * s
        y = -p[:, 0] * s + p[:, 1] * c
        return float((np.histogram(x, edges)[0] ** 2).sum() + (np.histogram(y, edges)[0] ** 2).sum())

    coarse = np.radians(np.arange(0.0, 90.0, 1.0))
    best = coarse[int(np.argmax([score(a) for a in coarse]))]
    fine = best + np.radians(np.arange(-1.0, 1.0001, 0.05))
    best = float(fine[int(np.argmax([score(a) for a in fine]))])
    return best % (np.pi / 2)


def yaw_rotation(angle: float) -> np.ndarray:
    """(3, 3) rotation by ``angle`` radians about +z."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
