"""Room layout on a grid: rectangles and L-shapes joined by doorways, windows on exterior walls.

A floor plan lives on a square grid of ``cfg.grid_m`` cells; cell ``(i, j)`` covers
``[i g, (i + 1) g] x [j g, (j + 1) g]`` in world xy (metres). A room is a set of cells forming a
rectangle or an L; rooms never share a cell. Walls stand on the grid lines between a room and
anything else: a wall between two rooms is split half to each room (each room owns a slab of
thickness ``t / 2`` on its side), an exterior wall is centred on the line (``t / 2`` inside,
``t / 2`` outside). So every room's *inner* floor is its grid polygon offset inwards by ``t / 2``.

Layout: the first room sits at the origin; every further room is attached to a side of a room
already placed, sharing at least enough wall for a doorway, so the door graph is a spanning tree
(houses may get extra doors). Some rooms then lose a corner notch (an L-shape) where that keeps
every tree door possible.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from ..errors import SceneError
from .config import ROOM_COUNTS, ROOM_TYPES, HouseConfig

log = logging.getLogger(__name__)

_DOOR_MARGIN_M = 0.25       # doorway edge to the end of its wall run
_WINDOW_MARGIN_M = 0.4      # window edge to the end of its wall run or to another window


@dataclass(frozen=True)
class RoomPlan:
    """One room of a floor plan.

    cells : grid cells (i, j) of the room, sorted.
    polygon : (n, 2) float64 world xy of the room's grid outline (wall centre lines), CCW.
    inner_polygon : (n, 2) float64 the walkable floor outline (``polygon`` offset inwards by half
        a wall thickness), CCW, vertex k offset from vertex k of ``polygon``.
    """

    index: int
    type: str
    cells: tuple[tuple[int, int], ...]
    polygon: np.ndarray
    inner_polygon: np.ndarray


@dataclass(frozen=True)
class WallSegment:
    """A straight piece of a room's outline with one neighbour (another room, or outside).

    start, end : (2,) float64 world xy on the grid line, in the room's CCW order (the room is on
        the left going from start to end).
    neighbour : index of the room on the other side, or -1 for an exterior wall.
    reflex_start, reflex_end : whether that end is a reflex (inner) corner of the room, where the
        wall slab must reach half a thickness further to close the corner.
    """

    room: int
    start: np.ndarray
    end: np.ndarray
    neighbour: int
    reflex_start: bool
    reflex_end: bool

    @property
    def direction(self) -> np.ndarray:
        """(2,) unit vector from start to end."""
        d = self.end - self.start
        return d / np.linalg.norm(d)

    @property
    def inward(self) -> np.ndarray:
        """(2,) unit normal pointing into the room (left of the direction)."""
        d = self.direction
        return np.array([-d[1], d[0]])

    @property
    def length(self) -> float:
        return float(np.linalg.norm(self.end - self.start))


@dataclass(frozen=True)
class Opening:
    """A doorway or a window: an interval of a grid line, from height z0 to z1.

    start, end : (2,) float64 world xy of the opening's two ends on the wall's grid line.
    rooms : the room(s) it opens: (a, b) for a doorway, (a,) for a window.
    swing_room : for a doorway, the room its open door leaf stands in.
    """

    kind: str
    start: np.ndarray
    end: np.ndarray
    z0: float
    z1: float
    rooms: tuple[int, ...]
    swing_room: int = -1

    @property
    def width(self) -> float:
        return float(np.linalg.norm(self.end - self.start))

    @property
    def center(self) -> np.ndarray:
        return (self.start + self.end) / 2.0


@dataclass(frozen=True)
class FloorPlan:
    """Rooms, their wall segments, doorways and windows; see the module docstring."""

    grid_m: float
    wall_height: float
    wall_thickness: float
    rooms: tuple[RoomPlan, ...]
    walls: tuple[WallSegment, ...]
    doors: tuple[Opening, ...]
    windows: tuple[Opening, ...]

    def door_graph(self) -> dict[int, list[int]]:
        """Room index -> sorted indices of the rooms a doorway leads to."""
        graph: dict[int, list[int]] = {r.index: [] for r in self.rooms}
        for d in self.doors:
            a, b = d.rooms
            graph[a].append(b)
            graph[b].append(a)
        return {k: sorted(set(v)) for k, v in graph.items()}

    def openings_on(self, wall: WallSegment) -> list[tuple[Opening, float, float]]:
        """Openings in ``wall`` as (opening, t0, t1): distances from ``wall.start`` along it."""
        out = []
        for op in (*self.doors, *self.windows):
            if wall.room not in op.rooms:
                continue
            t0, t1 = _interval_on(wall, op.start, op.end)
            if t1 - t0 > 1e-6:
                out.append((op, t0, t1))
        return sorted(out, key=lambda x: x[1])


def _interval_on(wall: WallSegment, a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """Overlap of segment a-b with ``wall`` as distances along it; empty if not collinear."""
    d, n = wall.direction, wall.inward
    if abs(np.dot(a - wall.start, n)) > 1e-6 or abs(np.dot(b - wall.start, n)) > 1e-6:
        return 0.0, 0.0
    ta, tb = sorted((float(np.dot(a - wall.start, d)), float(np.dot(b - wall.start, d))))
    return max(ta, 0.0), min(tb, wall.length)


# ----------------------------------------------------------------------------------- outlines

def trace_outline(cells: set[tuple[int, int]]) -> list[tuple[tuple[int, int], tuple[int, int]]]:
    """The boundary of a simply connected set of cells as unit edges in CCW order.

    Returns a list of (start, end) integer grid points, starting at the lowest-leftmost corner.
    """
    edges: set[tuple[tuple[int, int], tuple[int, int]]] = set()
    for i, j in cells:
        corners = ((i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1))
        for k in range(4):
            e = (corners[k], corners[(k + 1) % 4])
            if (e[1], e[0]) in edges:
                edges.discard((e[1], e[0]))
            else:
                edges.add(e)
    nxt = {}
    for s, e in edges:
        if s in nxt:
            raise SceneError("room cells touch at a corner only; cannot trace one outline")
        nxt[s] = e
    start = min(nxt)
    loop, p = [], start
    while True:
        q = nxt[p]
        loop.append((p, q))
        p = q
        if p == start:
            break
    if len(loop) != len(edges):
        raise SceneError("room cells are not one connected region")
    return loop


def _corners(loop: list[tuple[tuple[int, int], tuple[int, int]]]) -> list[tuple[int, int]]:
    """Polygon vertices of a traced outline (collinear points dropped), CCW."""
    out = []
    n = len(loop)
    for k in range(n):
        (a, b), (c, d) = loop[k - 1], loop[k]
        d0 = (b[0] - a[0], b[1] - a[1])
        d1 = (d[0] - c[0], d[1] - c[1])
        if d0 != d1:
            out.append(c)
    return out


def offset_inwards(polygon: np.ndarray, distance: float) -> np.ndarray:
    """A rectilinear CCW ``polygon`` (n, 2) moved inwards by ``distance``; vertex k to vertex k."""
    n = len(polygon)
    out = np.zeros_like(polygon, dtype=np.float64)
    for k in range(n):
        prev_d = polygon[k] - polygon[k - 1]
        next_d = polygon[(k + 1) % n] - polygon[k]
        prev_in = np.array([-prev_d[1], prev_d[0]]) / np.linalg.norm(prev_d)
        next_in = np.array([-next_d[1], next_d[0]]) / np.linalg.norm(next_d)
        out[k] = polygon[k] + distance * (prev_in + next_in)
    return out


def polygon_area(polygon: np.ndarray) -> float:
    """Signed area of an (n, 2) polygon (positive when CCW)."""
    x, y = polygon[:, 0], polygon[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def points_in_polygon(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """(k,) bool: which of ``points`` (k, 2) lie strictly inside ``polygon`` (n, 2) (even-odd)."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    inside = np.zeros(len(pts), dtype=bool)
    x, y = pts[:, 0], pts[:, 1]
    n = len(polygon)
    for k in range(n):
        x0, y0 = polygon[k]
        x1, y1 = polygon[(k + 1) % n]
        crosses = (y0 > y) != (y1 > y)
        with np.errstate(divide="ignore", invalid="ignore"):
            xc = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
        inside ^= crosses & (x < xc)
    return inside


def _neighbour_cell(p: tuple[int, int], q: tuple[int, int]) -> tuple[int, int]:
    """The cell to the right of the directed unit edge p -> q."""
    dx, dy = q[0] - p[0], q[1] - p[1]
    mx, my = (p[0] + q[0]) / 2 + 0.5 * dy, (p[1] + q[1]) / 2 - 0.5 * dx
    return int(np.floor(mx)), int(np.floor(my))


# ------------------------------------------------------------------------------------- layout

def _cells_of(rect: tuple[int, int, int, int]) -> list[tuple[int, int]]:
    x0, y0, x1, y1 = rect
    return [(i, j) for i in range(x0, x1) for j in range(y0, y1)]


def _side_cells(lo_m: float, hi_m: float, grid: float) -> tuple[int, int]:
    lo = int(np.ceil(lo_m / grid - 1e-9))
    hi = max(lo, int(np.floor(hi_m / grid + 1e-9)))
    return lo, hi


def _room_types(cfg: HouseConfig, n: int, rng: np.random.Generator) -> list[str]:
    if n == 1:
        return [str(rng.choice(ROOM_TYPES))]
    if n <= 3:
        return [str(t) for t in rng.choice(ROOM_TYPES, size=n, replace=False)]
    types = ["living room", "kitchen", "bedroom", "bathroom"]
    extras = ["bedroom", "office", "dining room", "bathroom", "bedroom", "office"]
    types += [str(t) for t in rng.choice(extras, size=n - 4, replace=False)]
    return types


def _shared_runs(grid: dict[tuple[int, int], int], cells: set[tuple[int, int]], other: int,
                 g: float) -> list[WallSegment]:
    """Straight pieces of the outline of ``cells`` whose neighbour across is room ``other``."""
    return [w for w in _wall_segments(-1, cells, grid, g) if w.neighbour == other]


def _grow_rooms(cfg: HouseConfig, types: list[str], rng: np.random.Generator
                ) -> tuple[list[set[tuple[int, int]]], list[tuple[int, int]]]:
    """Place one rectangle per room type; returns cell sets and the (parent, child) tree."""
    g = cfg.grid_m
    min_shared = int(np.ceil((cfg.door_width_m + 2 * _DOOR_MARGIN_M) / g - 1e-9))
    grid: dict[tuple[int, int], int] = {}
    rects: list[tuple[int, int, int, int]] = []
    tree: list[tuple[int, int]] = []
    for k, rtype in enumerate(types):
        if len(types) == 1:
            side = cfg.single_room_side_m
        elif rtype == "bathroom":
            side = cfg.bathroom_side_m
        elif rtype in ("living room", "dining room"):
            side = cfg.large_room_side_m
        else:
            side = cfg.room_side_m
        lo, hi = _side_cells(*side, g)
        for _attempt in range(200):
            w, h = int(rng.integers(lo, hi + 1)), int(rng.integers(lo, hi + 1))
            if k == 0:
                rect, parent = (0, 0, w, h), -1
            else:
                parent = int(rng.integers(0, k))
                px0, py0, px1, py1 = rects[parent]
                side_k = int(rng.integers(0, 4))
                if side_k in (0, 2):       # east / west: share a vertical line
                    if py1 - py0 < min_shared or h < min_shared:
                        continue
                    y0 = int(rng.integers(py0 - h + min_shared, py1 - min_shared + 1))
                    x0 = px1 if side_k == 0 else px0 - w
                    rect = (x0, y0, x0 + w, y0 + h)
                else:                      # north / south: share a horizontal line
                    if px1 - px0 < min_shared or w < min_shared:
                        continue
                    x0 = int(rng.integers(px0 - w + min_shared, px1 - min_shared + 1))
                    y0 = py1 if side_k == 1 else py0 - h
                    rect = (x0, y0, x0 + w, y0 + h)
            if any(c in grid for c in _cells_of(rect)):
                continue
            break
        else:
            raise SceneError(f"could not lay out {len(types)} rooms (seed {cfg.seed}); "
                             "try another seed or smaller rooms")
        for c in _cells_of(rect):
            grid[c] = k
        rects.append(rect)
        if parent >= 0:
            tree.append((parent, k))
    return [set(_cells_of(r)) for r in rects], tree


def _longest_run(grid, cells, other, g: float) -> float:
    return max((w.length for w in _shared_runs(grid, cells, other, g)), default=0.0)


def _cut_notches(cfg: HouseConfig, rooms: list[set[tuple[int, int]]], tree, rng) -> None:
    """Turn some rectangles into L-shapes, in place, keeping every tree door possible."""
    g = cfg.grid_m
    min_shared = int(np.ceil((cfg.door_width_m + 2 * _DOOR_MARGIN_M) / g - 1e-9))
    min_arm = int(np.ceil(2.5 / g - 1e-9))
    min_notch = int(np.ceil(1.0 / g - 1e-9))
    for k, cells in enumerate(rooms):
        if rng.random() >= cfg.l_shape_probability:
            continue
        xs = [c[0] for c in cells]
        ys = [c[1] for c in cells]
        x0, x1, y0, y1 = min(xs), max(xs) + 1, min(ys), max(ys) + 1
        w, h = x1 - x0, y1 - y0
        if w - min_arm < min_notch or h - min_arm < min_notch:
            continue
        nw = int(rng.integers(min_notch, w - min_arm + 1))
        nh = int(rng.integers(min_notch, h - min_arm + 1))
        corner = int(rng.integers(0, 4))
        nx0 = x0 if corner in (0, 3) else x1 - nw
        ny0 = y0 if corner in (0, 1) else y1 - nh
        notch = set(_cells_of((nx0, ny0, nx0 + nw, ny0 + nh)))
        remaining = cells - notch
        grid = {c: r for r, cs in enumerate(rooms) for c in cs if r != k}
        grid.update({c: k for c in remaining})
        ok = True
        for a, b in tree:
            if k in (a, b):
                other = b if a == k else a
                if _longest_run(grid, remaining, other, g) < min_shared * g - 1e-9:
                    ok = False
        if ok:
            rooms[k] = remaining


def _opening_in_run(run: WallSegment, width: float, margin: float, rng
                    ) -> tuple[float, float] | None:
    """A random interval (t0, t1) of ``width`` along ``run``, ``margin`` from its ends."""
    free = run.length - width - 2 * margin
    if free < 0:
        return None
    s = margin + float(rng.uniform(0.0, free))
    return s, s + width


def _cross(a: tuple[int, int], b: tuple[int, int]) -> int:
    return a[0] * b[1] - a[1] * b[0]


def _wall_segments(k: int, cells: set, grid: dict, g: float) -> list[WallSegment]:
    loop = trace_outline(cells)
    n = len(loop)
    dirs = [(q[0] - p[0], q[1] - p[1]) for p, q in loop]
    nbrs = [grid.get(_neighbour_cell(p, q), -1) for p, q in loop]
    # start at a polygon corner so that no segment wraps around the loop start
    first = next(i for i in range(n) if dirs[i] != dirs[i - 1])
    order = [(first + i) % n for i in range(n)]
    segments = []
    cur = [order[0]]
    for i in order[1:] + [None]:
        if i is not None and dirs[i] == dirs[cur[-1]] and nbrs[i] == nbrs[cur[-1]]:
            cur.append(i)
            continue
        a, b = cur[0], cur[-1]
        prev_dir, next_dir = dirs[a - 1], dirs[(b + 1) % n]
        # a right turn (negative cross product) of a CCW outline is a reflex corner
        reflex_start = _cross(prev_dir, dirs[a]) < 0
        reflex_end = _cross(dirs[b], next_dir) < 0
        segments.append(WallSegment(k, np.array(loop[a][0], float) * g,
                                    np.array(loop[b][1], float) * g, nbrs[a], reflex_start,
                                    reflex_end))
        if i is not None:
            cur = [i]
    return segments


def build_floorplan(cfg: HouseConfig, rng: np.random.Generator) -> FloorPlan:
    """Lay out the rooms of one scene of ``cfg.level``, with doorways and windows.

    Every random draw comes from ``rng``; the result depends on nothing else.
    """
    lo, hi = ROOM_COUNTS[cfg.level]
    n = int(rng.integers(lo, hi + 1))
    types = _room_types(cfg, n, rng)
    rooms, tree = _grow_rooms(cfg, types, rng)
    _cut_notches(cfg, rooms, tree, rng)
    g = cfg.grid_m
    grid = {c: r for r, cs in enumerate(rooms) for c in cs}
    wall_height = float(rng.uniform(*cfg.wall_height_m))
    half = cfg.wall_thickness_m / 2

    plans = []
    for k, cells in enumerate(rooms):
        poly = np.array(_corners(trace_outline(cells)), dtype=np.float64) * g
        plans.append(RoomPlan(k, types[k], tuple(sorted(cells)), poly, offset_inwards(poly, half)))

    min_door_run = cfg.door_width_m + 2 * _DOOR_MARGIN_M
    pairs = [tuple(sorted(p)) for p in tree]
    if cfg.level == "house":
        for a in range(n):
            for b in range(a + 1, n):
                if (a, b) not in pairs and _longest_run(grid, rooms[a], b, g) >= min_door_run \
                        and rng.random() < cfg.extra_door_probability:
                    pairs.append((a, b))
    doors = []
    for a, b in pairs:
        runs = [r for r in _shared_runs(grid, rooms[a], b, g) if r.length >= min_door_run]
        if not runs:
            raise SceneError(f"rooms {a} and {b} share no wall long enough for a doorway")
        run = runs[int(rng.integers(0, len(runs)))]
        t0, t1 = _opening_in_run(run, cfg.door_width_m, _DOOR_MARGIN_M, rng)
        swing = (a, b)[int(rng.integers(0, 2))]
        doors.append(Opening("door", run.start + t0 * run.direction, run.start + t1 * run.direction,
                             0.0, cfg.door_height_m, (a, b), swing))

    windows = []
    for k, cells in enumerate(rooms):
        most = 1 if types[k] == "bathroom" else cfg.max_windows_per_room
        most = min(most, cfg.max_windows_per_room)
        count = int(rng.integers(1 if n == 1 else 0, most + 1)) if most > 0 else 0
        runs = _shared_runs(grid, cells, -1, g)
        placed: list[tuple[int, float, float]] = []
        for _ in range(count):
            for _attempt in range(10):
                if not runs:
                    break
                r = int(rng.integers(0, len(runs)))
                width = float(rng.uniform(*cfg.window_width_m))
                got = _opening_in_run(runs[r], width, _WINDOW_MARGIN_M, rng)
                if got is None:
                    continue
                t0, t1 = got
                if any(rr == r and t0 < b1 + _WINDOW_MARGIN_M and a1 < t1 + _WINDOW_MARGIN_M
                       for rr, a1, b1 in placed):
                    continue
                placed.append((r, t0, t1))
                run = runs[r]
                windows.append(Opening("window", run.start + t0 * run.direction,
                                       run.start + t1 * run.direction, cfg.window_sill_m,
                                       cfg.window_sill_m + cfg.window_height_m, (k,)))
                break

    walls = [w for k, cells in enumerate(rooms) for w in _wall_segments(k, cells, grid, g)]
    plan = FloorPlan(g, wall_height, cfg.wall_thickness_m, tuple(plans), tuple(walls),
                     tuple(doors), tuple(windows))
    log.debug("floor plan: %d rooms (%s), %d doors, %d windows", n, ", ".join(types), len(doors),
              len(windows))
    return plan
