"""Presupposition: "the X" on a perceived scene that found no X takes the object most like one."""

import dataclasses

import numpy as np
import pytest

from reason_scenes import three_rooms

from clr3d_core.reason import ExecutionError, GroundTruthView, Program, execute
from clr3d_core.reason.executor import NEAR_MISS_M

THE = "GET_INSTANCE(FILTER[{}]())".format


class LikenessView:
    """The three-room scene graph, plus how much some instances look like some concepts (what a
    prepared scene's grounding gives), as a perceived scene would."""

    def __init__(self, likeness: dict[tuple[int, str], float], base=None):
        self.base = base or GroundTruthView(three_rooms())
        self.like = likeness

    def instances(self):
        return self.base.instances()

    def rooms(self):
        return self.base.rooms()

    def matches(self, instance, concept):
        return self.base.matches(instance, concept)

    def room_matches(self, room, room_type):
        return self.base.room_matches(room, room_type)

    def likeness(self, instance, concept):
        return self.like.get((instance.id, concept), 0.0)


def run(text, view, **kw):
    return execute(Program.from_text(text), view, **kw)


def test_the_missing_concept_is_the_most_concept_like_object():
    # no armchair in the scene: the sofa looks more like one than the bedroom chair does
    view = LikenessView({(1, "armchair"): 0.4, (18, "armchair"): 0.3})
    # which is closer to the tv, the armchair or the refrigerator? the sofa (3.3 m) is
    res = run(f"QUERY[category](RELATION_MORE[close]({THE('armchair')}, "
              f"{THE('refrigerator')}, {THE('tv')}))", view, presume=True)
    assert res.answer == "armchair"  # the object presumed to be the armchair (the sofa, id 1)
    assert 1 in res.highlight
    steps = [t for t in res.trace if t.op == "GET_INSTANCE" and t.value == 1]
    assert steps and "taken as the armchair" in steps[0].summary
    # a later step that reaches the same object says only what it is
    later = [t for t in res.trace if t.op == "RELATION_MORE"]
    assert later[0].value == 1 and later[0].summary == "object 1 (sofa)"
    # as an anchor: the bed (4.8 m from the sofa) is closer to it than the refrigerator (6.7 m)
    res = run(f"QUERY[category](RELATION_MORE[close]({THE('refrigerator')}, {THE('bed')}, "
              f"{THE('armchair')}))", view, presume=True)
    assert res.answer == "bed"
    with pytest.raises(ExecutionError, match="none"):
        run(f"QUERY[category](GET_INSTANCE(FILTER[armchair]()))", view)  # presume is off


def test_a_presumed_object_is_not_the_one_another_description_means():
    view = LikenessView({(1, "armchair"): 0.4, (18, "armchair"): 0.3})
    # "the sofa" means the scene's one sofa, so the armchair is the next most armchair-like
    text = (f"QUERY[category](RELATION_MORE[close]({THE('armchair')}, {THE('refrigerator')}, "
            f"{THE('sofa')}))")
    res = run(text, view, presume=True)
    assert dict(res.presumed) == {18: "armchair"}
    # when that one object is all that looks like an armchair, there is none to presume
    with pytest.raises(ExecutionError, match="has none"):
        run(text, LikenessView({(1, "armchair"): 0.4}), presume=True)


def test_sets_that_are_counted_or_tested_are_never_presumed():
    view = LikenessView({(1, "armchair"): 0.9})
    assert run("EXIST(FILTER[armchair]())", view, presume=True).answer == "no"
    assert run("COUNT(FILTER[armchair]())", view, presume=True).answer == "0"


def test_nothing_is_presumed_without_likeness_or_when_nothing_is_alike():
    with pytest.raises(ExecutionError, match="has none"):
        run(f"QUERY[category]({THE('armchair')})", GroundTruthView(three_rooms()), presume=True)
    with pytest.raises(ExecutionError, match="has none"):
        run(f"QUERY[category]({THE('armchair')})", LikenessView({}), presume=True)


def test_a_present_concept_is_not_replaced():
    # a more sofa-like object elsewhere does not replace the one instance labelled sofa
    view = LikenessView({(16, "sofa"): 0.9, (1, "sofa"): 0.2})
    assert run(f"QUERY[room_type]({THE('sofa')})", view, presume=True).answer == "living room"


def _lifted(gt, object_id: int, dz: float):
    objs = tuple(dataclasses.replace(o, box_min=(*o.box_min[:2], o.box_min[2] + dz),
                                     box_max=(*o.box_max[:2], o.box_max[2] + dz))
                 if o.id == object_id else o for o in gt.objects)
    return dataclasses.replace(gt, objects=objs)


def test_a_relation_that_narrowly_fails_presumes_its_best_candidate():
    # the kitchen cup (14) floats a few centimetres above its table: "on top of" fails narrowly
    q = f"QUERY[category](GET_INSTANCE(RELATION[on_top_of]({THE('table')})))"
    near = GroundTruthView(_lifted(three_rooms(), 14, 0.06))
    with pytest.raises(ExecutionError):
        run(q, near)
    assert run(q, near, presume=True).answer == "cup"
    # far beyond the near-miss tolerance nothing is presumed
    far = GroundTruthView(_lifted(three_rooms(), 14, 0.5 + NEAR_MISS_M))
    with pytest.raises(ExecutionError, match="none is"):
        run(q, far, presume=True)


def test_the_x_in_a_relation_is_the_most_x_like_object_in_it_when_no_x_is_near():
    # no vase anywhere: among the objects on top of the coffee table (cups 3 and 4), cup 4
    # looks the most like one; the bed looks more like one still, but is not on the table
    view = LikenessView({(4, "vase"): 0.5, (3, "vase"): 0.2, (16, "vase"): 0.9})
    on_table = f"FILTER_RELATION[on_top_of](FILTER[vase](), {THE('coffee table')})"
    res = run(f"QUERY[category](GET_INSTANCE(RELATION[below](GET_INSTANCE({on_table}))))",
              view, presume=True)
    assert res.answer == "coffee table" and res.presumed == ((4, "vase"),)
    assert run(f"QUERY[category](GET_INSTANCE({on_table}))", view, presume=True).answer == "vase"
    with pytest.raises(ExecutionError):
        run(f"QUERY[category](GET_INSTANCE({on_table}))", view)  # presume is off
    # nothing on the table looks like a vase at all: no answer
    with pytest.raises(ExecutionError, match="has none"):
        run(f"QUERY[category](GET_INSTANCE({on_table}))", LikenessView({(16, "vase"): 0.9}),
            presume=True)
    # counted or tested, the relation set is never presumed
    assert run(f"COUNT({on_table})", view, presume=True).answer == "0"


def test_prepared_view_likeness_and_its_cache_round_trip(tmp_path):
    from prepared_fixture import make_prepared

    from clr3d_core.prepare import PreparedView, load_prepared, save_prepared
    from clr3d_core.prepare.likeness import instance_likeness
    from features_text_model import HashTextEncoder

    p = make_prepared(tmp_path / "scene")
    k = len(p.label_names)
    probs = np.zeros((len(p.points), k), np.float32)
    probs[:, p.label_names.index("chair")] = 0.1
    sofa = p.node_instance == 3
    probs[sofa, p.label_names.index("chair")] = 0.3  # the sofa is the most chair-like non-chair
    like = instance_likeness(probs, p.node_instance, len(p.instances))
    assert like.shape == (len(p.instances), k)
    assert like[3, p.label_names.index("chair")] == pytest.approx(0.3)
    with pytest.raises(Exception, match="likeness"):
        dataclasses.replace(p, instance_likeness=like[:2])
    save_prepared(dataclasses.replace(p, instance_likeness=like))
    back = load_prepared(p.root, "semantic")
    np.testing.assert_allclose(back.instance_likeness, like)
    view = PreparedView(back, embed=HashTextEncoder().encode)
    sofa_inst = back.instance(3)
    assert view.likeness(sofa_inst, "chair") == pytest.approx(0.3)
    assert view.likeness(sofa_inst, "tv") == 0.0
    assert PreparedView(p, embed=HashTextEncoder().encode).likeness(sofa_inst, "chair") == 0.0


def test_instance_likeness_is_the_mean_over_each_instance():
    from clr3d_core.prepare.likeness import instance_likeness

    probs = np.array([[1.0, 0.0], [0.0, 1.0], [0.5, 0.5], [0.2, 0.8]], np.float32)
    out = instance_likeness(probs, np.array([0, 0, 1, -1]), 3)
    np.testing.assert_allclose(out, [[0.5, 0.5], [0.5, 0.5], [0.0, 0.0]])
    with pytest.raises(ValueError):
        instance_likeness(probs, np.array([0, 1]), 2)


def test_ask_command_says_what_it_presumed(tmp_path, capsys):
    import json

    from prepared_fixture import make_prepared

    from clr3d_core.cli import main as cli
    from clr3d_core.prepare import save_prepared

    p = make_prepared(tmp_path / "scene")
    # the tv's voxels were grounded as "table": no instance is a tv, but this one looks most
    # like one
    insts = tuple(dataclasses.replace(i, label="table") if i.id == 4 else i for i in p.instances)
    like = np.full((len(insts), len(p.label_names)), 0.02, np.float32)
    like[4, p.label_names.index("tv")] = 0.6
    save_prepared(dataclasses.replace(p, instances=insts, instance_likeness=like))
    args = ["ask", str(p.root), "Which is smaller, the tv or the sofa?", "--features",
            "semantic"]
    assert cli.main(args + ["--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["answer"] == "tv" and r["presumed"] == [[4, "tv"]] and 4 in r["highlight"]
    assert cli.main(args) == 0
    assert "no tv was found: object 4 is the most tv-like" in capsys.readouterr().out
