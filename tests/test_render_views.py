"""Choosing the view that sees the answer, and per-vertex concept heat."""

import numpy as np

from clr3d_core.features.fusion import FeatureGrid
from clr3d_core.field.grid import GridGeometry
from clr3d_core.render import Camera, MeshRenderer, best_view, instance_targets, visible_counts
from clr3d_core.render.heat import vertex_features, vertex_heat

from render_meshes import room_mesh


def test_best_view_picks_the_camera_that_sees_the_instance():
    mesh = room_mesh()
    r = MeshRenderer(mesh)
    sofa_centre = np.array([[4.8, 2.25, 0.4]])
    away = Camera.orbit((4.8, 2.25, 0.4), 2.0, -90.0, 30.0, 32, 24)  # looks at the sofa ...
    # ... and one at the same place looking the other way (the sofa is behind it)
    behind = Camera(away.K, away.c2w @ np.diag([-1.0, 1.0, -1.0, 1.0]), 32, 24)
    # and one behind the back wall (y > 3.1), which blocks its view of the sofa
    walled = Camera.orbit((4.8, 2.25, 0.4), 2.0, 90.0, 5.0, 32, 24)
    counts = visible_counts(r, [behind, walled, away], sofa_centre, np.array([3]))
    np.testing.assert_array_equal(counts, [0, 0, 1])
    assert best_view(r, [behind, walled, away], sofa_centre, np.array([3])) == 2
    # with the wall hidden the camera behind it sees the sofa as well
    hidden = visible_counts(r, [walled], sofa_centre, np.array([3]), hidden=[("concept", "wall")])
    assert hidden[0] == 1
    # nothing to look for: the first camera
    assert best_view(r, [behind, away], np.zeros((0, 3))) == 0


def test_best_view_weighs_every_instance_alike_not_by_its_points():
    r = MeshRenderer(room_mesh())
    sofa_view = Camera.orbit((4.8, 2.25, 0.4), 2.0, -90.0, 30.0, 32, 24)   # the sofa alone
    room0_view = Camera.orbit((1.5, 2.0, 0.4), 3.0, -90.0, 45.0, 32, 24)  # table and chair 1
    # the sofa stands for 50 points, the table and a chair for one each
    points = np.array([[4.8, 2.25, 0.4]] * 50 + [[1.6, 2.4, 0.4], [1.55, 1.45, 0.45]])
    owners = np.array([3] * 50 + [2, 1])
    counts = visible_counts(r, [sofa_view, room0_view], points, owners)
    np.testing.assert_array_equal(counts, [50, 2])
    # most points are the sofa's, but the other view shows two of the three instances
    assert best_view(r, [sofa_view, room0_view], points, owners) == 1
    # plain surface points (no instance) still count one each
    assert best_view(r, [sofa_view, room0_view], points) == 0


def test_instance_targets_take_a_bounded_share_of_each_instance():
    from clr3d_core.reason.sceneview import Instance

    many = Instance(0, "sofa", 0, (0, 0, 0), (1, 1, 1), points=np.random.default_rng(0).random(
        (1000, 3)))
    bare = Instance(7, "cup", 0, (2, 2, 0), (2.2, 2.2, 0.1))
    points, owners = instance_targets([many, bare], per_instance=100)
    assert points.shape == (101, 3) and owners.dtype == np.int64
    np.testing.assert_array_equal(points[:100], many.points[::10])
    np.testing.assert_allclose(points[100], [2.1, 2.1, 0.05])  # no points: the box centre
    np.testing.assert_array_equal(owners, [0] * 100 + [7])
    empty_points, empty_owners = instance_targets([])
    assert empty_points.shape == (0, 3) and empty_owners.shape == (0,)


def test_surface_points_count_when_nothing_is_in_front():
    mesh = room_mesh()
    r = MeshRenderer(mesh)
    top_of_table = np.array([[1.6, 2.4, 0.75]])
    above = Camera.orbit((1.6, 2.4, 0.75), 2.0, -90.0, 60.0, 32, 24)
    below = Camera.orbit((1.6, 2.4, 0.75), 2.0, -90.0, -40.0, 32, 24)  # under the floor
    np.testing.assert_array_equal(visible_counts(r, [above, below], top_of_table), [1, 0])


def test_vertex_heat_reads_the_nearest_occupied_voxel():
    geometry = GridGeometry.from_bounds(np.array([[0, 0, 0], [1, 1, 1.0]]), 0.1)
    # two occupied nodes with one-hot features: (0.5, 0.5, 0.5) "a" and (0.2, 0.2, 0.2) "b"
    ijk = np.array([[5, 5, 5], [2, 2, 2]])
    rows = geometry.flat_index(ijk)
    order = np.argsort(rows)
    feats = np.array([[1.0, 0.0], [0.0, 1.0]], np.float32)[order]
    grid = FeatureGrid(geometry, rows[order], feats, np.ones(2, np.float32))
    vertices = np.array([[0.5, 0.5, 0.5],     # on node a
                         [0.54, 0.5, 0.5],    # rounds to node a
                         [0.55, 0.5, 0.5],    # half a voxel off: its own node is empty
                         [0.9, 0.9, 0.9]])    # nowhere near
    f, found = vertex_features(grid, vertices)
    np.testing.assert_array_equal(found, [True, True, True, False])
    np.testing.assert_array_equal(f[:3, 0], 1.0)
    heat = vertex_heat(grid, vertices, lambda x: x[:, 0] * 0.8)
    np.testing.assert_allclose(heat, [0.8, 0.8, 0.8, 0.0])
    assert heat.dtype == np.float32
