"""``clr3d train WHAT ...``: train the models CLR3D ships (each ``WHAT`` lives in a module
``clr3d_core/cli/train_<name>.py`` listed in :data:`TRAINER_MODULES`, which defines
``add_parsers(sub)`` (each sub-parser sets ``_train(args) -> dict``, a dict whose ``"what"`` is
the sub-command's name) and ``DESCRIBERS`` (sub-command name -> ``describe(dict) -> str``).
"""

from __future__ import annotations

import argparse
import importlib
from typing import Any

from .command import Command

# Modules holding the ``train`` sub-commands, in the order ``clr3d train --help`` lists them.
TRAINER_MODULES = (
    "train_pixel_encoder",
    "train_parser",
    "train_qa_baseline",
    "train_relations",
    "train_context_head",
    "train_size_prior",
    "train_room_types",
)


def _add_arguments(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="what", metavar="WHAT", title="what to train", required=True)
    for name in TRAINER_MODULES:
        importlib.import_module(f"{__package__}.{name}").add_parsers(sub)


def _run(args: argparse.Namespace) -> dict[str, Any]:
    return args._train(args)


def _describe(r: dict[str, Any]) -> str:
    for name in TRAINER_MODULES:
        describe = importlib.import_module(f"{__package__}.{name}").DESCRIBERS.get(r.get("what"))
        if describe is not None:
            return describe(r)
    return str(r)


COMMAND = Command(
    name="train",
    help="train the models CLR3D ships: the 'lseg' pixel encoder (pixel-encoder), its scores "
         "(score), the 3D context head (context-head), the instance size prior (size-prior), "
         "the room-type model (room-types), and the others listed by 'clr3d train --help'",
    add_arguments=_add_arguments,
    run=_run,
    describe=_describe,
)
