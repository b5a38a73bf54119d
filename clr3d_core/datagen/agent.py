"""The exploring camera agent: free floor, navigable points, capture poses, paths, keep rule.

After the paper's Habitat capture: the agent walks between **navigable points** on free floor, takes
``views_per_point`` views ``yaw_step_deg`` apart at each point (pitch jittered by up to
``pitch_jitter_deg``) and views along the shortest paths between consecutive points, with the
camera ``camera_height_m`` above the floor. A view is kept only if its depth passes the official
rule (:func:`keep_depth`).

Free floor is a 2D occupancy grid over the world xy plane (z up, metres). Cell ``[iy, ix]`` has its
centre at ``origin + (ix, iy) * cell_m``. A cell is an obstacle when any triangle of the house
crosses the height band ``[obstacle_min_z_m, body_height_m]`` above it (walls, furniture; a rug or
the floor itself do not count) or when it lies outside every room (rooms' floor polygons, widened
by ``room_margin_m`` so that doorways through thick walls connect). A cell is **free** when it is
at least ``body_radius_m`` away from every obstacle.

``capture_point`` of a view is the index of its navigable point in visiting order (0, 1, ...);
views taken along the path from point ``i`` to point ``i + 1`` get ``i``, the point they leave
from, so that holding out point ``i`` holds out everything captured on the way from it.
"""

from __future__ import annotations

import logging
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from ..errors import SceneError
from ..jobs import CancelToken, check
from ..options import option
from ..scene.structures import Intrinsics
from .structures import House

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class DepthRule:
    """The official 3DMV-VQA rule for keeping a view, on its valid (> 0) depth values."""

    min_depth_m: float = option(0.2, "the nearest valid depth must be greater than this")
    min_mean_m: float = option(1.0, "the mean valid depth must be at least this")
    max_range_m: tuple[float, float] = option(
        (1.5, 4.0), "the farthest valid depth must lie in this range")
    min_valid_fraction: float = option(
        0.5, "fraction of pixels that must hit geometry (a view into the void is useless)")


@dataclass(frozen=True)
class AgentConfig:
    """How the exploring agent moves and where it looks (lengths in metres, angles in degrees)."""

    cell_m: float = option(0.05, "side of an occupancy-grid cell")
    body_radius_m: float = option(0.25, "free floor is at least this far from every obstacle")
    body_height_m: float = option(1.8, "top of the height band in which geometry blocks the agent")
    obstacle_min_z_m: float = option(
        0.05, "geometry lower than this (rugs, the floor) does not block")
    room_margin_m: float = option(0.3, "room floor polygons are widened by this to join doorways")
    point_spacing_m: float = option(0.5, "navigable points are at least this far apart")
    camera_height_m: float = option(1.5, "camera height above the floor")
    views_per_point: int = option(12, "views taken at each navigable point")
    yaw_step_deg: float = option(30.0, "yaw between consecutive views at a point")
    pitch_jitter_deg: float = option(10.0, "pitch is drawn uniformly in +-this")
    path_step_m: float = option(1.0, "distance between views taken along a path")
    look_ahead_m: float = option(0.5, "a path view looks towards the path point this far ahead")
    plan_width: int = option(32, "width (px) of the cheap depth renders used to plan the capture")
    rule: DepthRule = option(DepthRule(), "the keep rule")


def keep_depth(depth: np.ndarray, rule: DepthRule = DepthRule()) -> bool:
    """Whether a view passes the keep rule.

    depth : (H, W) float metres along the camera z axis, 0 (or non-finite) where unknown.
    """
    d = np.asarray(depth, dtype=np.float64)
    valid = np.isfinite(d) & (d > 0)
    if valid.sum() == 0 or valid.mean() < rule.min_valid_fraction:
        return False
    v = d[valid]
    lo, hi = rule.max_range_m
    return bool(v.min() > rule.min_depth_m and v.mean() >= rule.min_mean_m
                and lo <= v.max() <= hi)


def camera_pose(position: np.ndarray, yaw: float, pitch: float) -> np.ndarray:
    """OpenCV camera-to-world (4, 4) float64 for a camera at ``position`` (3,) world.

    yaw : radians about world z, 0 looks along +x, pi/2 along +y.
    pitch : radians, positive looks up. The camera never rolls (its x axis stays horizontal).
    """
    cp, sp = np.cos(pitch), np.sin(pitch)
    forward = np.array([np.cos(yaw) * cp, np.sin(yaw) * cp, sp])
    right = np.array([np.sin(yaw), -np.cos(yaw), 0.0])
    down = np.cross(forward, right)
    c2w = np.eye(4)
    c2w[:3, 0], c2w[:3, 1], c2w[:3, 2], c2w[:3, 3] = right, down, forward, position
    return c2w


def points_in_polygon(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Even-odd test: (n,) bool, whether each of ``points`` (n, 2) lies in ``polygon`` (k, 2)."""
    x, y = points[:, 0], points[:, 1]
    inside = np.zeros(len(points), dtype=bool)
    poly = np.asarray(polygon, dtype=np.float64)
    for (x0, y0), (x1, y1) in zip(poly, np.roll(poly, -1, axis=0)):
        crosses = (y0 > y) != (y1 > y)
        with np.errstate(divide="ignore", invalid="ignore"):
            xc = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
        inside ^= crosses & (x < xc)
    return inside


@dataclass(frozen=True)
class OccupancyGrid:
    """Free floor of a house (see the module docstring for the cell convention).

    origin : (2,) world xy of the centre of cell [0, 0].
    free : (ny, nx) bool, walkable cells.
    room : (ny, nx) int32 index into ``ground_truth.rooms`` of the room holding each cell centre,
        -1 outside every room (doorways, walls).
    floor_z : height of the floor (metres).
    """

    origin: np.ndarray
    cell_m: float
    free: np.ndarray
    room: np.ndarray
    floor_z: float = 0.0

    def cell_centers(self, cells: np.ndarray) -> np.ndarray:
        """(n, 2) world xy of cells given as (n, 2) int [iy, ix]."""
        cells = np.asarray(cells)
        return self.origin + cells[:, ::-1] * self.cell_m

    def cell_of(self, xy: np.ndarray) -> np.ndarray:
        """(n, 2) int [iy, ix] of world points (n, 2) (may lie outside the grid)."""
        ij = np.rint((np.asarray(xy, dtype=np.float64) - self.origin) / self.cell_m).astype(int)
        return ij[:, ::-1]

    def is_free(self, xy: np.ndarray) -> np.ndarray:
        """(n,) bool, whether world points (n, 2) fall in free cells."""
        c = self.cell_of(xy)
        ny, nx = self.free.shape
        inside = (c[:, 0] >= 0) & (c[:, 0] < ny) & (c[:, 1] >= 0) & (c[:, 1] < nx)
        out = np.zeros(len(c), dtype=bool)
        out[inside] = self.free[c[inside, 0], c[inside, 1]]
        return out


def _obstacle_points(house: House, z0: float, z1: float, spacing: float) -> np.ndarray:
    """(n, 2) xy of points sampled on the triangles inside the height band [z0, z1]."""
    v, f = np.asarray(house.mesh.vertices, dtype=np.float64), np.asarray(house.mesh.faces)
    tri = v[f]
    zmin, zmax = tri[..., 2].min(axis=1), tri[..., 2].max(axis=1)
    tri = tri[(zmax >= z0) & (zmin <= z1)]
    if len(tri) == 0:
        return np.zeros((0, 2))
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    n = np.maximum(np.ceil(area / spacing**2), 1).astype(np.int64) + 3
    rng = np.random.default_rng(0)  # fixed: the grid of a house never changes
    owner = np.repeat(np.arange(len(tri)), n)
    a, b = rng.random((2, len(owner)))
    flip = a + b > 1
    a, b = np.where(flip, 1 - a, a), np.where(flip, 1 - b, b)
    t = tri[owner]
    p = t[:, 0] + a[:, None] * (t[:, 1] - t[:, 0]) + b[:, None] * (t[:, 2] - t[:, 0])
    # the three corners of every triangle too, so that tiny triangles are never missed
    p = np.concatenate([p, tri.reshape(-1, 3)])
    p = p[(p[:, 2] >= z0) & (p[:, 2] <= z1)]
    return p[:, :2]


def build_occupancy(house: House, cfg: AgentConfig = AgentConfig()) -> OccupancyGrid:
    """Rasterise the free floor of ``house`` (world frame, z up, floor at the rooms' floor_z)."""
    from scipy import ndimage

    rooms = house.ground_truth.rooms
    if not rooms:
        raise SceneError(f"scene {house.ground_truth.scene_id} has no rooms to walk in")
    polys = [np.asarray(r.floor_polygon, dtype=np.float64) for r in rooms]
    lo = np.min([p.min(axis=0) for p in polys], axis=0) - 1.0
    hi = np.max([p.max(axis=0) for p in polys], axis=0) + 1.0
    c = cfg.cell_m
    nx, ny = int(np.ceil((hi[0] - lo[0]) / c)) + 1, int(np.ceil((hi[1] - lo[1]) / c)) + 1
    gy, gx = np.mgrid[0:ny, 0:nx]
    centers = lo + np.stack([gx.ravel(), gy.ravel()], axis=1) * c
    room = np.full(ny * nx, -1, dtype=np.int32)
    for i, p in enumerate(polys):
        room[points_in_polygon(centers, p) & (room < 0)] = i
    room = room.reshape(ny, nx)
    margin = int(np.ceil(cfg.room_margin_m / c))
    walkable = ndimage.binary_dilation(room >= 0, iterations=margin) if margin else room >= 0
    floor_z = float(min(r.floor_z for r in rooms))
    obstacle = ~walkable
    pts = _obstacle_points(house, floor_z + cfg.obstacle_min_z_m, floor_z + cfg.body_height_m,
                           c / 2)
    ij = np.rint((pts - lo) / c).astype(int)
    ok = (ij[:, 0] >= 0) & (ij[:, 0] < nx) & (ij[:, 1] >= 0) & (ij[:, 1] < ny)
    obstacle[ij[ok, 1], ij[ok, 0]] = True
    clearance = ndimage.distance_transform_edt(~obstacle) * c
    free = clearance >= cfg.body_radius_m
    log.debug("occupancy grid %dx%d, %d free cells", nx, ny, int(free.sum()))
    return OccupancyGrid(origin=lo, cell_m=c, free=free, room=room, floor_z=floor_z)


def navigable_points(grid: OccupancyGrid, spacing_m: float, seed: int) -> list[np.ndarray]:
    """Per room, free cells at least ``spacing_m`` apart in farthest-point order.

    Returns one (k_r, 2) float64 array of world xy per room (empty where a room has no free
    floor); every prefix of a room's list is spread over the room.
    """
    rng = np.random.default_rng(seed)
    out = []
    for r in range(int(grid.room.max()) + 1):
        cells = np.argwhere(grid.free & (grid.room == r))
        if len(cells) == 0:
            out.append(np.zeros((0, 2)))
            continue
        xy = grid.cell_centers(cells)
        chosen = [int(rng.integers(len(xy)))]
        dist = np.linalg.norm(xy - xy[chosen[0]], axis=1)
        while True:
            far = int(np.argmax(dist))
            if dist[far] < spacing_m:
                break
            chosen.append(far)
            dist = np.minimum(dist, np.linalg.norm(xy - xy[far], axis=1))
        out.append(xy[chosen])
    return out


class PathFinder:
    """Shortest 8-connected paths over the free cells of a grid (Dijkstra, metres)."""

    _STEPS = [(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)]

    def __init__(self, grid: OccupancyGrid) -> None:
        from scipy import sparse

        self.grid = grid
        ny, nx = grid.free.shape
        index = np.full((ny, nx), -1, dtype=np.int64)
        cells = np.argwhere(grid.free)
        index[cells[:, 0], cells[:, 1]] = np.arange(len(cells))
        self._cells, self._index = cells, index
        rows, cols, w = [], [], []
        for dy, dx in self._STEPS:
            y, x = cells[:, 0] + dy, cells[:, 1] + dx
            ok = (y >= 0) & (y < ny) & (x >= 0) & (x < nx)
            ok[ok] &= index[y[ok], x[ok]] >= 0
            rows.append(np.arange(len(cells))[ok])
            cols.append(index[y[ok], x[ok]])
            w.append(np.full(int(ok.sum()), np.hypot(dy, dx) * grid.cell_m))
        n = len(cells)
        self._graph = sparse.csr_matrix(
            (np.concatenate(w), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))
        self._cache: dict[tuple[int, int], np.ndarray | None] = {}

    def path(self, a_xy: np.ndarray, b_xy: np.ndarray) -> np.ndarray | None:
        """(m, 2) world xy from ``a_xy`` to ``b_xy`` (both on free cells), or None if apart."""
        from scipy.sparse.csgraph import dijkstra

        ca, cb = self.grid.cell_of(np.stack([a_xy, b_xy]))
        ia, ib = int(self._index[ca[0], ca[1]]), int(self._index[cb[0], cb[1]])
        if ia < 0 or ib < 0:
            return None
        key = (ia, ib)
        if key not in self._cache:
            dist, pred = dijkstra(self._graph, indices=ia, return_predecessors=True)
            if not np.isfinite(dist[ib]):
                self._cache[key] = None
            else:
                chain = [ib]
                while chain[-1] != ia:
                    chain.append(int(pred[chain[-1]]))
                self._cache[key] = self.grid.cell_centers(self._cells[chain[::-1]])
        return self._cache[key]


def _along(path: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Points (k, 2) at arc lengths ``s`` (k,) along a polyline ``path`` (m, 2)."""
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    s = np.clip(s, 0.0, cum[-1])
    return np.stack([np.interp(s, cum, path[:, 0]), np.interp(s, cum, path[:, 1])], axis=1)


@dataclass(frozen=True)
class CapturePose:
    """A planned view: ``c2w`` (4, 4) OpenCV camera-to-world; ``kind`` "point" or "path"."""

    c2w: np.ndarray
    capture_point: int
    kind: str


def _tour(points: list[tuple[int, np.ndarray]], start: np.ndarray | None) -> list[int]:
    """Visiting order of (room, xy) points: room by room (nearest room next), nearest point next."""
    order: list[int] = []
    left = list(range(len(points)))
    pos = start if start is not None else points[0][1]
    while left:
        nearest = min(left, key=lambda i: float(np.linalg.norm(points[i][1] - pos)))
        room = points[nearest][0]
        in_room = [i for i in left if points[i][0] == room]
        while in_room:
            i = min(in_room, key=lambda j: float(np.linalg.norm(points[j][1] - pos)))
            in_room.remove(i)
            left.remove(i)
            order.append(i)
            pos = points[i][1]
    return order


class Explorer:
    """Plans and renders the agent's capture of one house until enough views are kept.

    Parameters
    ----------
    house : the scene (world frame, z up, metres).
    renderer : anything with ``depth(c2w, intrinsics)`` and ``render(c2w, intrinsics)`` like
        :class:`~clr3d_core.datagen.raycast.RaycastRenderer`.
    cfg : the agent's configuration.
    seed : seeds navigable points, yaw offsets and pitch jitter (same seed, same capture).
    """

    def __init__(self, house: House, renderer, cfg: AgentConfig = AgentConfig(),
                 seed: int = 0) -> None:
        self.house, self.renderer, self.cfg, self.seed = house, renderer, cfg, seed
        self.grid = build_occupancy(house, cfg)
        self._pool = navigable_points(self.grid, cfg.point_spacing_m, seed)
        if not any(len(p) for p in self._pool):
            raise SceneError(f"scene {house.ground_truth.scene_id} has no free floor wider than "
                             f"the agent ({2 * cfg.body_radius_m:.2f} m)")
        self._paths = PathFinder(self.grid)
        self._taken = [0] * len(self._pool)
        area = np.array([max(len(p), 1) for p in self._pool], dtype=np.float64)
        self._weight = area / area.sum()
        self.points: list[np.ndarray] = []
        """(3,) world positions of the visited navigable points, in visiting order."""
        self.trajectory: list[np.ndarray] = []
        """(3,) camera positions of every view the agent took (kept or not), in order."""
        self._plan_cache: dict[tuple, tuple[bool, bool]] = {}

    # -- choosing points -----------------------------------------------------------------------
    def _next_points(self, k: int) -> list[tuple[int, np.ndarray]]:
        """Up to ``k`` new points: every room first, then in proportion to its free area."""
        out = []
        for _ in range(k):
            left = [r for r, p in enumerate(self._pool) if self._taken[r] < len(p)]
            if not left:
                break
            unvisited = [r for r in left if self._taken[r] == 0]
            pick = unvisited or left
            r = min(pick, key=lambda i: ((self._taken[i] + 1) / self._weight[i], i))
            out.append((r, self._pool[r][self._taken[r]]))
            self._taken[r] += 1
        return out

    def _rng(self, *key: int) -> np.random.Generator:
        return np.random.default_rng([self.seed, *key])

    def _point_poses(self, xy: np.ndarray, index: int) -> list[CapturePose]:
        cfg = self.cfg
        rng = self._rng(0, *np.round(xy / self.grid.cell_m).astype(int) + 100000)
        yaw0 = rng.uniform(0.0, 2 * np.pi)
        pitches = np.radians(rng.uniform(-cfg.pitch_jitter_deg, cfg.pitch_jitter_deg,
                                         cfg.views_per_point))
        pos = np.array([xy[0], xy[1], self.grid.floor_z + cfg.camera_height_m])
        return [CapturePose(camera_pose(pos, yaw0 + np.radians(cfg.yaw_step_deg) * k, pitches[k]),
                            index, "point") for k in range(cfg.views_per_point)]

    def _path_poses(self, a: np.ndarray, b: np.ndarray, index: int) -> list[CapturePose]:
        cfg = self.cfg
        path = self._paths.path(a, b)
        if path is None or len(path) < 2:
            return []
        length = float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1)))
        s = np.arange(cfg.path_step_m, length - cfg.path_step_m / 2, cfg.path_step_m)
        if len(s) == 0:
            return []
        here, ahead = _along(path, s), _along(path, s + cfg.look_ahead_m)
        end = s + cfg.look_ahead_m > length  # looking ahead past the end: keep the last heading
        ahead[end] = _along(path, np.full(int(end.sum()), length))
        back = _along(path, s - cfg.look_ahead_m)
        heading = np.where(end[:, None], ahead - back, ahead - here)
        yaw = np.arctan2(heading[:, 1], heading[:, 0])
        cells = np.round(np.concatenate([a, b]) / self.grid.cell_m).astype(int) + 100000
        rng = self._rng(1, *cells)
        pitch = np.radians(rng.uniform(-cfg.pitch_jitter_deg, cfg.pitch_jitter_deg, len(s)))
        z = self.grid.floor_z + cfg.camera_height_m
        return [CapturePose(camera_pose(np.array([p[0], p[1], z]), y, t), index, "path")
                for p, y, t in zip(here, yaw, pitch)]

    def _segment(self, new: list[tuple[int, np.ndarray]], first_index: int,
                 start: np.ndarray | None) -> tuple[list[np.ndarray], list[CapturePose]]:
        """Tour the points ``new``; poses leaving from ``start`` (the previous point) first."""
        order = _tour(new, start)
        pts = [new[i][1] for i in order]
        poses: list[CapturePose] = []
        prev = start
        for j, xy in enumerate(pts):
            idx = first_index + j
            if prev is not None:
                poses += self._path_poses(prev, xy, idx - 1)
            poses += self._point_poses(xy, idx)
            prev = xy
        return pts, poses

    def _check(self, pose: CapturePose, plan_k: Intrinsics) -> tuple[bool, bool]:
        """(fails for sure, passes at the planning resolution) for one pose, cached.

        The planning camera sees a strided subset of the full camera's pixels (see
        :meth:`_plan_intrinsics`), so a nearest depth below the rule's minimum or a farthest one
        above its maximum there fails the full-resolution view too.
        """
        key = tuple(np.round(pose.c2w[:3], 9).ravel())
        if key not in self._plan_cache:
            d = self.renderer.depth(pose.c2w, plan_k)
            v = d[d > 0]
            rule = self.cfg.rule
            sure = bool(len(v)) and (v.min() < rule.min_depth_m - 1e-4
                                     or v.max() > rule.max_range_m[1] + 1e-4)
            self._plan_cache[key] = (sure, keep_depth(d, rule))
        return self._plan_cache[key]

    def _estimate(self, poses: list[CapturePose], plan_k: Intrinsics) -> int:
        """How many of ``poses`` pass the keep rule at the cheap planning resolution."""
        return sum(self._check(p, plan_k)[1] for p in poses)

    def _plan_intrinsics(self, k: Intrinsics) -> Intrinsics:
        """A camera whose pixels are every s-th pixel of ``k`` (s = width // plan_width)."""
        s = max(1, k.width // self.cfg.plan_width)
        o = s // 2
        return Intrinsics(k.fx / s, k.fy / s, (k.cx - o) / s, (k.cy - o) / s,
                          (k.width - 1 - o) // s + 1, (k.height - 1 - o) // s + 1)

    def _plan(self, needed: int, plan_k: Intrinsics) -> list[CapturePose]:
        """Choose new points (after those visited) whose views should keep about ``needed``."""
        start = self.points[-1][:2] if self.points else None
        chosen: list[tuple[int, np.ndarray]] = []
        pts: list[np.ndarray] = []
        poses: list[CapturePose] = []
        est = 0
        while est < needed:
            rate = est / max(len(chosen), 1) if chosen else 0.5 * self.cfg.views_per_point
            k = max(1, int(np.ceil((needed - est) / max(rate, 1.0))))
            more = self._next_points(k)
            if not more:
                break
            chosen += more
            pts, poses = self._segment(chosen, len(self.points), start)
            est = self._estimate(poses, plan_k)
        z = self.grid.floor_z + self.cfg.camera_height_m
        self.points += [np.array([p[0], p[1], z]) for p in pts]
        return poses

    def views(self, n_views: int, intrinsics: Intrinsics, cancel: CancelToken | None = None,
              ) -> Iterator[tuple[CapturePose, object]]:
        """Yield ``(pose, rendered view)`` for kept views, in capture order, up to ``n_views``.

        Fewer are yielded (with a warning) when the house runs out of navigable points.
        """
        plan_k = self._plan_intrinsics(intrinsics)
        kept = 0
        while kept < n_views:
            poses = self._plan(n_views - kept, plan_k)
            if not poses:
                log.warning("scene %s: only %d of %d views pass the depth rule; no navigable "
                            "points are left", self.house.ground_truth.scene_id, kept, n_views)
                return
            for pose in poses:
                check(cancel)
                self.trajectory.append(pose.c2w[:3, 3].copy())
                if self._check(pose, plan_k)[0]:
                    continue  # its depth fails the rule for sure: not worth rendering
                view = self.renderer.render(pose.c2w, intrinsics)
                if keep_depth(view.depth, self.cfg.rule):
                    kept += 1
                    yield pose, view
                    if kept >= n_views:
                        # forget the planned points the agent did not reach
                        del self.points[pose.capture_point + 1:]
                        return

    def route(self) -> list[np.ndarray]:
        """The walked paths: (m, 2) world xy from each visited point to the next (None skipped)."""
        out = []
        for a, b in zip(self.points[:-1], self.points[1:]):
            path = self._paths.path(a[:2], b[:2])
            if path is not None:
                out.append(path)
        return out


__all__ = ["AgentConfig", "CapturePose", "DepthRule", "Explorer", "OccupancyGrid", "PathFinder",
           "build_occupancy", "camera_pose", "keep_depth", "navigable_points",
           "points_in_polygon"]
