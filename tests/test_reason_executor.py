"""The executor on a hand-built three-room scene graph: answers worked out by hand."""

import dataclasses
import json

import pytest

from reason_scenes import _o, three_rooms

from clr3d_core.reason import (AmbiguousError, ExecutionError, GroundTruthView, Instance,
                               Program, Room, SceneView, execute)

THE = "GET_INSTANCE(FILTER[{}]())".format
KITCHEN_CUP = "GET_INSTANCE(FILTER[cup](GET_ROOM_INSTANCE(FILTER_ROOM[kitchen,type]())))"


@pytest.fixture(scope="module")
def view():
    return GroundTruthView(three_rooms())


CASES = [
    # (program, answer, highlighted instances or None, highlighted rooms or None)
    ("COUNT(FILTER[chair]())", "4", (11, 12, 13, 18), None),
    ("EXIST(FILTER[bathtub]())", "no", (), None),
    ("COUNT(FILTER[chair](GET_ROOM_INSTANCE(FILTER_ROOM[kitchen,type]())))", "3", (11, 12, 13),
     None),
    ("COUNT_ROOM(FILTER_ROOM[chair,has]())", "2", None, (1, 2)),
    ("COUNT_ROOM(FILTER_ROOM[chair,lacks]())", "1", None, (0,)),
    ("COUNT_ROOM(FILTER_ROOM[cup,has](FILTER_ROOM[chair,has]()))", "1", None, (1,)),
    ("EXIST_ROOM(FILTER_ROOM[office,type]())", "no", None, ()),
    ("COUNT_ROOM(FILTER_ROOM[room,type]())", "3", None, (0, 1, 2)),
    ("COUNT_ROOM(FILTER_ROOM[room,type](FILTER_ROOM[chair,has]()))", "2", None, (1, 2)),
    (f"EXIST_RELATION[on_top_of](FILTER[cup](), {THE('coffee table')})", "yes", (3, 4), None),
    (f"COUNT_RELATION[inside](FILTER[book](), {THE('bookshelf')})", "2", (6, 7, 8), None),
    (f"COUNT_RELATION[close](FILTER[chair](), {THE('table')})", "3", (10, 11, 12, 13), None),
    (f"COUNT_RELATION[far](FILTER[chair](), {THE('table')})", "1", (10, 18), None),
    (f"QUERY[category](GET_INSTANCE(RELATION[on_top_of]({THE('bed')})))", "pillow", (19,), None),
    # a counted or tested relation shows its anchor too, as COUNT_RELATION does
    (f"COUNT(RELATION[on_top_of]({THE('bed')}))", "1", (16, 19), None),
    (f"COUNT_RELATION[on_top_of](FILTER[pillow](), {THE('bed')})", "1", (16, 19), None),
    (f"COUNT(RELATION[on_top_of]({THE('tv')}))", "0", (2,), None),
    (f"EXIST(RELATION[on_top_of]({THE('tv')}))", "no", (2,), None),
    ("QUERY[room_type](GET_INSTANCE(FILTER[refrigerator]()))", "kitchen", (15,), (1,)),
    (f"EXIST_RELATION[left](FILTER[plant](), {THE('tv')}, {THE('sofa')})", "yes", None, None),
    # a "no" shows the candidates it tested with the anchors: both lamps, the tv and the sofa
    (f"EXIST_RELATION[left](FILTER[lamp](), {THE('tv')}, {THE('sofa')})", "no", (1, 2, 5, 17),
     None),
    (f"EXIST_RELATION[on_top_of](FILTER[cup](), {THE('bed')})", "no", (4, 14, 16), None),
    (f"EXIST_RELATION[right](FILTER[lamp](), {THE('tv')}, {THE('sofa')})", "yes", None, None),
    (f"EXIST_RELATION[between](FILTER[coffee table](), {THE('sofa')}, {THE('tv')})", "yes",
     (1, 2, 3), None),
    (f"QUERY[category](RELATION_MOST[close]({THE('sofa')}))", "coffee table", (3,), None),
    ("QUERY[category](RELATION_MOST[large]())", "bed", (16,), None),
    ("QUERY[category](RELATION_MOST[small](GET_ROOM_INSTANCE(FILTER_ROOM[kitchen,type]())))",
     "cup", (14,), None),
    (f"QUERY[category](RELATION_MOST[left]({THE('tv')}, {THE('sofa')}))", "plant", (9,), None),
    (f"QUERY[category](RELATION_MORE[close]({THE('tv')}, {THE('bed')}, {THE('sofa')}))", "tv",
     (2,), None),
    (f"QUERY[category](RELATION_MORE[small]({KITCHEN_CUP}, {THE('pillow')}))", "cup", (14,),
     None),
    (f"SMALLER_THAN({THE('pillow')}, {THE('bed')})", "yes", (16, 19), None),
    (f"LARGER_THAN({THE('pillow')}, {THE('bed')})", "no", (16, 19), None),
    ("LARGER_THAN(COUNT(FILTER[chair](GET_ROOM_INSTANCE(FILTER_ROOM[table,has]()))), "
     "COUNT(FILTER[chair](GET_ROOM_INSTANCE(FILTER_ROOM[table,lacks]()))))", "yes",
     (11, 12, 13, 18), None),
    ("SMALLER_THAN(COUNT(FILTER[lamp]()), COUNT(FILTER[book]()))", "no", (5, 7, 8, 17), None),
    # two hops: the table close to the refrigerator is the kitchen table; what is on it
    (f"QUERY[category](GET_INSTANCE(RELATION[on_top_of](GET_INSTANCE(FILTER_RELATION[below]("
     f"FILTER[table](), {KITCHEN_CUP})))))", "cup", (14,), None),
]


@pytest.mark.parametrize("text, answer, objects, rooms", CASES)
def test_answers_worked_out_by_hand(view, text, answer, objects, rooms):
    res = execute(Program.from_text(text), view)
    assert res.answer == answer
    if objects is not None:
        assert res.highlight == objects
    if rooms is not None:
        assert res.rooms == rooms


def test_trace_has_every_step_and_is_json(view):
    p = Program.from_text(f"COUNT_RELATION[close](FILTER[chair](), {THE('table')})")
    res = execute(p, view)
    assert [t.op for t in res.trace] == [s.op for s in p.steps]
    assert res.trace[0].summary.startswith("4 object(s)")
    assert res.trace[-1].value == 3 and res.trace[-1].type == "number"
    out = json.loads(json.dumps(res.to_dict()))
    assert out["answer"] == "3" and len(out["trace"]) == len(p.steps)


def test_reference_to_one_of_many_is_an_execution_error(view):
    with pytest.raises(ExecutionError, match="4 \\(chair\\)"):
        execute(Program.from_text("QUERY[room_type](GET_INSTANCE(FILTER[chair]()))"), view)
    with pytest.raises(ExecutionError, match="none"):
        execute(Program.from_text("QUERY[room_type](GET_INSTANCE(FILTER[bathtub]()))"), view)


def test_margin_control_rejects_near_threshold_decisions(view):
    p = Program.from_text(f"COUNT_RELATION[close](FILTER[chair](), {THE('table')})")
    assert execute(p, view, require_margin=0.1).margin >= 0.1
    with pytest.raises(AmbiguousError):
        execute(p, view, require_margin=1.0)
    # contact relations may be held to a smaller margin than distances
    q = Program.from_text(f"EXIST_RELATION[on_top_of](FILTER[cup](), {THE('coffee table')})")
    with pytest.raises(AmbiguousError):
        execute(q, view, require_margin=0.1)
    assert execute(q, view, require_margin={"default": 0.1, "on_top_of": 0.02}).answer == "yes"


class SynonymView:
    """A scene view whose concept matching is not label equality (as grounding will be)."""

    def __init__(self, base: GroundTruthView, synonyms: dict[str, set[str]]):
        self.base, self.synonyms = base, synonyms

    def instances(self):
        return self.base.instances()

    def rooms(self):
        return self.base.rooms()

    def matches(self, instance: Instance, concept: str) -> bool:
        return concept in self.synonyms.get(instance.label, {instance.label})

    def room_matches(self, room: Room, room_type: str) -> bool:
        return room.type == room_type


def test_executor_runs_on_any_scene_view(view):
    sv = SynonymView(view, {"sofa": {"sofa", "couch"}, "chair": {"chair", "seat"}})
    assert isinstance(sv, SceneView)
    assert execute(Program.from_text(f"QUERY[category](RELATION_MOST[close]({THE('couch')}))"),
                   sv).answer == "coffee table"
    assert execute(Program.from_text("COUNT(FILTER[seat]())"), sv).answer == "4"


def test_ground_truth_view_aliases():
    v = GroundTruthView(three_rooms(), aliases={"couch": "sofa"})
    assert execute(Program.from_text("EXIST(FILTER[couch]())"), v).answer == "yes"
    assert execute(Program.from_text("EXIST(FILTER[couch]())"),
                   GroundTruthView(three_rooms())).answer == "no"


def test_named_relation_backend_is_used(view):
    from clr3d_core.reason.relations import register_relation_backend

    class Never:
        name, metric = "never", False

        def score(self, relation, x, anchors):
            return -1.0

        def measure(self, relation, x, anchors):
            return 0.0

    register_relation_backend("test-never", Never, "no relation ever holds (test)")
    p = Program.from_text(f"COUNT_RELATION[close](FILTER[chair](), {THE('table')})")
    assert execute(p, view, relations="test-never").answer == "0"
    assert execute(p, view, relations=Never()).answer == "0"




class _GrownChair:
    """The fixture scene with chair ``grown`` made twice as large (a SceneView)."""

    def __init__(self, view, grown: int) -> None:
        import dataclasses

        self._view = view
        self._inst = [dataclasses.replace(i, box_max=tuple(2 * b - a for a, b in
                                                            zip(i.box_min, i.box_max)))
                      if i.id == grown else i for i in view.instances()]

    def instances(self):
        return self._inst

    def rooms(self):
        return self._view.rooms()

    def matches(self, instance, concept):
        return self._view.matches(instance, concept)

    def room_matches(self, room, room_type):
        return self._view.room_matches(room, room_type)


def test_definite_largest_takes_the_biggest_of_several_matches(view):
    p = Program.from_text("QUERY[category](GET_INSTANCE(FILTER[chair]()))")
    with pytest.raises(ExecutionError, match="4 \\(chair\\)"):
        execute(p, _GrownChair(view, 13))
    for grown in (13, 18):
        res = execute(p, _GrownChair(view, grown), definite="largest")
        assert res.answer == "chair" and res.trace[1].value == grown
    assert execute(p, view, definite="largest").trace[1].value == 11  # a tie: the lowest id
    with pytest.raises(ExecutionError, match="none"):
        execute(Program.from_text("QUERY[room_type](GET_INSTANCE(FILTER[bathtub]()))"), view,
                definite="largest")
    with pytest.raises(ValueError, match="definite"):
        execute(p, view, definite="any")


class _LikedChair(_GrownChair):
    """The grown-chair scene, with a likeness that finds chair ``liked`` the most chair-like."""

    def __init__(self, view, grown: int, liked: int) -> None:
        super().__init__(view, grown)
        self._liked = liked

    def likeness(self, instance, concept):
        return 0.9 if instance.id == self._liked and concept == "chair" else 0.3


def test_definite_likeliest_takes_the_most_concept_like_of_several_matches(view):
    p = Program.from_text("QUERY[category](GET_INSTANCE(FILTER[chair]()))")
    res = execute(p, _LikedChair(view, 13, 18), definite="likeliest")
    assert res.trace[1].value == 18  # not the grown 13
    assert res.presumed == ()  # a choice among matches, not a presupposition
    assert execute(p, _GrownChair(view, 13), definite="likeliest").trace[1].value == 13
    # the matches of a relation have no concept: the largest, as with "largest"
    rel = Program.from_text("QUERY[category](GET_INSTANCE(FILTER[chair](RELATION[close]("
                            "GET_INSTANCE(FILTER[table]())))))")
    close = execute(rel, _GrownChair(view, 13), definite="largest").trace[3].value
    assert len(close) > 1 and 13 in close
    other = max(i for i in close if i != 13)
    liked = _LikedChair(view, 13, other)
    assert execute(rel, liked, definite="likeliest").trace[4].value == other  # FILTER's concept
    plain = Program.from_text("QUERY[category](GET_INSTANCE(RELATION[close]("
                              "GET_INSTANCE(FILTER[table]()))))")
    assert (execute(plain, liked, definite="likeliest").trace[3].value
            == execute(plain, liked, definite="largest").trace[3].value)


def test_a_superlative_about_the_x_does_not_answer_another_x():
    # a stray piece of the tv found as a second, smaller "tv" instance against its right end
    gt = three_rooms()
    piece = _o(20, "tv", 0, (2.2, 4.5, 0.5), (2.4, 4.6, 0.8))
    perceived = GroundTruthView(dataclasses.replace(gt, objects=gt.objects + (piece,)))
    p = Program.from_text(f"QUERY[category](RELATION_MOST[close]({THE('tv')}))")
    plain = execute(p, GroundTruthView(gt))
    res = execute(p, perceived, definite="largest")
    assert res.trace[1].value == 2  # "the tv" is the large one
    assert res.answer == plain.answer == "plant"  # not the piece, though it touches the tv
    # about another object, the tv instances are candidates like any other
    far_end = Program.from_text(f"QUERY[category](RELATION_MOST[close]({THE('plant')}))")
    assert execute(far_end, perceived, definite="largest").answer == "tv"


def test_a_description_within_a_room_leaves_the_other_rooms_alike_free():
    # a cup in the far corner of the bedroom: the farthest object from the cup in the kitchen
    gt = three_rooms()
    corner = _o(20, "cup", 2, (0.1, 8.7, 0.0), (0.2, 8.8, 0.1))
    view = GroundTruthView(dataclasses.replace(gt, objects=gt.objects + (corner,)))
    res = execute(Program.from_text(f"QUERY[category](RELATION_MOST[far]({KITCHEN_CUP}))"), view)
    assert res.answer == "cup" and res.trace[-2].value == 20


@pytest.mark.parametrize("question, answer, highlight", [
    ("What is the pillow on?", "bed", (16,)),
    ("What is the pillow lying on?", "bed", (16,)),
    ("Which lamp is closest to the bed?", "lamp", (17,)),
    ("How many rooms are there?", "3", ()),
    # yes/no comparisons: EQUAL of the comparative's winner and the first object, showing both
    # objects and the anchor; EQUAL of two counts, showing both counted sets
    ("Is the coffee table closer to the sofa than the plant?", "yes", (1, 3, 9)),
    ("Is the plant closer to the sofa than the coffee table?", "no", (1, 3, 9)),
    ("Is the tv closer to the sofa than to the bookshelf?", "yes", (1, 2, 6)),
    ("Is the plant farther from the sofa than the bookshelf?", "yes", (1, 6, 9)),
    ("Are there as many cups as lamps?", "yes", (4, 5, 14, 17)),
    ("Is the number of beds equal to the number of lamps?", "no", (5, 16, 17)),
    ("Is the largest object a bed?", "yes", (16,)),
    ("Is the largest object in the kitchen a refrigerator?", "no", (10, 15)),
    ("Is the coffee table the closest object to the sofa?", "yes", (3,)),
    ("Are there more rooms with chairs than rooms with beds?", "yes", ()),
    ("Are there as many rooms with lamps as rooms with cups?", "yes", ()),
])
def test_parsed_questions_answer_on_the_scene_graph(view, question, answer, highlight):
    from clr3d_core.reason.grammar import parse

    res = execute(parse(question), view)
    assert res.answer == answer and tuple(res.highlight) == highlight, (res.answer, res.highlight)
