"""``clr3d train size-prior DATASET [DATASET ...]``: learn the per-category size prior the
default instance method splits touching objects with (:mod:`clr3d_core.segment.prior`).

The prior is measured on the ground truth of the datasets' ``--split`` scenes (default
``train``): each instance's footprint area, footprint long side and height on its mesh
voxelised at ``--voxel`` metres (:func:`clr3d_core.eval.segment_bench.learn_prior`, the same
measurement ``clr3d bench segment`` learns its prior with). The JSON it writes is a
:class:`~clr3d_core.segment.SizePrior` (``SizePrior.load``; ``voxel`` records the lattice, see
:meth:`~clr3d_core.segment.SizePrior.at_voxel`) with a ``training`` record: the command, the
datasets, the held-out datasets, the split, the scene count and the voxel. Shipped as
``assets/models/size_prior.json`` it becomes the product's default prior.
"""

from __future__ import annotations

import argparse
import shlex
from pathlib import Path
from typing import Any

from .command import ProgressBar, add_json_flag, json_out

TRAIN_SPLITS = ("train", "val")


def add_parsers(sub) -> None:
    """Add the ``size-prior`` sub-command to the ``train`` sub-parsers."""
    q = sub.add_parser("size-prior",
                       help="the per-category size prior of the default instance method "
                            "(footprints, long sides, heights of ground-truth instances)",
                       description="Learn the size prior from the ground truth of generated "
                                   "datasets' training scenes: every instance's footprint "
                                   "area, long side and height on its mesh voxelised at "
                                   "--voxel metres.")
    q.add_argument("datasets", nargs="+", metavar="DATASET",
                   help="dataset folders written by 'clr3d dataset' (their --split scenes are "
                        "measured)")
    q.add_argument("--split", action="append", choices=TRAIN_SPLITS, default=None,
                   help="split measured (default train; repeatable: --split train --split val)")
    q.add_argument("--held-out", action="append", default=[], metavar="DATASET",
                   help="a dataset whose test split must not be trained on: a dataset holding "
                        "one of its scenes is refused; repeatable")
    q.add_argument("--voxel", type=float, default=0.04, metavar="M",
                   help="lattice the sizes are measured on, metres (default 0.04, the fast "
                        "field preset's; other lattices get it converted, SizePrior.at_voxel)")
    q.add_argument("--max-scenes", type=int, default=0, metavar="N",
                   help="use only the first N scenes (0: all)")
    q.add_argument("--out", default="size_prior.json", help="prior JSON file "
                                                           "(default: %(default)s)")
    q.add_argument("--force", action="store_true", help="replace an existing --out file")
    add_json_flag(q)
    q.set_defaults(_train=_run)


def training_scenes(datasets: list[str], held_out: list[str], splits: tuple[str, ...]
                    ) -> list[Path]:
    """Scene folders of ``splits`` of ``datasets``; InputError naming the dataset when one of
    them holds a scene of a ``held_out`` dataset's test split (the check every trainer makes,
    :func:`~clr3d_core.datagen.dataset.refuse_held_out`), or when there is no scene."""
    from ..datagen.dataset import dataset_scene_dirs, read_splits, refuse_held_out
    from ..errors import InputError

    refuse_held_out(datasets, held_out, "test", "a --held-out dataset", "train on other scenes")
    scenes: list[Path] = []
    for ds in datasets:
        have = read_splits(ds)
        scenes += dataset_scene_dirs(ds, tuple(s for s in splits if s in have))
    if not scenes:
        raise InputError(f"no scene in the {'/'.join(splits)} split of the given datasets",
                         Path(datasets[0]))
    return scenes


def command_line(args: argparse.Namespace, splits: tuple[str, ...]) -> str:
    """The ``clr3d train size-prior`` command that reproduces ``args``."""
    words = ["clr3d", "train", "size-prior", *map(str, args.datasets)]
    for split in splits:
        words += ["--split", split]
    for ds in args.held_out:
        words += ["--held-out", str(ds)]
    words += ["--voxel", f"{args.voxel:g}"]
    if args.max_scenes:
        words += ["--max-scenes", str(args.max_scenes)]
    words += ["--out", str(args.out)]
    return shlex.join(words)


def _run(args: argparse.Namespace) -> dict[str, Any]:
    from ..errors import InputError
    from ..eval.segment_bench import learn_prior
    from ..storage import write_json

    out = json_out(args)
    if not args.voxel > 0:
        raise InputError(f"--voxel must be positive, got {args.voxel}")
    if args.max_scenes < 0:
        raise InputError(f"--max-scenes must be >= 0, got {args.max_scenes}")
    splits = tuple(dict.fromkeys(args.split or ("train",)))
    scenes = training_scenes(args.datasets, args.held_out, splits)
    if args.max_scenes:
        scenes = scenes[:args.max_scenes]
    with ProgressBar("scenes", enabled=not getattr(args, "json", False)) as bar:
        prior = learn_prior(scenes, len(scenes), args.voxel, progress=bar)
    training = {"command": command_line(args, splits),
                "datasets": [str(d) for d in args.datasets],
                "held_out": [str(d) for d in args.held_out], "splits": list(splits),
                "scenes": len(scenes), "voxel": args.voxel}
    write_json(out, {**prior.to_dict(), "training": training})
    return {"what": "size-prior", "out": str(out), **training,
            "categories": len(prior.counts), "instances": sum(prior.counts.values()),
            "spread": round(prior.spread, 4)}


def _describe(r: dict[str, Any]) -> str:
    return (f"size prior of {r['categories']} categories from {r['instances']} instances of "
            f"{r['scenes']} scenes ({', '.join(r['splits'])} of {len(r['datasets'])} datasets) "
            f"at {r['voxel']:g} m voxels, spread {r['spread']}\n  -> {r['out']}")


DESCRIBERS = {"size-prior": _describe}
