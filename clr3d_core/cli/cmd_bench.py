"""``clr3d bench NAME ...``: run a registered benchmark and print its figures.

The benchmarks are listed in :mod:`clr3d_core.eval.registry`; each adds its own options
(including ``--json``) to its sub-command.
"""

from __future__ import annotations

import argparse
from typing import Any

from .command import Command, add_json_flag


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from ..eval.registry import benchmarks

    sub = parser.add_subparsers(dest="benchmark", metavar="NAME", title="benchmarks",
                                required=True)
    for name, bench in sorted(benchmarks().items()):
        p = sub.add_parser(name, help=bench.help, description=bench.help)
        bench.add_arguments(p)
        add_json_flag(p)
        p.set_defaults(_benchmark=bench)


def run(args: argparse.Namespace) -> dict[str, Any]:
    return {"benchmark": args._benchmark.name, **args._benchmark.run(args)}


def describe(result: dict[str, Any]) -> str:
    from ..eval.registry import benchmarks

    bench = benchmarks()[result["benchmark"]]
    if bench.describe is not None:
        return bench.describe(result)
    return "\n".join(f"{k}: {v}" for k, v in result.items())


COMMAND = Command(name="bench", help="run a benchmark on a scene folder and print its figures "
                                     "(clr3d bench NAME --help)",
                  add_arguments=add_arguments, run=run, describe=describe, json_output=False)
