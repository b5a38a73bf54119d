"""The room-type model: learnt from ground truth, found categories present and absent decide."""

import json
from types import SimpleNamespace as NS

import pytest

from clr3d_core.cli import main as cli
from clr3d_core.errors import InputError
from clr3d_core.prepare.room_types import (MODEL_ENV, RoomTypeModel, learn_room_types,
                                           room_types_key, shipped_model)
from clr3d_core.prepare.rooms import infer_room_type


def _truth(*rooms):
    """A scene graph of rooms given as (type, [labels])."""
    return NS(rooms=[NS(id=i, type=t) for i, (t, _) in enumerate(rooms)],
              objects=[NS(label=label, room=i) for i, (_, labels) in enumerate(rooms)
                       for label in labels])


DINING = ["table", "chair", "chair", "plant", "picture"]
LIVING = ["sofa", "coffee table", "table", "chair", "plant", "picture"]
MODEL = learn_room_types([_truth(("dining room", DINING), ("living room", LIVING))] * 20
                         + [_truth(("bedroom", ["bed", "nightstand", "picture"]))] * 20)


def test_counts_are_rooms_and_rooms_holding_each_category():
    assert MODEL.rooms == {"dining room": 20, "living room": 20, "bedroom": 20}
    assert MODEL.present["dining room"] == {"table": 20, "chair": 20, "plant": 20,
                                            "picture": 20}
    assert "sofa" in MODEL.categories and "lamp" not in MODEL.categories


def test_a_missing_sofa_makes_a_dining_room_and_one_false_label_does_not_overrule():
    assert MODEL.infer(["table", "chair", "plant"], "room") == "dining room"
    assert MODEL.infer(["table", "chair", "sofa", "coffee table"], "room") == "living room"
    # the catalog vote calls the dining room a living room: both may hold all of it
    assert infer_room_type(["table", "chair", "plant", "picture"]) != "dining room"
    assert infer_room_type(["table", "chair", "plant"], MODEL) == "dining room"
    # a bed read among dining chairs is a false detection, not a bedroom
    assert MODEL.infer(["table", "chair", "plant", "picture", "bed"], "room") == "dining room"
    scores = MODEL.scores(["bed", "nightstand"])
    assert max(scores, key=scores.get) == "bedroom"


def test_a_scene_has_no_more_rooms_of_a_type_than_a_training_layout_had():
    model = learn_room_types([_truth(("dining room", DINING), ("living room", LIVING))] * 20
                             + [_truth(("bedroom", ["bed"]), ("bedroom", ["bed", "picture"]),
                                       ("living room", LIVING))] * 5)
    assert model.most == {"dining room": 1, "living room": 1, "bedroom": 2}
    false_sofa = ["table", "chair", "chair", "plant", "sofa", "coffee table"]
    # alone, a dining room with a false sofa and coffee table reads as a living room ...
    assert model.infer(false_sofa, "room") == "living room"
    # ... but beside the scene's real living room it is the dining room
    assert model.infer_rooms([LIVING, false_sofa], "room") == ["living room", "dining room"]
    assert model.infer_rooms([["bed"], ["bed", "picture"]], "room") == ["bedroom", "bedroom"]
    assert model.infer_rooms([["no such category"], LIVING], "room") == ["room", "living room"]
    assert model.infer_rooms([], "room") == []
    # a model without 'most' (an older file) limits nothing
    free = RoomTypeModel(model.rooms, model.present)
    assert free.infer_rooms([LIVING, false_sofa], "room") == ["living room", "living room"]
    # more rooms than the limits allow in all: each room by itself
    assert model.infer_rooms([LIVING] * 5, "room") == ["living room"] * 5
    with pytest.raises(InputError, match="'most'"):
        RoomTypeModel(model.rooms, model.present, {"garage": 1})


def test_a_room_of_unknown_categories_keeps_the_generic_type():
    assert MODEL.infer([], "room") == "room"
    assert infer_room_type(["no such category"], MODEL) == "room"


def test_the_model_file_round_trips_and_bad_files_name_themselves(tmp_path):
    path = tmp_path / "rt.json"
    path.write_text(json.dumps(MODEL.to_dict()))
    again = RoomTypeModel.load(path)
    assert again == MODEL
    bad = tmp_path / "bad.json"
    bad.write_text('{"rooms": {"kitchen": 2}}')
    with pytest.raises(InputError, match="not a room-type model") as err:
        RoomTypeModel.load(bad)
    assert str(bad) in str(err.value)
    bad.write_text('{"rooms": {"kitchen": 2}, "present": {"kitchen": {"sink": 3}}}')
    with pytest.raises(InputError, match="between 0 and") as err:
        RoomTypeModel.load(bad)
    assert str(bad) in str(err.value)
    with pytest.raises(InputError, match="false_rate"):
        RoomTypeModel({"kitchen": 1}, {}, false_rate=0.6, miss_rate=0.5)
    with pytest.raises(InputError, match="no room"):
        learn_room_types([])


def test_the_shipped_model_is_found_and_keys_caches(tmp_path, monkeypatch):
    model = shipped_model()
    assert model is not None and {"kitchen", "bedroom", "bathroom"} <= set(model.rooms)
    assert infer_room_type(["refrigerator", "counter", "microwave"], model) == "kitchen"
    assert infer_room_type(["toilet", "sink", "bathtub"], model) == "bathroom"
    key = room_types_key()["room_types"]
    other = tmp_path / "rt.json"
    other.write_text(json.dumps(MODEL.to_dict()))
    monkeypatch.setenv(MODEL_ENV, str(other))
    assert shipped_model() == MODEL and room_types_key()["room_types"] != key
    monkeypatch.setenv(MODEL_ENV, str(tmp_path / "missing.json"))
    assert shipped_model() is None and room_types_key() == {}


def test_train_room_types_counts_generated_layouts(tmp_path, capsys):
    from clr3d_core.datagen.config import HouseConfig
    from clr3d_core.datagen.house import build_house

    out = tmp_path / "rt.json"
    rc = cli.main(["train", "room-types", "--level", "single-room", "--scenes", "3", "--seed",
                   "7", "--out", str(out), "--json"])
    assert rc == 0
    r = json.loads(capsys.readouterr().out)
    assert r["what"] == "room-types" and r["rooms"] == 3 and r["levels"] == ["single-room"]
    model = RoomTypeModel.load(out)
    want = learn_room_types(build_house(HouseConfig(level="single-room", seed=s)).ground_truth
                            for s in (7, 8, 9))
    assert model.rooms == want.rooms and model.present == want.present
    assert model.training["command"].startswith("clr3d train room-types --level single-room")
    assert model.training["seeds"] == {"single-room": [7, 9]}
    # never overwritten unless asked, and never on a held-out test scene
    assert cli.main(["train", "room-types", "--level", "single-room", "--scenes", "1",
                     "--out", str(out)]) == 2
    held = tmp_path / "held"
    held.mkdir()
    (held / "splits.json").write_text(json.dumps(
        {"train": [], "val": [], "test": [HouseConfig(level="single-room", seed=8).scene_id]}))
    assert cli.main(["train", "room-types", "--level", "single-room", "--scenes", "3",
                     "--seed", "7", "--held-out", str(held), "--out",
                     str(tmp_path / "x.json")]) == 2
    assert "held-out" in capsys.readouterr().err
    assert not (tmp_path / "x.json").exists()
