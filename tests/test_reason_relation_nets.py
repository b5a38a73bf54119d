"""The learned relation modules: input grids, nets, weights files, the ``learned`` back-end,
training data."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from clr3d_core.errors import InputError
from clr3d_core.reason import GroundTruthView, Instance, execute, parse_question
from clr3d_core.reason.relation_nets import (NET_SPECS, GridFrame, LearnedRelations, NetSpec,
                                             RelationModules, RelationNetConfig,
                                             build_relation_net, cuboid_occupancy, grid_frame,
                                             load_relation_modules, relation_input,
                                             shipped_weights_path, view_rotation)
from clr3d_core.reason.relation_train import (BatchMaker, RelationScene, RelationTrainConfig,
                                              augment, relation_examples, train_relation_modules)
from clr3d_core.reason.relations import (RELATIONS, GeometricRelations, get_relation_backend,
                                         relation_backends)

from reason_scenes import living_room, three_rooms

TINY = RelationNetConfig(grid=8, widths=(8,), hidden=16)


def box(i, lo, hi, label="thing", points=None):
    return Instance(i, label, 0, tuple(map(float, lo)), tuple(map(float, hi)), points)


TABLE = box(1, (0, 0, 0), (1.6, 1.0, 0.75), "table")
CUP = box(2, (0.7, 0.4, 0.75), (0.8, 0.5, 0.87), "cup")
FAR_CUP = box(3, (5.0, 4.0, 0.0), (5.1, 4.1, 0.12), "cup")


# --- grids -------------------------------------------------------------------------------------

def test_grid_shapes_and_channels_follow_the_relation():
    cfg = RelationNetConfig()
    for rel, spec in RELATIONS.items():
        anchors = (TABLE, FAR_CUP)[:spec.anchors]
        grid, scalars = relation_input(rel, CUP, anchors, cfg)
        assert grid.shape == (1 + spec.anchors, cfg.grid, cfg.grid, cfg.grid)
        assert grid.dtype == np.float32 and scalars.shape == (6,)
        assert 0.0 <= grid.min() and grid.max() <= 1.0
        assert grid[0].sum() > 0  # the subject is channel 0 and always inside its grid
    with pytest.raises(InputError, match="takes 1 anchor"):
        relation_input("on_top_of", CUP, ())


def test_box_occupancy_is_the_volume_in_x_y_z_index_order():
    frame = GridFrame(np.zeros(3), np.full(3, 0.25), 8)
    occ = cuboid_occupancy(frame, np.array([[1.5, 0.0, 0.0]]), np.array([[2.0, 0.5, 0.25]]))
    assert occ.shape == (8, 8, 8)
    assert occ.sum() * 0.25 ** 3 == pytest.approx(0.5 * 0.5 * 0.25)
    assert set(np.argwhere(occ > 0)[:, 0]) == {6, 7}     # x in [1.5, 2.0) -> i 6, 7
    assert set(np.argwhere(occ > 0)[:, 1]) == {0, 1}     # y in [0, 0.5) -> j 0, 1
    assert set(np.argwhere(occ > 0)[:, 2]) == {0}        # z in [0, 0.25) -> k 0
    half = cuboid_occupancy(frame, np.array([[0.0, 0.0, 0.0]]), np.array([[0.125, 0.25, 0.25]]))
    assert half[0, 0, 0] == pytest.approx(0.5)           # sub-cell extents show as fractions


def test_on_top_of_grid_puts_the_cup_above_the_table():
    grid, _ = relation_input("on_top_of", CUP, (TABLE,))
    z_cup = np.argwhere(grid[0] > 0.5)[:, 2]
    z_table = np.argwhere(grid[1] > 0.5)[:, 2]
    assert z_cup.min() > z_table.max()  # box framing, z index grows upwards
    frame = grid_frame(NET_SPECS["on_top_of"], (CUP, TABLE), RelationNetConfig())
    assert frame.cell[2] < frame.cell[0]  # each axis stretched on its own


def test_fixed_framing_measures_size_in_metres():
    cfg = RelationNetConfig()
    small = box(1, (0, 0, 0), (0.2, 0.2, 0.2))
    moved = box(1, (3, 3, 1), (3.2, 3.2, 1.2))
    g1, s1 = relation_input("small", small, (), cfg)
    g2, s2 = relation_input("small", moved, (), cfg)
    np.testing.assert_allclose(g1, g2, atol=1e-6)  # centred on the subject
    np.testing.assert_allclose(s1, s2)
    cell = NET_SPECS["small"].side_m / cfg.grid
    assert g1.sum() * cell ** 3 == pytest.approx(0.2 ** 3, rel=1e-4)


def test_view_framing_is_egocentric():
    viewer = box(1, (0, 0, 0), (0.5, 0.5, 0.5), "sofa")
    target = box(2, (0, 4, 0), (0.5, 4.5, 0.5), "tv")   # looking along +y
    left = box(3, (-1.5, 2, 0), (-1.2, 2.3, 0.5), "lamp")  # -x is on the left looking +y
    rot = view_rotation(viewer.center, target.center)
    np.testing.assert_allclose(rot @ np.array([0.0, 1.0, 0.0]), [1.0, 0.0, 0.0], atol=1e-12)
    grid, _ = relation_input("left", left, (target, viewer))
    g = grid.shape[1]
    j_subject = np.argwhere(grid[0] > 0)[:, 1].mean()
    i_viewer, i_target = (np.argwhere(grid[c] > 0)[:, 0].mean() for c in (2, 1))
    assert j_subject > g / 2 and i_target > i_viewer  # +y left, +x from viewer to target
    assert GeometricRelations().score("left", left, (target, viewer)) > 0


def test_points_and_boxes_give_similar_grids():
    rng = np.random.default_rng(0)
    lo, hi = np.array([0.2, 0.2, 0.0]), np.array([0.8, 0.6, 0.4])
    step = 0.04
    axes = [np.arange(a + step / 2, b, step) for a, b in zip(lo, hi)]
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    solid = box(1, lo, hi, points=pts + rng.normal(0, 1e-4, pts.shape))
    g_pts, _ = relation_input("large", solid, ())
    g_box, _ = relation_input("large", replace(solid, points=None), ())
    assert np.abs(g_pts - g_box).sum() / g_box.sum() < 0.1


# --- nets and files ------------------------------------------------------------------------------

@pytest.fixture
def one_thread():
    """torch on one thread (the test machines' cores are shared; more threads only contend)."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def test_a_tiny_net_overfits_a_few_examples(one_thread):
    import torch

    torch.manual_seed(0)
    cases = [(CUP, TABLE, 1.0), (FAR_CUP, TABLE, 0.0), (TABLE, CUP, 0.0),
             (box(4, (0.1, 0.1, 0.75), (0.5, 0.4, 0.9)), TABLE, 1.0),
             (box(5, (0.1, 0.1, 1.3), (0.5, 0.4, 1.5)), TABLE, 0.0),
             (box(6, (2.0, 0.1, 0.0), (2.3, 0.4, 0.3)), TABLE, 0.0)]
    inputs = [relation_input("on_top_of", x, (a,), TINY) for x, a, _ in cases]
    grids = torch.as_tensor(np.stack([g for g, _ in inputs]))
    scalars = torch.as_tensor(np.stack([s for _, s in inputs]))
    target = torch.tensor([y for *_, y in cases])
    net = build_relation_net(2, TINY)
    opt = torch.optim.Adam(net.parameters(), lr=1e-2)
    for _ in range(120):
        loss = torch.nn.functional.binary_cross_entropy_with_logits(net(grids, scalars), target)
        opt.zero_grad()
        loss.backward()
        opt.step()
    with torch.no_grad():
        pred = net(grids, scalars) > 0
    assert pred.tolist() == [bool(y) for y in target.tolist()]


def test_save_and_load_keep_the_logits(tmp_path):
    modules = RelationModules(TINY, ("on_top_of", "large"), meta={"note": "test"})
    path, meta = modules.save(tmp_path / "rel.pt")
    again = load_relation_modules(path)
    assert again.relations == ("on_top_of", "large") and again.meta["note"] == "test"
    grid, scalars = modules.inputs("on_top_of", CUP, (TABLE,))
    np.testing.assert_allclose(again.logits("on_top_of", grid[None], scalars[None]),
                               modules.logits("on_top_of", grid[None], scalars[None]))
    from clr3d_core.errors import OutputExistsError

    with pytest.raises(OutputExistsError):
        modules.save(path)


def test_bad_weights_files_give_an_input_error(tmp_path):
    with pytest.raises(InputError, match="not found"):
        load_relation_modules(tmp_path / "missing.pt")
    path, meta = RelationModules(TINY, ("large",)).save(tmp_path / "rel.pt")
    good = meta.read_text()
    path.write_bytes(b"not a torch file")
    with pytest.raises(InputError, match="unreadable relation-net weights") as exc:
        load_relation_modules(path)
    assert exc.value.path == path
    RelationModules(RelationNetConfig(grid=8, widths=(4,), hidden=16), ("large",)).save(
        path, overwrite=True)
    meta.write_text(good)  # the config no longer matches the weights
    with pytest.raises(InputError, match="do not match"):
        load_relation_modules(path)
    meta.write_text("{")
    with pytest.raises(InputError, match="unreadable relation-net config"):
        load_relation_modules(path)
    meta.write_text(json.dumps({"format": "something else", "version": 1}))
    with pytest.raises(InputError, match="not a version-1"):
        load_relation_modules(path)
    meta.unlink()
    with pytest.raises(InputError, match="config file is missing"):
        load_relation_modules(path)


def test_specs_and_config_are_checked():
    with pytest.raises(InputError):
        NetSpec("sideways")
    with pytest.raises(InputError):
        NetSpec("view")
    with pytest.raises(InputError, match="divisible"):
        RelationNetConfig(grid=12, widths=(8, 8, 8))
    with pytest.raises(InputError, match="unknown relation"):
        RelationModules(TINY, ("beside",))


# --- the back-end ------------------------------------------------------------------------------

def test_learned_is_registered_and_reads_the_weights_named_by_the_environment(tmp_path,
                                                                              monkeypatch):
    assert "learned" in relation_backends()
    path, _ = RelationModules(TINY).save(tmp_path / "rel.pt")
    monkeypatch.setenv("CLR3D_RELATION_WEIGHTS", str(path))
    assert shipped_weights_path() == path
    backend = get_relation_backend("learned")
    assert backend.name == "learned" and not backend.metric
    s = backend.score("on_top_of", CUP, (TABLE,))
    assert s == backend.score("on_top_of", CUP, (TABLE,)) == backend.measure("large", CUP, ()) \
        or isinstance(s, float)
    np.testing.assert_allclose(backend.scores("close", [CUP, FAR_CUP], (TABLE,)),
                               [backend.score("close", CUP, (TABLE,)),
                                backend.score("close", FAR_CUP, (TABLE,))], rtol=1e-5)
    with pytest.raises(InputError, match="no comparative"):
        backend.measure("on_top_of", CUP, (TABLE,))
    monkeypatch.setenv("CLR3D_RELATION_WEIGHTS", str(tmp_path / "none.pt"))
    with pytest.raises(InputError, match="not found"):
        get_relation_backend("learned")


shipped = pytest.mark.skipif(not shipped_weights_path().is_file(),
                             reason="no shipped relation weights")


@shipped
def test_shipped_nets_answer_clear_cases():
    backend = LearnedRelations()
    bed = box(7, (0, 0, 0), (2.0, 1.6, 0.6), "bed")
    assert backend.score("on_top_of", CUP, (TABLE,)) > 0
    assert backend.score("on_top_of", TABLE, (CUP,)) < 0
    assert backend.score("on_top_of", FAR_CUP, (TABLE,)) < 0
    assert backend.score("close", CUP, (TABLE,)) > 0
    assert backend.score("far", FAR_CUP, (TABLE,)) > 0
    assert backend.score("large", bed, ()) > 0 and backend.score("small", CUP, ()) > 0


@shipped
def test_shipped_nets_answer_a_one_hop_question_on_a_scene_graph():
    view = GroundTruthView(living_room())
    program = parse_question("Is there a cup on top of the coffee table?")
    assert execute(program, view, relations="learned").answer == "yes"
    program = parse_question("Is there a plant on top of the coffee table?")
    assert execute(program, view, relations="learned").answer == "no"


# --- training data -----------------------------------------------------------------------------

def _scenes():
    gt = three_rooms()
    return [RelationScene(gt.scene_id, gt, tuple(GroundTruthView(gt).instances()))]


def test_examples_are_labelled_by_the_geometric_definitions_outside_the_margin():
    scenes = _scenes()
    cfg = RelationTrainConfig()
    ex = relation_examples(scenes, "on_top_of", cfg, np.random.default_rng(0))
    yes = {tuple(r[1:]) for r in ex.yes}
    assert (4, 3) in yes and (14, 10) in yes and (19, 16) in yes  # cups, pillow
    assert (3, 4) not in yes
    assert np.all(ex.yes_score >= cfg.contact_margin_m)
    assert np.all(ex.no_score <= -cfg.contact_margin_m)
    inst = {i.id: i for i in scenes[0].instances}
    geo = GeometricRelations()
    for row, s in zip(ex.no[:20], ex.no_score[:20]):
        assert geo.score("on_top_of", inst[row[1]], (inst[row[2]],)) == pytest.approx(s)
    between = relation_examples(scenes, "between", cfg, np.random.default_rng(0))
    assert between.yes.shape[1] == 4 and len(between.yes) and len(between.no)


@pytest.mark.parametrize("rel", ["on_top_of", "inside", "between", "left", "close", "large"])
def test_augmentation_keeps_the_labels(rel):
    scenes = _scenes()
    ex = relation_examples(scenes, rel, RelationTrainConfig(), np.random.default_rng(0))
    inst = {i.id: i for i in scenes[0].instances}
    geo = GeometricRelations()
    for row in np.concatenate([ex.yes[:10], ex.no[:10]]):
        insts = [inst[int(i)] for i in row[1:]]
        before = geo.score(rel, insts[0], tuple(insts[1:])) > 0
        for turns in range(4):
            moved = [augment(i, turns, rel not in ("left", "right")) for i in insts]
            assert (geo.score(rel, moved[0], tuple(moved[1:])) > 0) == before


def test_training_runs_and_records_what_it_did(one_thread):
    cfg = RelationTrainConfig(relations=("on_top_of", "small"), steps=3, batch_size=4,
                              eval_split="", net=TINY, threads=1)
    result = train_relation_modules([], cfg, scenes=_scenes())
    fig = result.figures["relations"]
    assert fig["on_top_of"]["steps"] == 3 and fig["on_top_of"]["examples"]["yes"] >= 3
    assert result.modules.meta["training"]["train_scenes"] == 1
    grids, scalars = BatchMaker(_scenes(), result.modules, cfg).batch(
        "on_top_of", np.array([[0, 4, 3], [0, 3, 4]]), np.random.default_rng(0))
    assert grids.shape == (2, 2, 8, 8, 8) and scalars.shape == (2, 6)
    with pytest.raises(InputError, match="no examples of inside"):
        train_relation_modules([], replace(cfg, relations=("inside",)),
                               scenes=[RelationScene("x", living_room(), (CUP, TABLE))])


def test_cli_refuses_bad_arguments_with_exit_code_2(tmp_path, capsys):
    from clr3d_core.cli import main as cli

    assert cli.main(["train", "relations", str(tmp_path), "--out", str(tmp_path / "r.txt")]) == 2
    (tmp_path / "r.pt").write_bytes(b"")
    assert cli.main(["train", "relations", str(tmp_path), "--out", str(tmp_path / "r.pt")]) == 2
    assert "already exists" in capsys.readouterr().err
    assert cli.main(["train", "relations-score", str(tmp_path), "--weights",
                     str(tmp_path / "r.pt")]) == 2
    assert "config file is missing" in capsys.readouterr().err
