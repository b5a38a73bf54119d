"""Cameras of the renderer: frames, orbits, resizing, projection against the rays."""

import numpy as np
import pytest

from clr3d_core.errors import InputError
from clr3d_core.render import Camera
from clr3d_core.scene.structures import Frame, Intrinsics


def test_from_frame_matches_the_frames_K_and_pose(tmp_path):
    k = Intrinsics(fx=50.0, fy=52.0, cx=31.5, cy=23.5, width=64, height=48)
    c2w = np.eye(4)
    c2w[:3, 3] = (1.0, 2.0, 1.5)
    frame = Frame(index=3, name="0003", image_path=tmp_path / "a.png", intrinsics=k, c2w=c2w)
    cam = Camera.from_frame(frame)
    np.testing.assert_array_equal(cam.K, k.K)
    np.testing.assert_array_equal(cam.c2w, c2w)
    assert (cam.width, cam.height) == (64, 48)
    with pytest.raises(InputError, match="no camera pose"):
        Camera.from_frame(Frame(index=0, name="x", image_path=tmp_path / "b.png", intrinsics=k))


def test_orbit_sits_on_its_sphere_and_looks_at_the_centre():
    centre = np.array([1.0, 2.0, 0.5])
    cam = Camera.orbit(centre, 4.0, azimuth_deg=90.0, elevation_deg=30.0, width=80, height=60)
    expected = centre + 4.0 * np.array([0.0, np.cos(np.radians(30)), np.sin(np.radians(30))])
    np.testing.assert_allclose(cam.position, expected, atol=1e-12)
    uv, z = cam.project(centre[None])
    np.testing.assert_allclose(uv[0], ((80 - 1) / 2, (60 - 1) / 2), atol=1e-9)
    assert z[0] == pytest.approx(4.0)
    # world up is up in the picture: a point above the centre has a smaller row
    uv_up, _ = cam.project((centre + (0, 0, 0.3))[None])
    assert uv_up[0, 1] < uv[0, 1]
    # the horizontal field of view is the one asked for
    assert cam.K[0, 0] == pytest.approx(40.0 / np.tan(np.radians(30.0)))
    # looking straight down does not break
    top = Camera.orbit(centre, 3.0, 0.0, 90.0, 32, 32)
    assert np.all(np.isfinite(top.c2w))


def test_rays_pass_through_the_pixels_points_project_to():
    cam = Camera.orbit((0, 0, 0), 3.0, 20.0, 10.0, 40, 30)
    rays = cam.rays()
    assert rays.shape == (30, 40, 6)
    # the point at depth 2 along pixel (u=7, v=21)'s ray projects back to that pixel at depth 2
    o, d = rays[21, 7, :3].astype(float), rays[21, 7, 3:].astype(float)
    uv, z = cam.project((o + 2.0 * d)[None])
    np.testing.assert_allclose(uv[0], (7, 21), atol=1e-4)
    assert z[0] == pytest.approx(2.0, abs=1e-5)


def test_resized_camera_keeps_the_view():
    cam = Camera.orbit((0, 0, 0), 3.0, 0.0, 20.0, 64, 48)
    small = cam.resized(32, 24)
    p = np.array([[0.3, -0.2, 0.4]])
    uv, _ = cam.project(p)
    uv2, _ = small.project(p)
    np.testing.assert_allclose((uv2[0] + 0.5) * 2, uv[0] + 0.5, atol=1e-9)


@pytest.mark.parametrize("kwargs,match", [
    ({"radius": 0.0}, "radius"), ({"fov_deg": 180.0}, "field of view"),
    ({"width": 0}, "size"), ({"center": (0, 0)}, "centre"),
])
def test_bad_orbits_are_refused(kwargs, match):
    args = {"center": (0, 0, 0), "radius": 2.0, "azimuth_deg": 0.0, "elevation_deg": 0.0,
            "width": 32, "height": 32, **kwargs}
    with pytest.raises(InputError, match=match):
        Camera.orbit(**args)


def test_bad_matrices_are_refused():
    with pytest.raises(InputError, match="rotation"):
        Camera(np.diag([10.0, 10.0, 1.0]), np.diag([2.0, 1.0, 1.0, 1.0]), 8, 8)
    with pytest.raises(InputError, match="K"):
        Camera(np.eye(3) * -1, np.eye(4), 8, 8)
    a = Camera(np.diag([10.0, 10.0, 1.0]), np.eye(4), 8, 8)
    assert a == Camera(np.diag([10.0, 10.0, 1.0]), np.eye(4), 8, 8)
    assert a != Camera(np.diag([11.0, 10.0, 1.0]), np.eye(4), 8, 8)
