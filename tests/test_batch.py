"""``clr3d batch``: every scene of a tiny dataset, in process and on a local Ray with 2 workers.

The dataset has 3 generated scenes (6 views at 48x48 px); fits are one step on 15 cm voxels.
One scene is corrupt (a truncated image): it must be listed as failed while the others finish.
Ray tests are skipped when Ray is not installed.
"""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from batch_dataset import TINY, copy_dataset, corrupt, eval_rows, field_arrays, generate, \
    scene_dirs
from clr3d_core.batch import (BatchConfig, ExecutorConfig, dataset_scenes, evaluate_scene,
                              run_batch)
from clr3d_core.batch.tasks import fit_state, run_fit
from clr3d_core.errors import Cancelled, InputError, SceneError
from clr3d_core.jobs import CancelToken

IN_PROCESS = ExecutorConfig(use_ray=False, threads=1)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    """The pristine 3-scene dataset (copy it before running anything on it)."""
    return generate(tmp_path_factory.mktemp("batch") / "dataset")


@pytest.fixture(scope="module")
def corrupt_dataset(dataset, tmp_path_factory):
    root = copy_dataset(dataset, tmp_path_factory.mktemp("batch") / "corrupt")
    corrupt(scene_dirs(root)[1])
    return root


@pytest.fixture(scope="module")
def in_process(corrupt_dataset, tmp_path_factory):
    """Every stage run in process on a copy of the corrupt dataset: (root, result)."""
    root = copy_dataset(corrupt_dataset, tmp_path_factory.mktemp("batch") / "in_process")
    return root, run_batch(root, TINY, IN_PROCESS)


def _cancel_after_first(cancel: CancelToken):
    def progress(done, total, message=""):
        if done >= 1:
            cancel.cancel()
    return progress


# --- the dataset and the config -----------------------------------------------------------------

def test_dataset_scenes_are_sorted_and_filtered_by_split(tmp_path):
    for name in ("b", "a", ".hidden"):
        (tmp_path / "scenes" / name).mkdir(parents=True)
    (tmp_path / "splits.json").write_text(json.dumps({"train": ["b"], "val": [], "test": []}))
    assert [p.name for p in dataset_scenes(tmp_path)] == ["a", "b"]
    assert [p.name for p in dataset_scenes(tmp_path, "train")] == ["b"]
    with pytest.raises(InputError, match="no scene of split 'val'"):
        dataset_scenes(tmp_path, "val")
    with pytest.raises(InputError, match="no split 'dev'"):
        dataset_scenes(tmp_path, "dev")
    with pytest.raises(InputError, match="not a dataset folder"):
        dataset_scenes(tmp_path / "missing")


def test_configs_refuse_bad_values():
    with pytest.raises(InputError, match="unknown stage"):
        BatchConfig(stage="train")
    with pytest.raises(InputError, match="holdout"):
        BatchConfig(holdout=1)
    with pytest.raises(InputError, match="--jobs"):
        ExecutorConfig(jobs=0)
    with pytest.raises(InputError, match="unknown parser 'nope'"):
        run_batch("/nonexistent", BatchConfig(parser="nope"))
    assert BatchConfig(stage="prepare").stages == ("fit", "prepare")
    assert BatchConfig(stage="all").stages == BatchConfig(stage="eval").stages


def test_fit_state_follows_the_checkpoint(dataset, tmp_path):
    from clr3d_core.scene import load_scene

    scene = load_scene(shutil.copytree(scene_dirs(dataset)[0], tmp_path / "scene"))
    assert fit_state(scene, TINY) == "missing"
    run_fit(scene, TINY)
    assert fit_state(scene, TINY) == "current"
    assert fit_state(scene, TINY.replace(iterations=3)) == "partial"  # more steps: resume
    other = TINY.replace(voxel_size=0.2)
    assert fit_state(scene, other) == "other"
    with pytest.raises(SceneError, match="--force"):
        run_fit(scene, other)
    assert run_fit(scene, other.replace(force=True))["resumed_from"] is None
    assert fit_state(scene, other) == "current"


# --- in process ----------------------------------------------------------------------------------

def test_in_process_run_lists_the_corrupt_scene_and_evaluates_the_others(in_process):
    root, result = in_process
    r = result.to_dict()
    assert (r["scenes"], r["done"], r["skipped"], r["executor"]) == (3, 2, 0, "sequential")
    [failed] = r["failed"]
    bad = scene_dirs(root)[1]
    assert failed["scene"] == bad.name and "0000" in failed["error"]  # names the image
    assert r["seconds"] > 0
    ev = r["evaluation"]
    assert ev["missing"] == [bad.name] and ev["scenes"] == 2
    # the merged accuracy is what the per-scene answers give
    rows = [row for s in scene_dirs(root) if s != bad
            for row in evaluate_scene(s, "semantic", "grammar")]
    assert ev["questions"] == len(rows) > 0
    right = np.mean([row.predicted == row.answer for row in rows]) * 100
    assert ev["accuracy"]["overall"] == pytest.approx(right, abs=1e-3)
    assert json.loads(result.report.read_text())["done"] == 2


def test_a_second_run_skips_the_finished_scenes(in_process, folder_snapshot):
    root, _ = in_process
    good = [s for i, s in enumerate(scene_dirs(root)) if i != 1]
    before = {s.name: folder_snapshot(s / ".clr3d") for s in good}
    r = run_batch(root, TINY, IN_PROCESS).to_dict()
    assert (r["done"], r["skipped"], len(r["failed"])) == (0, 2, 1)
    assert {s.name: folder_snapshot(s / ".clr3d") for s in good} == before  # nothing rewritten
    assert all(o["stages"] == {"fit": "skipped", "prepare": "skipped", "eval": "skipped"}
               for o in r["per_scene"] if o["status"] == "skipped")


def test_an_interrupted_run_resumes_where_it_stopped(dataset, tmp_path):
    root = copy_dataset(dataset, tmp_path / "ds")
    cfg = TINY.replace(stage="fit")
    cancel = CancelToken()
    with pytest.raises(Cancelled):
        run_batch(root, cfg, IN_PROCESS, progress=_cancel_after_first(cancel), cancel=cancel)
    fitted = [s for s in scene_dirs(root) if (s / ".clr3d" / "field" / "field.npz").is_file()]
    assert len(fitted) == 1
    r = run_batch(root, cfg, IN_PROCESS).to_dict()
    assert (r["done"], r["skipped"], r["failed"]) == (2, 1, [])
    assert [o["scene"] for o in r["per_scene"] if o["status"] == "skipped"] == [fitted[0].name]


def test_cli_batch_json_on_a_folder_of_scene_folders(dataset, tmp_path, capsys):
    from clr3d_core.cli.main import main

    folder = tmp_path / "scenes"
    shutil.copytree(scene_dirs(dataset)[2], folder / "one")
    args = ["batch", str(folder), "--stage", "fit", "--jobs", "1", "--threads", "1",
            "--iterations", "1", "--voxel", "0.15", "--json"]
    assert main(args) == 0
    r = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert {"scenes", "done", "skipped", "failed", "seconds"} <= set(r)
    assert (r["scenes"], r["done"], r["skipped"], r["failed"]) == (1, 1, 0, [])
    assert main(args) == 0
    r = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert (r["done"], r["skipped"]) == (0, 1)
    assert main(["batch", str(tmp_path / "nothing"), "--jobs", "1"]) == 2


# --- on a local Ray with 2 workers ---------------------------------------------------------------

@pytest.fixture(scope="module")
def ray_local():
    ray = pytest.importorskip("ray")
    started = not ray.is_initialized()
    if started:
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    if started:
        ray.shutdown()


RAY = ExecutorConfig(jobs=2, threads=1, use_ray=True)


def test_ray_gives_the_in_process_outputs_and_lists_the_corrupt_scene(
        ray_local, in_process, corrupt_dataset, tmp_path):
    seq_root, seq = in_process
    root = copy_dataset(corrupt_dataset, tmp_path / "ray")
    r = run_batch(root, TINY, RAY).to_dict()
    assert (r["executor"], r["jobs"], r["threads"]) == ("ray", 2, 1)
    assert (r["done"], r["skipped"]) == (2, 0)
    assert [f["scene"] for f in r["failed"]] == [f["scene"] for f in seq.to_dict()["failed"]]
    ev, seq_ev = r["evaluation"], seq.to_dict()["evaluation"]
    assert ev["accuracy"] == seq_ev["accuracy"] and ev["per_scene"] == seq_ev["per_scene"]
    for a, b in zip(scene_dirs(root), scene_dirs(seq_root)):
        if a.name in ev["per_scene"]:
            assert eval_rows(a) == eval_rows(b)
            fa, fb = field_arrays(a), field_arrays(b)
            assert all(np.array_equal(fa[k], fb[k]) for k in fa)
    again = run_batch(root, TINY, RAY).to_dict()
    assert (again["done"], again["skipped"], len(again["failed"])) == (0, 2, 1)


def test_an_interrupted_ray_run_resumes(ray_local, dataset, tmp_path):
    root = copy_dataset(dataset, tmp_path / "ds")
    cfg = TINY.replace(stage="fit")
    cancel = CancelToken()
    with pytest.raises(Cancelled):
        run_batch(root, cfg, RAY, progress=_cancel_after_first(cancel), cancel=cancel)
    r = run_batch(root, cfg, RAY).to_dict()
    assert r["failed"] == [] and r["skipped"] >= 1 and r["done"] + r["skipped"] == 3
    from clr3d_core.scene import load_scene

    assert all(fit_state(load_scene(s), cfg) == "current" for s in scene_dirs(root))


def _kill_one_task(title: str, stop) -> int | None:
    """SIGKILL the first process titled ``title`` (a Ray worker running that task); its pid."""
    import os
    import signal
    from pathlib import Path

    while not stop.is_set():
        for proc in Path("/proc").glob("[0-9]*"):
            try:
                cmdline = (proc / "cmdline").read_bytes()
            except OSError:
                continue
            if cmdline.startswith(title.encode()):
                os.kill(int(proc.name), signal.SIGKILL)
                return int(proc.name)
        stop.wait(0.05)
    return None


def test_a_scene_whose_ray_worker_dies_runs_again(ray_local, dataset, tmp_path):
    import threading

    root = copy_dataset(dataset, tmp_path / "ds")
    cfg = TINY.replace(stage="fit", iterations=40)
    stop, killed = threading.Event(), []
    killer = threading.Thread(target=lambda: killed.append(_kill_one_task("ray::run_scene", stop)))
    killer.start()
    try:
        r = run_batch(root, cfg, RAY).to_dict()
    finally:
        stop.set()
        killer.join()
    assert killed[0] is not None, "no Ray worker was seen running a scene"
    # done, or skipped when the kill came after the scene's outputs were written
    assert r["failed"] == [] and r["done"] + r["skipped"] == 3
