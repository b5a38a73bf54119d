"""Opt-in surface detail of the generator's ray caster, and structure from motion on it.

The default render must stay byte-identical (shipped models and other tests depend on it); the
detail changes colour only when asked for, deterministically, as a function of the surface
point; and a small detailed room registers where the same flat room gives no model at all.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pytest

from clr3d_core.datagen.raycast import (DETAIL_MIN_PIXELS, DETAIL_WAVELENGTHS_M, RaycastRenderer,
                                        ShadingConfig, surface_detail)
from clr3d_core.errors import InputError, SceneError
from clr3d_core.scene.structures import Intrinsics

from conftest import look_at
from poses_scene import camera_path
from test_datagen_capture import make_box_room

K48 = Intrinsics(24.0, 24.0, 23.5, 23.5, 48, 48)
K128 = Intrinsics(64.0, 64.0, 63.5, 63.5, 128, 128)  # pixels fine enough for the detail to show
VIEWS = (((2.0, 1.5, 1.5), (0.8, 0.7, 0.4)), ((1.0, 2.5, 1.2), (3.2, 2.0, 0.6)))
# sha256 of the colour of VIEWS rendered with the default shading, taken before surface detail
# existed: the default output must not change
GOLDEN = ("9943a1359ffbd73e4237dcc98988cae2ed16c52a3c6c7cb6d9a26599954b5e21",
          "2a7ed3541779762a61a74234fce256deb3ce1dbc91cbd803e7382baa76f555e0")


@pytest.fixture(scope="module")
def box_room():
    return make_box_room()


def _views(room, shading: ShadingConfig, k: Intrinsics = K48):
    r = RaycastRenderer(room.mesh, room.face_ids, shading)
    return [r.render(look_at(np.array(e), np.array(t)), k) for e, t in VIEWS]


def test_default_render_is_byte_identical(box_room):
    default = _views(box_room, ShadingConfig())
    assert tuple(hashlib.sha256(v.color.tobytes()).hexdigest() for v in default) == GOLDEN
    # detail 0 is off whatever the seed
    off = _views(box_room, ShadingConfig(surface_detail=0.0, surface_detail_seed=7))
    for a, b in zip(default, off):
        assert a.color.tobytes() == b.color.tobytes()


def test_detail_changes_colour_only_and_is_deterministic(box_room):
    flat = _views(box_room, ShadingConfig(), K128)
    detailed = _views(box_room, ShadingConfig(surface_detail=0.3, surface_detail_seed=1), K128)
    again = _views(box_room, ShadingConfig(surface_detail=0.3, surface_detail_seed=1), K128)
    other_seed = _views(box_room, ShadingConfig(surface_detail=0.3, surface_detail_seed=2),
                        K128)
    for f, d, a, o in zip(flat, detailed, again, other_seed):
        np.testing.assert_array_equal(f.depth, d.depth)
        np.testing.assert_array_equal(f.ids, d.ids)
        assert d.color.tobytes() == a.color.tobytes()
        changed = np.any(f.color != d.color, axis=-1)
        assert changed.mean() > 0.5  # most pixels get some detail
        assert not np.any(changed & (f.ids == 0) & (f.depth == 0))  # never the background
        ratio = d.color.astype(float).mean(-1) / np.maximum(f.color.astype(float).mean(-1), 1)
        assert np.all(np.abs(ratio[f.color.mean(-1) > 40] - 1) < 0.3 + 0.05)  # 1 +- detail
        assert np.any(d.color != o.color)
        # fine texture: neighbouring pixels now differ where the flat render was uniform
        grad_flat = np.abs(np.diff(f.color.astype(float).mean(-1), axis=1)).mean()
        grad_detail = np.abs(np.diff(d.color.astype(float).mean(-1), axis=1)).mean()
        assert grad_detail > 1.5 * grad_flat


def test_detail_is_a_function_of_the_surface_point():
    rng = np.random.default_rng(0)
    points = rng.uniform(-2, 5, (500, 3))
    ids = rng.integers(0, 4, 500)
    fine = np.full(500, 1e-4)
    n = surface_detail(points, fine, ids, seed=3)
    assert np.all(np.abs(n) <= 1) and n.std() > 0.2
    perm = rng.permutation(500)
    np.testing.assert_array_equal(surface_detail(points[perm], fine, ids[perm], seed=3), n[perm])
    # each instance has its own pattern at the same point
    assert np.abs(surface_detail(points, fine, ids + 1, seed=3) - n).mean() > 0.1
    # octaves finer than DETAIL_MIN_PIXELS pixels are faded out: a pixel larger than half the
    # coarsest wavelength sees no detail at all (anti-aliasing)
    coarse = np.full(500, DETAIL_WAVELENGTHS_M[0] / DETAIL_MIN_PIXELS)
    np.testing.assert_array_equal(surface_detail(points, coarse, ids, seed=3), 0.0)


def test_detail_amount_is_validated_and_the_cli_flag_checks_it(tmp_path, capsys):
    from clr3d_core.cli.main import main

    with pytest.raises(InputError, match="surface_detail"):
        ShadingConfig(surface_detail=1.5)
    out = tmp_path / "scene"
    assert main(["generate", str(out), "--surface-detail", "2", "--views", "1"]) == 2
    assert "surface_detail" in capsys.readouterr().err and not out.exists()


def test_cli_flag_builds_the_detailed_shading():
    import argparse

    from clr3d_core.cli.cmd_generate import (DEFAULT_SURFACE_DETAIL, add_scene_arguments,
                                             scene_config)

    p = argparse.ArgumentParser()
    add_scene_arguments(p, "views")
    assert scene_config(p.parse_args([])).shading == ShadingConfig()
    cfg = scene_config(p.parse_args(["--surface-detail", "--seed", "4"]))
    assert cfg.shading.surface_detail == DEFAULT_SURFACE_DETAIL
    assert cfg.shading.surface_detail_seed == 4
    assert scene_config(p.parse_args(["--surface-detail", "0.5"])).shading.surface_detail == 0.5


def _write_box_room(root: Path, room, detail: float, n: int = 24, size: int = 96) -> dict:
    """An images-only folder (images, depth and instance maps beside them, stated intrinsics)
    of ``n`` views of the box room on a 0.6 m circle; returns image name -> true c2w."""
    from clr3d_core.scene.images import depth_to_png16, ids_to_png16
    from clr3d_core.storage import write_json, write_png

    k = Intrinsics(size / 2, size / 2, (size - 1) / 2, (size - 1) / 2, size, size)
    r = RaycastRenderer(room.mesh, room.face_ids,
                        ShadingConfig(surface_detail=detail, surface_detail_seed=3))
    truth = {}
    for i, c2w in enumerate(camera_path(n)):
        c2w = c2w.copy()
        c2w[:2, 3] += (2.0, 1.5)  # the circle's centre in the middle of the 4 m x 3 m room
        v = r.render(c2w, k)
        write_png(root / "images" / f"{i:05d}.png", v.color)
        write_png(root / "depth" / f"{i:05d}.png", depth_to_png16(v.depth))
        write_png(root / "semantic" / f"{i:05d}.png", ids_to_png16(v.ids))
        truth[f"images/{i:05d}.png"] = c2w
    write_json(root / "scene.json", {"intrinsics": {"fx": k.fx, "fy": k.fy, "cx": k.cx,
                                                    "cy": k.cy, "width": size, "height": size}})
    return truth


def test_a_small_detailed_room_registers_where_the_flat_one_does_not(tmp_path, box_room):
    from clr3d_core.eval.poses_bench import pose_errors
    from clr3d_core.poses import PosesConfig, estimate_poses

    cfg = PosesConfig(num_threads=1)
    flat = tmp_path / "flat"
    _write_box_room(flat, box_room, 0.0)
    with pytest.raises(SceneError, match="no model"):
        estimate_poses(flat, cfg)
    detailed = tmp_path / "detailed"
    truth = _write_box_room(detailed, box_room, 0.3)
    res = estimate_poses(detailed, cfg)
    assert res.registered >= 22 and res.scale.source == "depth"
    err = pose_errors({f.name: f.c2w for f in res.frames}, truth)
    assert err["position_err_median_m"] < 0.1 and err["rotation_err_median_deg"] < 4.0
    assert abs(err["sim3_scale"] - 1.0) < 0.03
    # the instance maps beside the images are linked in the written transforms.json
    from clr3d_core.scene import load_scene

    frames = load_scene(detailed).frames
    assert all(f.semantic_path == detailed / "semantic" / Path(f.name).name for f in frames)


@pytest.mark.parametrize("turn_deg", [0.0, 17.0, 46.4, 80.0])
def test_wall_yaw_finds_the_turn_of_a_rooms_walls(turn_deg):
    from clr3d_core.poses.align import wall_yaw, yaw_rotation

    rng = np.random.default_rng(1)
    t = rng.uniform(0, 1, 300)
    walls = np.concatenate([np.stack([4 * t, 0 * t], 1), np.stack([4 * t, 0 * t + 3], 1),
                            np.stack([0 * t, 3 * t], 1), np.stack([0 * t + 4, 3 * t], 1)])
    clutter = rng.uniform(0, [4, 3], (300, 2))  # floor and furniture points
    pts = np.concatenate([walls + rng.normal(0, 0.01, walls.shape), clutter])
    turned = pts @ yaw_rotation(np.radians(turn_deg))[:2, :2].T + (5.0, -2.0)
    got = np.degrees(wall_yaw(turned))
    assert min(abs(got - turn_deg), 90 - abs(got - turn_deg)) < 0.5
    assert wall_yaw(turned[:5]) == 0.0  # too few points: no turn
