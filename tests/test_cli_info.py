"""``clr3d info``: a good scene, and every kind of bad input (exit 2, message names the file and
the problem, nothing written into the folder)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from clr3d_core import storage
from clr3d_core.cli import main as cli_main


@pytest.fixture
def info(monkeypatch, capsys):
    """``info(*args) -> (exit code, stdout, stderr)`` of ``clr3d info ARGS`` run in-process.

    Only the info command is registered, so these tests do not depend on the other subcommands
    being importable.
    """
    monkeypatch.setattr(cli_main, "COMMAND_MODULES", ("info",))

    def run(*args: str):
        capsys.readouterr()
        rc = cli_main.main(["info", *map(str, args)])
        out, err = capsys.readouterr()
        return rc, out, err

    return run


def test_info_is_registered():
    assert "info" in cli_main.COMMAND_MODULES


def test_info_json_of_a_good_scene(info, tiny_scene, folder_snapshot, sample_ground_truth):
    from clr3d_core.scene.ground_truth import write_ground_truth

    root = tiny_scene(n=4)
    write_ground_truth(root / "scene.json", sample_ground_truth)
    (root / "questions.json").write_text("[]")
    before = folder_snapshot(root)
    rc, out, err = info(root, "--json")
    assert rc == 0, err
    r = json.loads(out)
    assert {"layout", "frames", "width", "height", "intrinsics", "pose_source", "has_depth",
            "has_semantic", "has_ground_truth", "n_objects", "n_rooms", "has_questions",
            "metric", "bounds"} <= set(r)
    assert (r["layout"], r["frames"], r["width"], r["height"]) == ("transforms", 4, 32, 32)
    assert r["intrinsics"][0]["fx"] == pytest.approx(25.6)
    assert r["has_depth"] and r["has_semantic"] and r["has_ground_truth"] and r["has_questions"]
    assert (r["n_objects"], r["n_rooms"], r["metric"]) == (2, 1, True)
    lo, hi = np.asarray(r["bounds"])
    assert np.all(lo < [-2, -2, 1.5]) and np.all(hi > [2, 2, 1.5])
    assert folder_snapshot(root) == before


def test_info_human_table(info, tmp_path, rgb_png):
    rgb_png(tmp_path / "photos" / "images" / "a.png")
    rc, out, err = info(tmp_path / "photos")
    assert rc == 0, err
    lines = out.splitlines()
    assert lines[1].split() == ["layout", "images"]
    assert any(line.split()[:2] == ["frames", "1"] for line in lines)
    assert any(line.startswith("resolution") and "32x32" in line for line in lines)
    assert any(line.startswith("poses") and line.endswith("none") for line in lines)
    assert any(line.startswith("bounds") and "no poses" in line for line in lines)
    assert any("guessed" in line for line in lines)
    # Values start in one column.
    assert len({line.index(line.split(maxsplit=1)[1]) for line in lines if line[0] != " "
                and not line.startswith("ground")}) == 1


# --------------------------------------------------------------------------------------------
# bad input: one test each


def expect_refused(info, root, folder_snapshot, *fragments):
    before = folder_snapshot(root)
    rc, out, err = info(root)
    assert rc == 2, (out, err)
    assert out == ""
    for fragment in fragments:
        assert str(fragment) in err, (fragment, err)
    assert folder_snapshot(root) == before
    assert not (root / ".clr3d").exists()
    return err


def edit_transforms(root, change):
    data = json.loads((root / "transforms.json").read_text())
    change(data)
    (root / "transforms.json").write_text(json.dumps(data, indent=2))


def test_empty_folder(info, tmp_path, folder_snapshot):
    (tmp_path / "empty").mkdir()
    expect_refused(info, tmp_path / "empty", folder_snapshot, "empty", tmp_path / "empty")


def test_missing_folder(info, tmp_path):
    rc, _, err = info(tmp_path / "nope")
    assert rc == 2 and "does not exist" in err and "nope" in err


def test_missing_image(info, tiny_scene, folder_snapshot):
    root = tiny_scene(n=3, depth=False, semantic=False)
    (root / "images" / "0001.png").unlink()
    expect_refused(info, root, folder_snapshot, "images/0001.png", "frame 1", "not found")


def test_garbage_image(info, tiny_scene, folder_snapshot):
    root = tiny_scene(n=2, depth=False, semantic=False)
    (root / "images" / "0001.png").write_bytes(b"\x00garbage" * 50)
    expect_refused(info, root, folder_snapshot, "images/0001.png", "not a readable image")


def test_truncated_png(info, tiny_scene, folder_snapshot):
    root = tiny_scene(n=2, depth=False, semantic=False)
    path = root / "images" / "0000.png"
    path.write_bytes(path.read_bytes()[:300])
    expect_refused(info, root, folder_snapshot, "images/0000.png", "truncated")


def test_image_size_differs_from_intrinsics(info, tiny_scene, rgb_png, folder_snapshot):
    root = tiny_scene(n=2, depth=False, semantic=False)
    rgb_png(root / "images" / "0001.png", width=48, height=32)
    expect_refused(info, root, folder_snapshot, "images/0001.png", "48x32",
                   "intrinsics say 32x32")


def test_depth_of_wrong_shape(info, tiny_scene, folder_snapshot):
    root = tiny_scene(n=2, semantic=False)
    storage.write_png(root / "depth" / "0001.png", np.zeros((16, 32), np.uint16))
    expect_refused(info, root, folder_snapshot, "depth/0001.png", "depth map is 32x16")


def test_npy_depth_of_wrong_shape(info, tiny_scene, folder_snapshot):
    root = tiny_scene(n=2, depth=False, semantic=False)
    np.save(root / "d.npy", np.zeros((32, 32, 3), np.float32))
    edit_transforms(root, lambda d: d["frames"][0].update(depth_file_path="d.npy"))
    expect_refused(info, root, folder_snapshot, "d.npy", "(H, W)")


def test_nan_pose(info, tiny_scene, folder_snapshot):
    root = tiny_scene(n=3, depth=False, semantic=False)
    edit_transforms(root, lambda d: d["frames"][2]["transform_matrix"][0].__setitem__(3, np.nan))
    expect_refused(info, root, folder_snapshot, "transforms.json", "frame 2: pose is not rigid",
                   "NaN")


@pytest.mark.parametrize("matrix", [
    [[2, 0, 0, 0], [0, 2, 0, 0], [0, 0, 2, 0], [0, 0, 0, 1]],      # scaled
    [[1, 0.4, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]],    # sheared
])
def test_non_rigid_pose(info, tiny_scene, folder_snapshot, matrix):
    root = tiny_scene(n=2, depth=False, semantic=False)
    edit_transforms(root, lambda d: d["frames"][1].update(transform_matrix=matrix))
    expect_refused(info, root, folder_snapshot, "transforms.json", "frame 1: pose is not rigid",
                   "scaled or sheared")


def test_duplicate_frames(info, tiny_scene, folder_snapshot):
    root = tiny_scene(n=3, depth=False, semantic=False)
    edit_transforms(root, lambda d: d["frames"][2].update(file_path="images/0000.png"))
    expect_refused(info, root, folder_snapshot, "transforms.json", "duplicate frame",
                   "images/0000.png")


@pytest.mark.parametrize("bad", ["../../etc/passwd", "/etc/passwd"])
def test_path_leaving_the_folder(info, tiny_scene, folder_snapshot, bad):
    root = tiny_scene(n=2, depth=False, semantic=False)
    edit_transforms(root, lambda d: d["frames"][1].update(file_path=bad))
    err = expect_refused(info, root, folder_snapshot, "transforms.json", "frames[1].file_path",
                         bad)
    assert ("leaves the scene folder" in err) if bad.startswith("..") else ("absolute" in err)


def test_malformed_json(info, tiny_scene, folder_snapshot):
    root = tiny_scene(n=2, depth=False, semantic=False)
    text = (root / "transforms.json").read_text().splitlines()
    text[3] = text[3].rstrip(",")  # drop a comma on line 4
    (root / "transforms.json").write_text("\n".join(text))
    expect_refused(info, root, folder_snapshot, "transforms.json", "malformed JSON", "line 5",
                   "column")
