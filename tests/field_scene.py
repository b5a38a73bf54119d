"""A tiny box room ray-cast in code, for the field and fusion tests.

Room [0, 3] x [0, 3] x [0, 2.5] m (floor checkered, four walls, ceiling) with three coloured boxes;
cameras 1.5 m high near the centre look around at 12 yaws, 48x48 px, 90 degree field of view.
"""

from __future__ import annotations

import numpy as np
import open3d as o3d

from clr3d_core.field.frames import FrameData, camera_rays

ROOM = np.array([[0.0, 0.0, 0.0], [3.0, 3.0, 2.5]])
# label id -> (name, colour); 1 floor, 2 walls, 3 ceiling, 4.. boxes
BOXES = [
    (np.array([0.3, 0.3, 0.0]), np.array([0.9, 0.9, 0.8]), (0.85, 0.15, 0.1)),
    (np.array([2.0, 0.4, 0.0]), np.array([2.7, 1.0, 0.5]), (0.1, 0.6, 0.15)),
    (np.array([1.2, 2.2, 0.0]), np.array([2.0, 2.8, 1.0]), (0.15, 0.25, 0.85)),
]
WALL = (0.8, 0.75, 0.6)
CEILING = (0.9, 0.9, 0.9)
N_LABELS = 4 + len(BOXES)


def _box_mesh(lo, hi):
    m = o3d.geometry.TriangleMesh.create_box(*(hi - lo))
    m.translate(lo)
    return np.asarray(m.vertices, np.float32), np.asarray(m.triangles, np.uint32)


class BoxRoom:
    """Ray-casting scene of the room; ``shade`` gives colours and labels of ray hits."""

    def __init__(self) -> None:
        self.scene = o3d.t.geometry.RaycastingScene()
        self.parts = [_box_mesh(ROOM[0], ROOM[1])] + [_box_mesh(lo, hi) for lo, hi, _ in BOXES]
        self.ids = [self.scene.add_triangles(o3d.core.Tensor(v), o3d.core.Tensor(f))
                    for v, f in self.parts]

    def mesh(self):
        """(vertices (n, 3), faces (m, 3)) of the whole room."""
        verts, faces, off = [], [], 0
        for v, f in self.parts:
            verts.append(v)
            faces.append(f.astype(np.int64) + off)
            off += len(v)
        return np.concatenate(verts).astype(np.float64), np.concatenate(faces)

    def _colour_label(self, gid, normal, point):
        n = len(gid)
        colour = np.zeros((n, 3), np.float32)
        label = np.zeros(n, np.int64)
        room = gid == self.ids[0]
        floor = room & (np.abs(normal[:, 2]) > 0.5) & (point[:, 2] < 1.0)
        ceil = room & (np.abs(normal[:, 2]) > 0.5) & (point[:, 2] >= 1.0)
        wall = room & ~floor & ~ceil
        checker = ((np.floor(point[:, 0] / 0.5) + np.floor(point[:, 1] / 0.5)) % 2)[:, None]
        colour[floor] = (0.35 + 0.4 * checker[floor]) * np.array([0.9, 0.7, 0.5])
        label[floor] = 1
        colour[wall] = WALL
        label[wall] = 2
        colour[ceil] = CEILING
        label[ceil] = 3
        for k, (_, _, c) in enumerate(BOXES):
            sel = gid == self.ids[k + 1]
            colour[sel] = c
            label[sel] = 4 + k
        return colour, label

    def cast(self, K, c2w, h, w):
        """rgb (h, w, 3) uint8, depth (h, w) float32 along camera z, labels (h, w) int64."""
        o, d = camera_rays(K, c2w, h, w)
        rays = np.concatenate([o.numpy(), d.numpy()], 1)
        ans = self.scene.cast_rays(o3d.core.Tensor(rays))
        t = ans["t_hit"].numpy()
        gid = ans["geometry_ids"].numpy().astype(np.int64)
        normal = ans["primitive_normals"].numpy()
        point = rays[:, :3] + rays[:, 3:] * t[:, None]
        colour, label = self._colour_label(gid, normal, point)
        return ((colour.reshape(h, w, 3) * 255).round().astype(np.uint8),
                t.reshape(h, w).astype(np.float32), label.reshape(h, w))

    def label_at(self, points):
        """(n,) label of the surface closest to each world point (n, 3)."""
        ans = self.scene.compute_closest_points(o3d.core.Tensor(points.astype(np.float32)))
        gid = ans["geometry_ids"].numpy().astype(np.int64)
        normal = ans["primitive_normals"].numpy()
        _, label = self._colour_label(gid, normal, ans["points"].numpy())
        return label


def look_c2w(position, yaw, pitch=-0.15):
    """OpenCV camera-to-world looking along ``yaw`` (radians about z), pitched by ``pitch``."""
    f = np.array([np.cos(yaw) * np.cos(pitch), np.sin(yaw) * np.cos(pitch), np.sin(pitch)])
    right = np.cross(f, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    down = np.cross(f, right)
    c2w = np.eye(4)
    c2w[:3, 0], c2w[:3, 1], c2w[:3, 2], c2w[:3, 3] = right, down, f, position
    return c2w


def make_frames(size=48, n_points=2, yaws=12, seed=0):
    """FrameData of the box room (with depth), labels (N, H, W) and the room."""
    rng = np.random.default_rng(seed)
    room = BoxRoom()
    f = size / 2.0  # 90 degree field of view
    K = np.array([[f, 0, (size - 1) / 2], [0, f, (size - 1) / 2], [0, 0, 1.0]])
    imgs, depths, labels, c2ws, points = [], [], [], [], []
    for p in range(n_points):
        pos = np.array([1.5, 1.5, 1.5]) + np.append(rng.uniform(-0.3, 0.3, 2), 0.0)
        for k in range(yaws):
            c2w = look_c2w(pos, 2 * np.pi * k / yaws + 0.3 * p, -0.25 - 0.1 * (k % 2))
            rgb, depth, label = room.cast(K, c2w, size, size)
            imgs.append(rgb)
            depths.append(depth)
            labels.append(label)
            c2ws.append(c2w)
            points.append(p)
    n = len(imgs)
    data = FrameData(np.stack(imgs), np.repeat(K[None], n, 0), np.stack(c2ws),
                     np.stack(depths), np.array(points), tuple(f"f{i}" for i in range(n)))
    return data, np.stack(labels), room


class one_torch_thread:
    """Context manager: run torch on one thread, then restore the previous count.

    The tests' problems are tiny; on a shared 2-core machine a second thread mostly waits.
    """

    def __enter__(self):
        import torch

        self._old = torch.get_num_threads()
        torch.set_num_threads(1)
        return self

    def __exit__(self, *exc):
        import torch

        torch.set_num_threads(self._old)


def fusion_config():
    """The field settings of the fusion tests: depth-guided initialisation only (fusion needs
    a density, not a polished one), 6 cm voxels."""
    from clr3d_core.field import FieldConfig

    return FieldConfig(voxel_size=0.06, iterations=0, checkpoint_every=1000)


def fused_room(size=48):
    """What the fusion tests fuse into: the box room's FrameData, one-hot labels
    (N, H, W, N_LABELS) float32, the room and its field (:func:`fusion_config`, every frame)."""
    from clr3d_core.field import fit, split_frames

    data, labels, room = make_frames(size=size)
    field = fit(data, fusion_config(), split_frames(data, 0), evaluate=False).field
    return data, np.eye(N_LABELS, dtype=np.float32)[labels], room, field
