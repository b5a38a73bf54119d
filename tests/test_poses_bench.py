"""``clr3d bench poses``: what it refuses, and the pose-less copy it builds for the question
comparison (images, depth and semantic maps, no poses)."""

from __future__ import annotations

import json

import numpy as np

from clr3d_core.scene import load_scene

from poses_scene import write_room


def test_bench_needs_one_scene_source(tmp_path, capsys):
    from clr3d_core.cli.main import main

    assert main(["bench", "poses"]) == 2
    assert "--generate" in capsys.readouterr().err
    room = tmp_path / "posed"
    write_room(room, n=4, size=32, posed=True)
    assert main(["bench", "poses", str(room), "--generate", "0"]) == 2
    assert main(["bench", "poses", str(room), "--flat"]) == 2
    assert "--flat only applies to --generate" in capsys.readouterr().err
    # --eval needs the questions; checked before any pose is estimated
    assert main(["bench", "poses", str(room), "--eval", "semantic"]) == 2
    assert "questions.json" in capsys.readouterr().err
    assert sorted(p.name for p in room.iterdir()) == ["depth", "images", "transforms.json"]


def test_strip_poses_keeps_images_depth_and_semantic_maps(tmp_path):
    from clr3d_core.eval.poses_bench import strip_poses
    from clr3d_core.scene.images import ids_to_png16
    from clr3d_core.scene.transforms import write_transforms_json
    from clr3d_core.storage import write_json, write_png
    import dataclasses

    room = tmp_path / "posed"
    write_room(room, n=3, size=32, posed=True)
    scene = load_scene(room)
    frames = []
    for f in scene.frames:
        sem = room / "semantic" / f"{f.index:05d}.png"
        write_png(sem, ids_to_png16(np.full((32, 32), 5, np.int32)))
        frames.append(dataclasses.replace(f, semantic_path=sem))
    write_transforms_json(room / "transforms.json", frames, room, overwrite=True)
    write_json(room / "semantic.json", {"5": "wall"})
    out = tmp_path / "copy"
    strip_poses(load_scene(room), out, depth=True, intrinsics=True, semantic=True)
    copy = load_scene(out)
    assert copy.layout == "images" and not copy.has_poses and len(copy.frames) == 3
    assert sorted(p.name for p in (out / "semantic").iterdir()) == [
        "00000.png", "00001.png", "00002.png"]
    assert json.loads((out / "semantic.json").read_text()) == {"5": "wall"}
    assert copy.frames[0].intrinsics == scene.frames[0].intrinsics
    bare = tmp_path / "bare"
    strip_poses(load_scene(room), bare, depth=False, intrinsics=False, semantic=False)
    assert sorted(p.name for p in bare.iterdir()) == ["images"]


def test_mapping_time_budget_option(tmp_path, capsys):
    import argparse

    from clr3d_core.cli.cmd_poses import add_poses_options, config_from_args
    from clr3d_core.cli.main import main
    from clr3d_core.poses import PosesConfig

    p = argparse.ArgumentParser()
    add_poses_options(p)
    default = PosesConfig().max_mapping_seconds
    assert default > 0 and config_from_args(p.parse_args([])).max_mapping_seconds == default
    assert config_from_args(p.parse_args(["--max-mapping-seconds", "0"])).max_mapping_seconds == 0
    assert config_from_args(p.parse_args([])).align_walls
    assert not config_from_args(p.parse_args(["--no-align-walls"])).align_walls
    room = tmp_path / "room"
    write_room(room, n=4, size=32)
    assert main(["poses", str(room), "--max-mapping-seconds", "-1"]) == 2
    assert "--max-mapping-seconds" in capsys.readouterr().err
    assert not (room / "transforms.json").exists()


def test_generated_rooms_differ_only_by_the_surface_detail(tmp_path, monkeypatch):
    """``--generate`` builds the benchmark room through the generator; with detail its images
    change and nothing else does (depth, ids, poses)."""
    from PIL import Image

    from clr3d_core.eval import poses_bench

    monkeypatch.setattr(poses_bench, "GENERATED_VIEWS", 3)  # the real bench uses 100 at 256 px
    monkeypatch.setattr(poses_bench, "GENERATED_SIZE", "64x64")
    flat = load_scene(poses_bench.generate_room(5, tmp_path / "flat", detail=False))
    detailed = load_scene(poses_bench.generate_room(5, tmp_path / "detailed", detail=True))
    assert len(flat.frames) == len(detailed.frames) == 3
    for a, b in zip(flat.frames, detailed.frames):
        np.testing.assert_array_equal(a.c2w, b.c2w)
        assert a.depth_path.read_bytes() == b.depth_path.read_bytes()
        assert a.semantic_path.read_bytes() == b.semantic_path.read_bytes()
        assert np.any(np.asarray(Image.open(a.image_path)) != np.asarray(Image.open(b.image_path)))
