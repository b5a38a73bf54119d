"""Sim(3), Umeyama, gravity alignment and metric scale of the poses stage (pure numpy)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import look_at

from clr3d_core.errors import InputError
from clr3d_core.poses import PosesConfig, Sim3, preset, umeyama
from clr3d_core.poses.align import (estimate_gravity, find_floor, rotation_angle_deg,
                                    rotation_between)
from clr3d_core.poses.scale import (MetricScale, choose_scale, depth_ratios,
                                    scale_from_camera_height, scale_from_depth)


def _random_rotation(rng) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q @ np.diag(np.sign(np.diag(r)))
    return q if np.linalg.det(q) > 0 else -q


def test_umeyama_recovers_a_similarity():
    rng = np.random.default_rng(1)
    truth = Sim3(2.5, _random_rotation(rng), rng.normal(size=3))
    src = rng.normal(size=(30, 3))
    got = umeyama(src, truth.apply(src))
    assert got.scale == pytest.approx(2.5, rel=1e-9)
    np.testing.assert_allclose(got.rotation, truth.rotation, atol=1e-9)
    np.testing.assert_allclose(got.translation, truth.translation, atol=1e-9)
    rigid = umeyama(src, truth.apply(src), with_scale=False)
    assert rigid.scale == 1.0


def test_umeyama_rejects_degenerate_input():
    with pytest.raises(InputError):
        umeyama(np.zeros((2, 3)), np.zeros((2, 3)))
    with pytest.raises(InputError):
        umeyama(np.ones((5, 3)), np.zeros((5, 3)))


def test_sim3_moves_cameras_with_the_world():
    rng = np.random.default_rng(2)
    sim = Sim3(0.5, _random_rotation(rng), rng.normal(size=3))
    c2w = look_at([1.0, 2.0, 1.5], [2.0, 2.3, 1.4])
    moved = sim.apply_pose(c2w)
    np.testing.assert_allclose(moved[:3, 3], sim.apply(c2w[:3, 3])[0])
    np.testing.assert_allclose(moved[:3, :3] @ moved[:3, :3].T, np.eye(3), atol=1e-12)
    # a world point keeps its camera coordinates up to the scale
    x = np.array([[0.3, -0.2, 0.9]])
    cam_before = np.linalg.inv(c2w) @ np.append(x, 1.0)
    cam_after = np.linalg.inv(moved) @ np.append(sim.apply(x)[0], 1.0)
    np.testing.assert_allclose(cam_after[:3], sim.scale * cam_before[:3], atol=1e-12)
    back = sim.inverse().compose(sim)
    assert back.scale == pytest.approx(1.0)
    np.testing.assert_allclose(back.rotation, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(back.translation, 0.0, atol=1e-12)


def test_rotation_between_including_opposite_directions():
    for a, b in (([0, 0, 1], [1, 0, 0]), ([0.2, -0.5, 0.8], [0, 0, 1]), ([0, 0, 1], [0, 0, -1])):
        r = rotation_between(np.array(a, float), np.array(b, float))
        np.testing.assert_allclose(r @ (np.array(a) / np.linalg.norm(a)), b, atol=1e-12)
        assert np.linalg.det(r) == pytest.approx(1.0)
    assert rotation_angle_deg(rotation_between(np.array([1.0, 0, 0]),
                                               np.array([0.0, 1, 0]))) == pytest.approx(90.0)


def _tilted_capture(rng, tilt: Sim3):
    """Cameras at 1.5 m with small pitch jitter, a floor at z = 0 and a table top at 0.7 m,
    all moved by ``tilt``."""
    cams = []
    for i in range(16):
        a = 2 * np.pi * i / 16
        pitch = rng.uniform(-0.15, 0.15)
        eye = np.array([np.cos(a), np.sin(a), 1.5])
        cams.append(look_at(eye, eye + [-np.sin(a), np.cos(a), pitch]))
    floor = np.column_stack([rng.uniform(-2, 2, 300), rng.uniform(-2, 2, 300), np.zeros(300)])
    table = np.column_stack([rng.uniform(-0.5, 0.5, 200), rng.uniform(-0.5, 0.5, 200),
                             np.full(200, 0.7)])
    walls = np.column_stack([np.full(200, 2.0), rng.uniform(-2, 2, 200), rng.uniform(0, 2.5, 200)])
    points = np.vstack([floor, table, walls])
    return (np.array([tilt.apply_pose(c) for c in cams]), tilt.apply(points))


def test_gravity_from_the_floor_plane_not_the_table():
    rng = np.random.default_rng(3)
    tilt = Sim3(0.3, _random_rotation(rng), rng.normal(size=3))
    c2ws, points = _tilted_capture(rng, tilt)
    g = estimate_gravity(c2ws, points)
    assert g.source == "floor plane"
    true_up = tilt.rotation @ np.array([0.0, 0.0, 1.0])
    assert np.degrees(np.arccos(np.clip(g.up @ true_up, -1, 1))) < 0.5
    np.testing.assert_allclose(g.rotation @ g.up, [0, 0, 1], atol=1e-9)
    # the floor (z = 0 before the tilt), not the table top (0.7 m): offset of a floor point
    floor_point = tilt.apply(np.zeros((1, 3)))[0]
    assert g.floor.offset == pytest.approx(floor_point @ g.floor.normal, abs=0.01)


def test_gravity_without_points_uses_the_cameras():
    rng = np.random.default_rng(4)
    tilt = Sim3(1.0, _random_rotation(rng), np.zeros(3))
    c2ws, _ = _tilted_capture(rng, tilt)
    g = estimate_gravity(c2ws, np.zeros((0, 3)))
    assert g.source == "camera plane" and g.floor is None
    true_up = tilt.rotation @ np.array([0.0, 0.0, 1.0])
    assert g.up @ true_up > np.cos(np.radians(0.5))
    g1 = estimate_gravity(c2ws[:3], np.zeros((0, 3)))
    assert g1.source == "camera up vectors"
    assert g1.up @ true_up > np.cos(np.radians(10))


def test_find_floor_needs_support():
    rng = np.random.default_rng(5)
    few = np.column_stack([rng.uniform(-1, 1, 10), rng.uniform(-1, 1, 10), np.zeros(10)])
    assert find_floor(few, np.array([0, 0, 1.0]), np.array([[0, 0, 1.5]])) is None


def test_depth_ratios_and_median_scale():
    # camera at the origin looking along +z; points 2 units away, metric depth 3 m -> 1.5
    c2w = np.eye(4)
    points = np.array([[0.0, 0.0, 2.0], [0.5, 0.0, 2.0], [0.0, -0.5, 2.0]])
    f, c = 10.0, 16.0  # CLR3D principal point; COLMAP's is c + 0.5
    xy = np.array([[f * p[0] / p[2] + c + 0.5, f * p[1] / p[2] + c + 0.5] for p in points])
    depth = np.full((32, 32), 3.0, np.float32)
    depth[0:4, :] = 0.0  # unknown rows are skipped
    r = depth_ratios(c2w, points, xy, np.arange(3), depth)
    np.testing.assert_allclose(r, 1.5)
    many = [(np.repeat(xy, 10, axis=0), np.repeat(np.arange(3), 10))]
    got = scale_from_depth(c2w[None], points, many, lambda i: depth)
    assert got.source == "depth" and got.metres_per_unit == pytest.approx(1.5)
    assert got.samples == 30 and got.spread == pytest.approx(0.0)
    assert scale_from_depth(c2w[None], points, many, lambda i: None) is None


def test_camera_height_scale_and_choice_order():
    from clr3d_core.poses.align import Floor

    floor = Floor(normal=np.array([0.0, 0.0, 1.0]), offset=-1.0, inliers=50)
    centres = np.array([[0, 0, 2.0], [1, 0, 2.0], [0, 1, 2.0]])  # 3 units above the floor
    got = scale_from_camera_height(centres, floor, 1.5)
    assert got.metres_per_unit == pytest.approx(0.5) and got.source == "camera-height"
    assert scale_from_camera_height(centres, None, 1.5) is None

    depth = MetricScale(2.0, "depth", samples=100)
    height = MetricScale(3.0, "camera-height", samples=3)
    cfg = PosesConfig(camera_height=1.5, scale=7.0)
    assert choose_scale(cfg, lambda: depth, lambda: height).source == "depth"
    assert choose_scale(cfg, lambda: None, lambda: height).source == "camera-height"
    assert choose_scale(cfg, lambda: None, lambda: None).metres_per_unit == 7.0
    assert choose_scale(PosesConfig(), lambda: None, lambda: None).source == "none"
    assert choose_scale(cfg.replace(scale_source="none"), lambda: depth,
                        lambda: height).source == "none"
    with pytest.raises(InputError, match="depth"):
        choose_scale(PosesConfig(scale_source="depth"), lambda: None, lambda: None)


def test_config_validation_and_presets():
    with pytest.raises(InputError, match="matcher"):
        PosesConfig(matcher="vocab")
    with pytest.raises(InputError, match="camera height"):
        PosesConfig(scale_source="camera-height")
    with pytest.raises(InputError):
        PosesConfig(scale=-1.0)
    assert preset("colmap-defaults").abs_pose_min_inliers == 30
    with pytest.raises(InputError, match="unknown poses preset"):
        preset("nope")


def test_pose_errors_align_by_sim3_and_refuse_degenerate_sets():
    from clr3d_core.eval.poses_bench import pose_errors

    rng = np.random.default_rng(6)
    truth = {}
    for i in range(8):
        eye = rng.uniform(-2, 2, 3)
        truth[f"f{i}"] = look_at(eye, eye + rng.normal(size=3))
    sim = Sim3(3.0, _random_rotation(rng), rng.normal(size=3))
    estimated = {k: sim.apply_pose(c) for k, c in truth.items()}
    err = pose_errors(estimated, truth)
    assert err["compared"] == 8
    assert err["position_err_median_m"] < 1e-6 and err["rotation_err_median_deg"] < 1e-4
    assert err["sim3_scale"] == pytest.approx(1 / 3.0, abs=1e-4)
    # cameras turning at one point: no Sim(3) from their centres
    eye = np.array([0.0, 0.0, 1.5])
    spin = {f"s{i}": look_at(eye, eye + [np.cos(i), np.sin(i), 0.0]) for i in range(5)}
    bad = pose_errors(spin, spin)
    assert bad["position_err_median_m"] is None and "not possible" in bad["alignment"]
