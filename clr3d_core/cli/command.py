"""What a subcommand is, and the pieces every subcommand shares (progress bar, output).

A subcommand is a :class:`Command`: ``add_arguments`` fills its argparse parser, ``run`` does the
work and returns a JSON-serialisable dict of results (or None), and ``describe`` turns that dict
into the text a person reads. With ``--json`` the dict itself is printed as one JSON object on
stdout; progress bars and logs always go to stderr.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

Result = dict[str, Any] | None


@dataclass(frozen=True)
class Command:
    name: str
    help: str
    add_arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], Result]
    describe: Callable[[dict[str, Any]], str] | None = None
    json_output: bool = True
    rest: str | None = None
    """The destination of a last positional that takes any number of words (``nargs="*"``):
    words given after an option ("clr3d ask SCENE --json 'How many chairs?'") join it, where
    argparse alone would call them unrecognized."""


class ProgressBar:
    """A :class:`~clr3d_core.jobs.Progress` that draws a tqdm bar on stderr."""

    def __init__(self, desc: str, enabled: bool = True) -> None:
        self._desc = desc
        self._enabled = enabled
        self._bar = None

    def __call__(self, done: int, total: int, message: str = "") -> None:
        if not self._enabled:
            return
        from tqdm import tqdm

        if self._bar is None:
            self._bar = tqdm(total=total, desc=self._desc, file=sys.stderr, leave=True,
                             dynamic_ncols=True)
        if self._bar.total != total:
            self._bar.total = total
        if message:
            self._bar.set_postfix_str(message, refresh=False)
        # update() redraws at most every mininterval seconds; the last step always shows.
        self._bar.update(done - self._bar.n)
        if done >= total:
            self._bar.refresh()

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __enter__(self) -> "ProgressBar":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def add_json_flag(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true",
                        help="print one JSON object with the results on stdout "
                             "(progress and logs go to stderr)")


def json_out(args: argparse.Namespace):
    """``args.out`` as the model file of a trainer that writes JSON: it must name a ``.json``
    file that does not exist unless ``args.force`` (InputError / OutputExistsError naming it)."""
    from pathlib import Path

    from ..errors import InputError, OutputExistsError

    out = Path(args.out)
    if out.suffix != ".json":
        raise InputError("--out must name a .json file", out)
    if out.exists() and not args.force:
        raise OutputExistsError("already exists (use --force to replace it)", out)
    return out


def weights_out(args: argparse.Namespace):
    """``args.out`` as the weights path of a trainer: it must name a ``.pt`` file, and neither
    it nor the ``.json`` beside it may exist unless ``args.force`` (InputError /
    OutputExistsError naming the file)."""
    from pathlib import Path

    from ..errors import InputError, OutputExistsError

    out = Path(args.out)
    if out.suffix != ".pt":
        raise InputError("--out must name a .pt file", out)
    for p in (out, out.with_suffix(".json")):
        if p.exists() and not args.force:
            raise OutputExistsError("already exists (use --force to replace it)", p)
    return out
