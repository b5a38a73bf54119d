"""Depth-guided initialisation: the frustum-culled depth fusion against projecting every node."""

import numpy as np
import pytest
import torch

from clr3d_core.errors import InputError
from clr3d_core.field import FieldConfig
from clr3d_core.field.depth_init import frustum_box, fuse_depth
from clr3d_core.field.grid import GridGeometry
from field_scene import make_frames, one_torch_thread

TRUNCATION = 0.12
# The box room [0, 3] x [0, 3] x [0, 2.5] with a margin, so that some nodes lie outside it.
GEOMETRY = GridGeometry((-0.3, -0.3, -0.3), 0.1, (37, 37, 32))


@pytest.fixture(scope="module")
def room():
    with one_torch_thread():
        yield make_frames(size=32)[0]


def projected_every_node(geometry, data, truncation):
    """(n_nodes,) frame count and summed truncated sdf of every node, projecting all nodes."""
    pts = geometry.node_points()
    count = np.zeros(len(pts))
    total = np.zeros(len(pts))
    h, w = data.hw
    for i in range(data.n):
        pc = (pts - data.c2w[i, :3, 3]) @ data.c2w[i, :3, :3]
        z = pc[:, 2]
        zs = np.where(z > 1e-3, z, 1.0)
        u = np.round(pc[:, 0] / zs * data.K[i, 0, 0] + data.K[i, 0, 2])
        v = np.round(pc[:, 1] / zs * data.K[i, 1, 1] + data.K[i, 1, 2])
        seen = (z > 1e-3) & (u >= 0) & (u <= w - 1) & (v >= 0) & (v <= h - 1)
        d = np.zeros(len(pts))
        d[seen] = data.depth[i][v[seen].astype(int), u[seen].astype(int)]
        ok = seen & (d > 0) & (d - z > -truncation)
        count[ok] += 1
        total[ok] += np.minimum(d - z, truncation)[ok]
    return count, total


def test_culled_fusion_matches_projecting_every_node(room):
    count, total = projected_every_node(GEOMETRY, room, TRUNCATION)
    with one_torch_thread():
        tsdf, weight, colour, colour_weight = fuse_depth(GEOMETRY, room, TRUNCATION)
    weight = weight.numpy()
    assert (count > 0).mean() > 0.3  # the test means something: many nodes are observed
    # float32 against float64 projection may round a node onto a neighbouring pixel
    assert (weight != count).mean() < 1e-3
    same = (weight == count) & (count > 0)
    np.testing.assert_allclose(tsdf.numpy()[same], (total / np.maximum(count, 1))[same],
                               atol=2e-3)
    assert np.all(tsdf.numpy()[weight == 0] == 0)
    assert colour_weight.numpy().max() <= weight.max()
    assert torch.all((colour >= 0) & (colour <= 1))


def test_frame_cap_fuses_an_even_subset(room):
    with one_torch_thread():
        _, capped, _, _ = fuse_depth(GEOMETRY, room, TRUNCATION, max_frames=4)
        _, every, _, _ = fuse_depth(GEOMETRY, room, TRUNCATION)
    assert capped.max() <= 4
    assert every.max() > 4
    assert torch.all(capped <= every)
    assert (every > 0).sum() > (capped > 0).sum()


def test_frustum_box_holds_every_node_the_camera_sees(room):
    pts = GEOMETRY.node_points()
    ijk = GEOMETRY.unflat_index(np.arange(len(pts)))
    h, w = room.hw
    for i in range(room.n):
        far = float(room.depth[i].max()) + TRUNCATION
        lo, hi = frustum_box(GEOMETRY, room.K[i], room.c2w[i], room.hw, far)
        pc = (pts - room.c2w[i, :3, 3]) @ room.c2w[i, :3, :3]
        z = pc[:, 2]
        zs = np.where(z > 1e-3, z, 1.0)
        u = np.round(pc[:, 0] / zs * room.K[i, 0, 0] + room.K[i, 0, 2])
        v = np.round(pc[:, 1] / zs * room.K[i, 1, 1] + room.K[i, 1, 2])
        seen = (z > 1e-3) & (z <= far) & (u >= 0) & (u <= w - 1) & (v >= 0) & (v <= h - 1)
        inside = np.all((ijk >= lo) & (ijk < hi), axis=1)
        assert seen.any() and np.all(inside[seen])
        assert inside.mean() < 0.9  # the box culls: a camera sees part of the room only
    behind = np.eye(4)
    behind[:3, 3] = (-50.0, 0.0, 0.0)  # far outside the grid, looking along +z
    assert frustum_box(GEOMETRY, room.K[0], behind, room.hw, 2.0) is None


def test_config_refuses_a_negative_frame_cap():
    assert FieldConfig().init_max_frames == 0
    with pytest.raises(InputError, match="init_max_frames"):
        FieldConfig(init_max_frames=-1)
