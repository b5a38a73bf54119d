"""The size prior: its lattice conversion, the shipped default and its cache key, and
`clr3d train size-prior` / `clr3d bench segment --prior` on a tiny generated dataset."""

import json
import logging

import numpy as np
import pytest

from clr3d_core.cli import main as cli
from clr3d_core.errors import InputError
from clr3d_core.segment import SizePrior
from clr3d_core.segment.prior import (PRIOR_ENV, default_prior, default_prior_key,
                                      footprint_cells, cells_extent, grown_area,
                                      vertical_extent)
from segment_scenes import box_shell


def _measured(lo, hi, cell):
    """(area m², long side m, height m) of a box shell voxelised on a lattice of ``cell``."""
    pts = box_shell(lo, hi, vs=cell)
    cells = footprint_cells(pts, cell)
    return len(cells) * cell * cell, cells_extent(cells, cell), vertical_extent(pts, cell)


def _prior_of(boxes, cell):
    areas, sides, heights = {}, {}, {}
    for label, lo, hi in boxes:
        a, s, h = _measured(lo, hi, cell)
        areas.setdefault(label, []).append(a)
        sides.setdefault(label, []).append(s)
        heights.setdefault(label, []).append(h)
    return SizePrior.from_instances(areas, "boxes", fallback=SizePrior({}, {}), extents=sides,
                                    heights=heights, voxel=cell)


BOXES = [("table", (0, 0, 0), (1.6, 0.8, 0.72)), ("table", (0, 0, 0), (1.2, 0.8, 0.76)),
         ("book", (0, 0, 0), (0.24, 0.16, 0.3)), ("book", (0, 0, 0), (0.2, 0.16, 0.24))]


def test_a_prior_learnt_at_4cm_converts_to_what_2_5cm_would_measure():
    at4 = _prior_of(BOXES, 0.04)
    at25 = _prior_of(BOXES, 0.025)
    conv = at4.at_voxel(0.025)
    assert conv.voxel == 0.025 and at4.voxel == 0.04
    for label in ("table", "book"):
        # without conversion a 4 cm prior overstates 2.5 cm footprints (books by > 15 %)
        assert at4.median[label] > at25.median[label]
        for field in ("median", "largest", "smallest"):
            got, want = getattr(conv, field)[label], getattr(at25, field)[label]
            assert got == pytest.approx(want, rel=0.08), (label, field)
        for field in ("longest", "side", "tallest"):
            got, want = getattr(conv, field)[label], getattr(at25, field)[label]
            assert got == pytest.approx(want, abs=0.026), (label, field)
    assert at4.median["book"] / at25.median["book"] > 1.15
    # and back again; counts and spread are not sizes
    back = conv.at_voxel(0.04)
    assert back.median["table"] == pytest.approx(at4.median["table"], rel=1e-3)
    assert back.counts == at4.counts and back.spread == at4.spread


def test_conversion_leaves_a_prior_without_lattice_or_on_its_own_lattice_alone():
    typical = SizePrior.typical()
    assert typical.voxel is None and typical.at_voxel(0.025) is typical
    at4 = _prior_of(BOXES, 0.04)
    assert at4.at_voxel(0.04) is at4
    with pytest.raises(InputError):
        at4.at_voxel(0.0)


def test_grown_area_shrinks_with_a_negative_ring():
    assert grown_area(0.5, 1.0, -0.01) == pytest.approx(0.98 * 0.48)
    assert grown_area(0.5, 1.0, 0.0) == 0.5
    # never below a quarter of each side
    assert grown_area(0.01, 0.1, -1.0) == pytest.approx(0.025 * 0.025)


def test_the_lattice_survives_a_round_trip_and_is_validated(tmp_path):
    at4 = _prior_of(BOXES, 0.04)
    again = SizePrior.from_dict(json.loads(json.dumps(at4.to_dict())))
    assert again == at4
    bad = {**at4.to_dict(), "voxel": -0.04}
    with pytest.raises(InputError):
        SizePrior.from_dict(bad)
    old = {k: v for k, v in at4.to_dict().items() if k != "voxel"}
    assert SizePrior.from_dict(old).voxel is None


def test_default_prior_is_the_shipped_file_else_typical_with_a_log_line(tmp_path, monkeypatch,
                                                                       caplog):
    missing = tmp_path / "none.json"
    monkeypatch.setenv(PRIOR_ENV, str(missing))
    with caplog.at_level(logging.INFO, logger="clr3d_core.segment.prior"):
        assert default_prior() == SizePrior.typical()
    assert "typical" in caplog.text and str(missing) in caplog.text
    assert default_prior_key() == {}
    path = tmp_path / "prior.json"
    at4 = _prior_of(BOXES, 0.04)
    path.write_text(json.dumps({**at4.to_dict(), "training": {"scenes": 0}}))
    monkeypatch.setenv(PRIOR_ENV, str(path))
    assert default_prior() == at4
    key = default_prior_key()["size_prior"]
    path.write_text(json.dumps(_prior_of(BOXES[:2], 0.04).to_dict()))
    assert default_prior_key()["size_prior"] != key
    path.write_text("{not json")
    with pytest.raises(InputError, match="prior.json"):
        default_prior()


def test_the_prepared_cache_key_follows_the_shipped_prior(tmp_path, monkeypatch):
    from clr3d_core.prepare.store import current_key

    monkeypatch.setenv(PRIOR_ENV, str(tmp_path / "none.json"))
    plain = current_key(tmp_path, "semantic", "default")
    assert "size_prior" not in plain
    path = tmp_path / "prior.json"
    path.write_text(json.dumps(_prior_of(BOXES, 0.04).to_dict()))
    monkeypatch.setenv(PRIOR_ENV, str(path))
    one = current_key(tmp_path, "semantic", "default")
    path.write_text(json.dumps(_prior_of(BOXES[:2], 0.04).to_dict()))
    two = current_key(tmp_path, "semantic", "default")
    assert one != plain and one != two and one["size_prior"] != two["size_prior"]


# --- the training command and the bench on a tiny dataset -----------------------------------

@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    """A dataset of two tiny generated single rooms: train s0, test s1."""
    root = tmp_path_factory.mktemp("prior_ds")
    for k, seed in enumerate((5, 6)):
        rc = cli.main(["generate", str(root / "scenes" / f"s{k}"), "--level", "single-room",
                       "--seed", str(seed), "--views", "4", "--size", "32x24",
                       "--no-questions"])
        assert rc == 0
    (root / "splits.json").write_text(json.dumps({"train": ["s0"], "val": [], "test": ["s1"]}))
    return root


def _run(capsys, *args):
    rc = cli.main(list(args))
    return rc, capsys.readouterr().out


def test_train_size_prior_learns_from_the_training_split_and_records_how(dataset, tmp_path,
                                                                        capsys):
    from clr3d_core.scene import load_scene

    out = tmp_path / "prior.json"
    rc, text = _run(capsys, "train", "size-prior", str(dataset), "--voxel", "0.06",
                    "--out", str(out), "--json")
    assert rc == 0
    r = json.loads(text)
    assert r["what"] == "size-prior" and r["scenes"] == 1 and r["splits"] == ["train"]
    saved = json.loads(out.read_text())
    t = saved["training"]
    assert t["voxel"] == 0.06 and t["datasets"] == [str(dataset)] and t["scenes"] == 1
    assert t["command"].startswith("clr3d train size-prior ") and "--voxel 0.06" in t["command"]
    prior = SizePrior.load(out)
    assert prior.voxel == 0.06 and prior.tallest and prior.side
    # measured on the training scene only: its labels, one count per measured instance
    train_gt = load_scene(dataset / "scenes" / "s0").ground_truth
    counts = {}
    for o in train_gt.objects:
        counts[o.label] = counts.get(o.label, 0) + 1
    assert set(prior.counts) <= set(counts)
    assert all(prior.counts[k] <= counts[k] for k in prior.counts)
    assert sum(prior.counts.values()) >= len(train_gt.objects) // 2
    # the same numbers the bench learns
    from clr3d_core.eval.segment_bench import learn_prior

    assert learn_prior([dataset / "scenes" / "s0"], 1, 0.06).median == prior.median
    # never overwritten unless asked
    rc, _ = _run(capsys, "train", "size-prior", str(dataset), "--voxel", "0.06", "--out",
                 str(out))
    assert rc == 2
    rc, _ = _run(capsys, "train", "size-prior", str(dataset), "--voxel", "0.06", "--out",
                 str(out), "--force", "--json")
    assert rc == 0
    rc, _ = _run(capsys, "train", "size-prior", str(dataset), "--out", str(tmp_path / "p.pt"))
    assert rc == 2


def test_train_size_prior_refuses_a_dataset_holding_a_held_out_scene(dataset, tmp_path, capsys):
    held = tmp_path / "held"
    (held / "scenes").mkdir(parents=True)
    (held / "splits.json").write_text(json.dumps({"train": [], "test": ["s1"]}))
    rc, _ = _run(capsys, "train", "size-prior", str(dataset), "--held-out", str(held),
                 "--out", str(tmp_path / "p.json"))
    assert rc == 2 and not (tmp_path / "p.json").exists()
    (held / "splits.json").write_text(json.dumps({"train": [], "test": ["other"]}))
    rc, _ = _run(capsys, "train", "size-prior", str(dataset), "--held-out", str(held),
                 "--voxel", "0.06", "--out", str(tmp_path / "p.json"), "--json")
    assert rc == 0


def test_bench_segment_prior_choices(dataset, tmp_path, capsys, monkeypatch):
    monkeypatch.setenv(PRIOR_ENV, str(tmp_path / "none.json"))
    base = ("bench", "segment", str(dataset), "--labels", "mesh", "--voxel", "0.06", "--json")
    rc, text = _run(capsys, *base, "--prior", "typical")
    assert rc == 0 and json.loads(text)["prior"] == "typical sizes"
    rc, text = _run(capsys, *base, "--prior", "shipped")
    assert rc == 0 and json.loads(text)["prior"] == "typical sizes"
    rc, text = _run(capsys, *base)
    learnt = json.loads(text)
    assert rc == 0 and learnt["prior"] == "1 training scenes" and learnt["prior_spec"] == "learnt"
    path = tmp_path / "file.json"
    rc, _ = _run(capsys, "train", "size-prior", str(dataset), "--voxel", "0.06",
                 "--out", str(path), "--json")
    assert rc == 0
    monkeypatch.setenv(PRIOR_ENV, str(path))
    rc, text = _run(capsys, *base, "--prior", "shipped")
    shipped = json.loads(text)
    assert rc == 0 and shipped["prior"] == "1 training scenes"
    # the shipped file is the learnt prior here: the same figures
    assert shipped["count_acc"] == learnt["count_acc"] and shipped["ap50"] == learnt["ap50"]
    rc, _ = _run(capsys, *base, "--prior", str(tmp_path / "missing.json"))
    assert rc == 2


def test_segment_uses_the_shipped_prior_unless_told(dataset, tmp_path, capsys, monkeypatch):
    scene = dataset / "scenes" / "s1"
    path = tmp_path / "shipped.json"
    rc, _ = _run(capsys, "train", "size-prior", str(dataset), "--voxel", "0.06",
                 "--out", str(path), "--json")
    assert rc == 0
    monkeypatch.setenv(PRIOR_ENV, str(path))
    rc, text = _run(capsys, "segment", str(scene), "--labels", "mesh", "--voxel", "0.06",
                    "--force", "--json")
    assert rc == 0 and json.loads(text)["prior"] == "1 training scenes"
    monkeypatch.setenv(PRIOR_ENV, str(tmp_path / "none.json"))
    rc, text = _run(capsys, "segment", str(scene), "--labels", "mesh", "--voxel", "0.06",
                    "--force", "--json")
    assert rc == 0 and json.loads(text)["prior"] == "typical sizes"
    monkeypatch.setenv(PRIOR_ENV, str(path))
    other = tmp_path / "other.json"
    other.write_text(json.dumps({**SizePrior.typical().to_dict(), "source": "mine"}))
    rc, text = _run(capsys, "segment", str(scene), "--labels", "mesh", "--voxel", "0.06",
                    "--prior", str(other), "--force", "--json")
    assert rc == 0 and json.loads(text)["prior"] == "mine"
    assert np.isfinite(json.loads(text)["voxel_size"])
