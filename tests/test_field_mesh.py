"""Mesh extraction: the iso-surface of the rendered (post-activated) field, and only where the
frames saw a surface."""

import numpy as np
import pytest
import torch

from clr3d_core.errors import InputError
from clr3d_core.field import FieldConfig, GridGeometry, extract_mesh, fit, split_frames
from clr3d_core.field.frames import FrameData
from clr3d_core.field.grid import corners, lookup
from clr3d_core.field.mesh import DEFAULT_LEVEL
from clr3d_core.field.model import make_field
from clr3d_core.field.seen import seen_surface_mask
from field_scene import look_c2w, make_frames, one_torch_thread


@pytest.fixture(scope="module", autouse=True)
def _threads():
    with one_torch_thread():
        yield


def _field_sigma(field, points):
    with torch.no_grad():
        c = corners(field.geometry, torch.as_tensor(points, dtype=torch.float32))
        return field.sigma(lookup(field.density, c)[:, 0]).numpy()


def test_vertices_lie_where_the_rendered_density_crosses_the_level():
    # raw density linear in x: the post-activated field crosses the level on one plane, which
    # interpolating activated node densities would miss by a fraction of a voxel
    geom = GridGeometry((0.0, 0.0, 0.0), 0.1, (12, 6, 6))
    field = make_field(geom, FieldConfig(voxel_size=0.1))
    x = geom.node_points()[:, 0]
    with torch.no_grad():
        field.density[:, 0] = torch.as_tensor(6.0 * (x - 0.537) / 0.1, dtype=torch.float32)
    mesh = extract_mesh(field, occupied_only=False)
    assert len(mesh.faces) > 0
    np.testing.assert_allclose(_field_sigma(field, mesh.vertices), DEFAULT_LEVEL, rtol=1e-3)
    # the plane where softplus(raw + shift) = level, solved analytically
    raw_level = np.log(np.expm1(DEFAULT_LEVEL)) - field.shift
    np.testing.assert_allclose(mesh.vertices[:, 0], 0.537 + raw_level * 0.1 / 6.0, atol=1e-5)


def test_seen_mask_marks_nodes_near_the_depth_surface():
    # one camera at x = 0 looking along +x at a wall 1 m away
    size = 16
    K = np.array([[8.0, 0, 7.5], [0, 8.0, 7.5], [0, 0, 1]])
    c2w = look_c2w(np.array([0.0, 0.0, 0.0]), 0.0, 0.0)
    depth = np.ones((1, size, size), np.float32)
    data = FrameData(np.zeros((1, size, size, 3), np.uint8), K[None], c2w[None], depth,
                     np.zeros(1, int), ("f0",))
    geom = GridGeometry((0.0, -1.0, -1.0), 0.1, (21, 21, 21))
    mask = seen_surface_mask(geom, data, dilate=0)
    xs = np.nonzero(mask.any(axis=(1, 2)))[0]
    assert xs.tolist() == [10]  # only the node layer at x = 1.0 m
    assert mask[10].sum() > 50
    grown = seen_surface_mask(geom, data, dilate=1)
    assert np.nonzero(grown.any(axis=(1, 2)))[0].tolist() == [9, 10, 11]
    assert (grown >= mask).all()
    with pytest.raises(InputError):
        seen_surface_mask(geom, FrameData(data.images, data.K, data.c2w))


def test_seen_only_mesh_drops_surfaces_no_frame_saw():
    import open3d as o3d

    data, _, room = make_frames(size=48)
    res = fit(data, FieldConfig(voxel_size=0.06, iterations=0), split_frames(data, 8),
              evaluate=False)
    gt = o3d.t.geometry.RaycastingScene()
    v, f = room.mesh()
    gt.add_triangles(o3d.core.Tensor(v.astype(np.float32)), o3d.core.Tensor(f.astype(np.uint32)))

    def dist(mesh):
        return gt.compute_distance(o3d.core.Tensor(mesh.vertices.astype(np.float32))).numpy()

    whole = extract_mesh(res.field)
    seen = seen_surface_mask(res.field.geometry, data.subset(res.split.train))
    kept = extract_mesh(res.field, seen=seen)
    # unobserved space stays solid in the field; its boundary (behind the boxes) is no surface
    assert np.mean(dist(whole) > 0.15) > 0.05
    assert dist(kept).max() < 0.15
    assert len(kept.faces) > 0.5 * len(whole.faces)
    assert kept.faces.max() < len(kept.vertices)
    assert kept.colors.shape == (len(kept.vertices), 3)
    with pytest.raises(InputError):
        extract_mesh(res.field, seen=seen[1:])
