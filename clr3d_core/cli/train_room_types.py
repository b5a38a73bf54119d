"""``clr3d train room-types``: learn the room-type model that names segmented rooms.

The model (:mod:`clr3d_core.prepare.room_types`) counts, over the ground truth of generated
layouts, how many rooms of each type there are and how many of them hold each category. Layouts
are built by the generator without rendering a view (:func:`~clr3d_core.datagen.house.build_house`,
well under a second each): ``--scenes`` of every ``--level`` from consecutive seeds, starting at
``--seed`` for the first level, ``--seed + 1000`` for the second and so on. A layout whose scene
id (level and seed) is a scene of a ``--held-out`` dataset's test split is refused. The JSON
written carries a ``training`` record (the command, levels, seeds, room count); shipped as
``assets/models/room_types.json`` it types the rooms of every prepared scene.
"""

from __future__ import annotations

import argparse
import shlex
from dataclasses import replace
from pathlib import Path
from typing import Any

from .command import ProgressBar, add_json_flag, json_out

SEED_STRIDE = 1000


def add_parsers(sub) -> None:
    """Add the ``room-types`` sub-command to the ``train`` sub-parsers."""
    from ..datagen.config import LEVELS

    q = sub.add_parser("room-types",
                       help="the room-type model that names segmented rooms (which categories "
                            "rooms of each type hold, counted on generated layouts)",
                       description="Learn the room-type model from the ground truth of "
                                   "generated layouts (no views are rendered).")
    q.add_argument("--level", action="append", choices=LEVELS, default=None,
                   help="scene level to generate (repeatable; default all three)")
    q.add_argument("--scenes", type=int, default=300, metavar="N",
                   help="layouts per level (default %(default)s)")
    q.add_argument("--seed", type=int, default=60000,
                   help=f"seed of the first layout of the first level; level k starts at "
                        f"seed + {SEED_STRIDE} k (default %(default)s)")
    q.add_argument("--held-out", action="append", default=[], metavar="DATASET",
                   help="a dataset whose test scenes must not be among the layouts; repeatable")
    q.add_argument("--out", default="room_types.json",
                   help="model JSON file (default: %(default)s)")
    q.add_argument("--force", action="store_true", help="replace an existing --out file")
    add_json_flag(q)
    q.set_defaults(_train=_run)


def layout_seeds(levels: tuple[str, ...], scenes: int, seed: int) -> list[tuple[str, int]]:
    """(level, seed) of every layout: ``scenes`` consecutive seeds per level, level ``k``
    from ``seed + SEED_STRIDE * k``."""
    return [(level, seed + SEED_STRIDE * k + i) for k, level in enumerate(levels)
            for i in range(scenes)]


def _refuse_held_out(layouts: list[tuple[str, int]], held_out: list[str]) -> None:
    from ..datagen.config import HouseConfig
    from ..datagen.dataset import read_splits
    from ..errors import InputError

    for ds in held_out:
        test = set(read_splits(ds).get("test", []))
        ids = (HouseConfig(level=lv, seed=s).scene_id for lv, s in layouts)
        clash = sorted(i for i in ids if i in test)
        if clash:
            raise InputError(f"layouts {', '.join(clash[:5])} are test scenes of this held-out "
                             f"dataset; choose another --seed", Path(ds))


def _run(args: argparse.Namespace) -> dict[str, Any]:
    from ..datagen.config import HouseConfig, LEVELS
    from ..datagen.house import build_house
    from ..errors import InputError
    from ..jobs import report
    from ..prepare.room_types import learn_room_types
    from ..storage import write_json

    out = json_out(args)
    if args.scenes < 1:
        raise InputError(f"--scenes must be at least 1, got {args.scenes}")
    levels = tuple(dict.fromkeys(args.level or LEVELS))
    layouts = layout_seeds(levels, args.scenes, args.seed)
    _refuse_held_out(layouts, args.held_out)
    words = ["clr3d", "train", "room-types", *[w for lv in levels for w in ("--level", lv)],
             "--scenes", str(args.scenes), "--seed", str(args.seed),
             *[w for ds in args.held_out for w in ("--held-out", str(ds))], "--out", str(out)]

    def truths(bar):
        for k, (level, seed) in enumerate(layouts):
            yield build_house(HouseConfig(level=level, seed=seed)).ground_truth
            report(bar, k + 1, len(layouts), f"{level} {seed}")

    with ProgressBar("layouts", enabled=not getattr(args, "json", False)) as bar:
        model = learn_room_types(truths(bar))
    seeds = {lv: [s for level, s in layouts if level == lv] for lv in levels}
    training = {"command": shlex.join(words), "levels": list(levels), "scenes": args.scenes,
                "seeds": {lv: [min(s), max(s)] for lv, s in seeds.items()},
                "held_out": [str(d) for d in args.held_out], "rooms": sum(model.rooms.values())}
    write_json(out, replace(model, training=training).to_dict())
    return {"what": "room-types", "out": str(out), **training,
            "types": dict(sorted(model.rooms.items())), "categories": len(model.categories)}


def _describe(r: dict[str, Any]) -> str:
    types = ", ".join(f"{t} {n}" for t, n in r["types"].items())
    return (f"room-type model from {r['rooms']} rooms of {r['scenes']} layouts per level "
            f"({', '.join(r['levels'])}), {r['categories']} categories: {types}\n  -> {r['out']}")


DESCRIBERS = {"room-types": _describe}
