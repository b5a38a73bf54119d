"""The RGB-D baseline: Open3D ``VoxelBlockGrid`` TSDF fusion, and ray-casting its mesh.

This is what a user with RGB-D frames would otherwise reach for; :mod:`.fit_bench` compares the
radiance field against it on the same frames. The block count is preallocated: a few thousand
blocks suffice for a room (60,000 blocks took ~10x the time and 5x the memory here).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from ..datagen.structures import PartMesh
from ..errors import InputError
from ..field.frames import FrameData


@dataclass(frozen=True)
class TsdfConfig:
    """Settings of the TSDF baseline."""

    voxel_size: float = field(default=0.02, metadata={"help": "TSDF voxel size, metres"})
    trunc_voxels: float = field(default=4.0, metadata={"help": "truncation, in voxels"})
    block_resolution: int = field(default=16, metadata={"help": "voxels per block side"})
    block_count: int = field(default=8000, metadata={"help": "preallocated voxel blocks"})
    depth_max: float = field(default=8.0, metadata={"help": "ignore depth beyond this, metres"})
    weight_threshold: float = field(default=1.0,
                                    metadata={"help": "min. integration weight of a surface"})

    def replace(self, **changes) -> "TsdfConfig":
        return dataclasses.replace(self, **changes)


def fuse_tsdf(data: FrameData, cfg: TsdfConfig = TsdfConfig()) -> PartMesh:
    """Integrate every frame of ``data`` (which must have depth) and extract the mesh.

    Returns a PartMesh: vertices (n, 3) world frame, faces (m, 3), colours (n, 3) in [0, 1].
    """
    import open3d as o3d
    import open3d.core as o3c

    if data.depth is None:
        raise InputError("the TSDF baseline needs depth frames")
    vbg = o3d.t.geometry.VoxelBlockGrid(
        attr_names=("tsdf", "weight", "color"),
        attr_dtypes=(o3c.float32, o3c.float32, o3c.float32),
        attr_channels=((1), (1), (3)), voxel_size=cfg.voxel_size,
        block_resolution=cfg.block_resolution, block_count=cfg.block_count)
    for i in range(data.n):
        K = o3c.Tensor(data.K[i].astype(np.float64))
        w2c = o3c.Tensor(np.linalg.inv(data.c2w[i]).astype(np.float64))
        depth = o3d.t.geometry.Image(np.ascontiguousarray(data.depth[i], dtype=np.float32))
        colour = o3d.t.geometry.Image(np.ascontiguousarray(data.images[i], np.float32) / 255.0)
        blocks = vbg.compute_unique_block_coordinates(depth, K, w2c, 1.0, cfg.depth_max,
                                                      cfg.trunc_voxels)
        vbg.integrate(blocks, depth, colour, K, K, w2c, 1.0, cfg.depth_max, cfg.trunc_voxels)
    mesh = vbg.extract_triangle_mesh(weight_threshold=cfg.weight_threshold)
    verts = mesh.vertex.positions.numpy().astype(np.float64)
    faces = mesh.triangle.indices.numpy().astype(np.int64)
    colours = (mesh.vertex.colors.numpy().astype(np.float32) if "colors" in mesh.vertex
               else np.full((len(verts), 3), 0.5, np.float32))
    return PartMesh(verts, faces, np.clip(colours, 0.0, 1.0))


class MeshCaster:
    """Renders a vertex-coloured mesh from pinhole cameras by ray casting (no shading)."""

    def __init__(self, mesh: PartMesh) -> None:
        import open3d as o3d

        self.mesh = mesh
        self._scene = o3d.t.geometry.RaycastingScene()
        self._scene.add_triangles(o3d.core.Tensor(mesh.vertices.astype(np.float32)),
                                  o3d.core.Tensor(mesh.faces.astype(np.uint32)))

    def render(self, K: np.ndarray, c2w: np.ndarray, height: int, width: int,
               background: float = 0.0):
        """rgb (H, W, 3) float32 in [0, 1] (vertex colours interpolated) and depth (H, W)
        along camera z (0 on a miss)."""
        import open3d as o3d

        from ..field.frames import camera_rays

        o, d = camera_rays(K, c2w, height, width)
        ans = self._scene.cast_rays(o3d.core.Tensor(np.concatenate([o.numpy(), d.numpy()], 1)))
        t = ans["t_hit"].numpy()
        hit = np.isfinite(t)
        prim = ans["primitive_ids"].numpy()[hit].astype(np.int64)
        uv = ans["primitive_uvs"].numpy()[hit]
        tri = self.mesh.faces[prim]
        c = self.mesh.colors
        rgb = np.full((len(t), 3), background, np.float32)
        rgb[hit] = (c[tri[:, 0]] * (1 - uv[:, :1] - uv[:, 1:]) + c[tri[:, 1]] * uv[:, :1]
                    + c[tri[:, 2]] * uv[:, 1:])
        depth = np.where(hit, t, 0.0).astype(np.float32)
        return rgb.reshape(height, width, 3), depth.reshape(height, width)
