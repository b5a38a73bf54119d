"""Atomic writes keep the previous result until the new one is complete."""

import json
import os

import numpy as np
import pytest

from clr3d_core import storage
from clr3d_core.errors import OutputExistsError


def test_write_json_replaces_atomically(tmp_path):
    path = tmp_path / "a" / "b.json"
    storage.write_json(path, {"v": 1})
    storage.write_json(path, {"v": 2})
    assert json.loads(path.read_text()) == {"v": 2}
    assert [p.name for p in path.parent.iterdir()] == ["b.json"]


def test_write_npz_roundtrip_without_pickle(tmp_path):
    path = tmp_path / "x.npz"
    storage.write_npz(path, a=np.arange(5))
    with np.load(path, allow_pickle=False) as data:
        assert data["a"].tolist() == [0, 1, 2, 3, 4]


def test_write_npz_stores_uncompressed_when_asked(tmp_path):
    import zipfile

    for compress, kind in ((True, zipfile.ZIP_DEFLATED), (False, zipfile.ZIP_STORED)):
        path = tmp_path / f"{compress}.npz"
        storage.write_npz(path, compress=compress, a=np.zeros(1000, np.float32))
        with zipfile.ZipFile(path) as z:
            assert [i.compress_type for i in z.infolist()] == [kind]
        with np.load(path, allow_pickle=False) as data:
            assert data["a"].shape == (1000,) and not data["a"].any()


def test_atomic_folder_refuses_existing_and_keeps_it(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("old")
    with pytest.raises(OutputExistsError) as exc:
        with storage.atomic_folder(out):
            pass
    assert str(out) in str(exc.value)
    assert (out / "keep.txt").read_text() == "old"


def test_atomic_folder_failure_leaves_nothing(tmp_path):
    out = tmp_path / "out"
    with pytest.raises(RuntimeError):
        with storage.atomic_folder(out) as tmp:
            (tmp / "half.txt").write_text("partial")
            raise RuntimeError("interrupted")
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []


def test_atomic_folder_overwrite_replaces_only_at_the_end(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "old.txt").write_text("old")
    with storage.atomic_folder(out, overwrite=True) as tmp:
        assert (out / "old.txt").exists()  # the old result stays until the new one is whole
        (tmp / "new.txt").write_text("new")
    assert sorted(p.name for p in out.iterdir()) == ["new.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_written_files_and_folders_get_ordinary_permissions(tmp_path):
    import os
    import stat

    mask = os.umask(0o022)
    try:
        storage.write_text(tmp_path / "f.txt", "x")
        with storage.atomic_folder(tmp_path / "d") as tmp:
            (tmp / "inner.txt").write_text("y")
    finally:
        os.umask(mask)
    assert stat.S_IMODE((tmp_path / "f.txt").stat().st_mode) == 0o644
    assert stat.S_IMODE((tmp_path / "d").stat().st_mode) == 0o755


def test_a_file_digest_names_the_content_not_the_copy(tmp_path):
    a, b = tmp_path / "a.bin", tmp_path / "b.bin"
    a.write_bytes(b"weights")
    b.write_bytes(b"weights")
    os.utime(b, ns=(1, 1))
    assert storage.file_digest(a) == storage.file_digest(b) and len(storage.file_digest(a)) == 16
    b.write_bytes(b"weightz")
    assert storage.file_digest(a) != storage.file_digest(b)
