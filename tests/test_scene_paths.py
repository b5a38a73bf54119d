"""Paths inside scene files, and JSON reading with useful errors."""

from __future__ import annotations

import os

import pytest

from clr3d_core.errors import SceneError
from clr3d_core.scene.jsonfile import get_float, get_int, read_json
from clr3d_core.scene.paths import find_with_suffix, relative_posix, resolve_in_root


@pytest.mark.parametrize("bad, message", [
    ("../../etc/passwd", "leaves the scene folder"),
    ("images/../../x.png", "leaves the scene folder"),
    ("/etc/passwd", "absolute"),
    ("C:\\Windows\\x.png", "absolute"),
    ("\\\\server\\share\\x.png", "absolute"),
    ("~/x.png", "absolute"),
    ("", "non-empty"),
])
def test_bad_paths_are_refused_naming_the_source(tmp_path, bad, message):
    with pytest.raises(SceneError, match=message) as err:
        resolve_in_root(bad, tmp_path, tmp_path / "transforms.json", "frames[0].file_path")
    assert "transforms.json" in str(err.value)


def test_symlink_out_of_the_folder_is_refused(tmp_path):
    root, outside = tmp_path / "root", tmp_path / "outside"
    root.mkdir()
    outside.mkdir()
    (outside / "a.png").write_bytes(b"x")
    os.symlink(outside, root / "images")
    with pytest.raises(SceneError, match="leaves the scene folder"):
        resolve_in_root("images/a.png", root, root / "t.json")


def test_good_paths_and_suffix_search(tmp_path):
    (tmp_path / "train").mkdir()
    (tmp_path / "train" / "r_0.png").write_bytes(b"x")
    p = resolve_in_root("./train\\r_0", tmp_path, tmp_path / "t.json")
    assert p == (tmp_path / "train" / "r_0").resolve()
    assert find_with_suffix(p).name == "r_0.png"
    assert find_with_suffix(tmp_path / "train" / "r_9").name == "r_9"  # left for "not found"
    assert relative_posix(find_with_suffix(p), tmp_path) == "train/r_0.png"


def test_malformed_json_gives_line_and_column(tmp_path):
    path = tmp_path / "t.json"
    path.write_text('{\n  "a": 1,\n  "b": [1, 2,, 3]\n}\n')
    with pytest.raises(SceneError, match=r"t.json: malformed JSON at line 3, column 14"):
        read_json(path)
    path.write_bytes(b'{"a": "\xff"}')
    with pytest.raises(SceneError, match="not a UTF-8"):
        read_json(path)
    with pytest.raises(SceneError, match="file not found"):
        read_json(tmp_path / "missing.json")


def test_typed_fields(tmp_path):
    p = tmp_path / "x.json"
    obj = {"a": 2.0, "b": 2.5, "c": "3", "d": True, "e": float("nan")}
    assert get_int(obj, "a", p) == 2 and get_int(obj, "z", p, default=-1) == -1
    with pytest.raises(SceneError, match="frames\\[1\\].b must be an integer"):
        get_int(obj, "b", p, "frames[1]")
    for key in ("c", "d"):
        with pytest.raises(SceneError, match="must be a number"):
            get_float(obj, key, p)
    with pytest.raises(SceneError, match="finite"):
        get_float(obj, "e", p)
    with pytest.raises(SceneError, match="z is missing"):
        get_float(obj, "z", p)


def test_vqa_view_linking_out_of_the_folder_is_refused(tmp_path, rgb_png):
    from clr3d_core.scene import load_scene

    root = tmp_path / "vqa"
    root.mkdir()
    outside = rgb_png(tmp_path / "secret.png")
    os.symlink(outside, root / "0.png")
    (root / "0.json").write_text('{"pose": [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]}')
    with pytest.raises(SceneError, match="outside the scene folder"):
        load_scene(root)
