"""Choosing the view that sees the answer, and per-vertex concept heat."""

import numpy as np

from clr3d_core.features.fusion import FeatureGrid
from clr3d_core.field.grid import GridGeometry
from clr3d_core.render import Camera, MeshRenderer, best_view, visible_counts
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
