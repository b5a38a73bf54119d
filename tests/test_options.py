"""Dataclass fields with help text (clr3d_core.options) and the configs built with them."""

import dataclasses

import pytest

from clr3d_core.datagen.agent import AgentConfig
from clr3d_core.datagen.config import HouseConfig
from clr3d_core.datagen.generate import GenerateConfig
from clr3d_core.datagen.questions import QuestionConfig
from clr3d_core.field.config import FieldConfig
from clr3d_core.options import option
from clr3d_core.poses.config import PosesConfig
from clr3d_core.reason.relations import GeometricConfig
from clr3d_core.segment.config import SegmentConfig


def test_option_sets_default_and_help():
    @dataclasses.dataclass(frozen=True)
    class Demo:
        size: float = option(0.5, "side of a cell, metres")
        names: tuple[str, ...] = option(("a",), "labels kept")

    (size, names) = dataclasses.fields(Demo)
    assert Demo().size == 0.5 and Demo(size=2.0).size == 2.0 and Demo().names == ("a",)
    assert size.metadata["help"] == "side of a cell, metres"
    assert names.metadata["help"] == "labels kept"


@pytest.mark.parametrize("default", [[1], {"a": 1}, {1}])
def test_option_refuses_mutable_defaults(default):
    with pytest.raises(TypeError, match="mutable default"):
        option(default, "help")


@pytest.mark.parametrize("cls", [FieldConfig, PosesConfig, SegmentConfig, HouseConfig,
                                 AgentConfig, GenerateConfig, QuestionConfig, GeometricConfig])
def test_every_config_field_has_help_text(cls):
    fields = dataclasses.fields(cls)
    assert fields
    for f in fields:
        assert isinstance(f.metadata.get("help"), str) and f.metadata["help"].strip(), f.name
    cls()  # every field has a default


def test_help_texts_are_the_documented_ones():
    help_of = {f.name: f.metadata["help"] for f in dataclasses.fields(QuestionConfig)}
    assert help_of["per_template"] == "Most questions kept per template per scene."
    assert QuestionConfig().per_template == 3
    assert HouseConfig.help()["seed"] == \
        "Seed of the one random generator threaded through every step."
