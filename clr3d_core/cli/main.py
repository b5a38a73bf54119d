"""Entry point of the ``clr3d`` command.

Exit codes: 0 success, 2 bad input (an :class:`~clr3d_core.errors.InputError`, whose message
names the file and the problem, or a bad command line), 1 anything else. Ctrl-C exits with 130.
"""

from __future__ import annotations

import argparse
import importlib
import json
import logging
import sys

from .. import __version__
from ..errors import Cancelled, InputError
from .command import Command, add_json_flag

# Subcommand modules in the order ``clr3d --help`` lists them; each defines ``COMMAND``.
COMMAND_MODULES = (
    "info",
    "generate",
    "dataset",
    "demo",
    "fit",
    "poses",
    "bench",
    "segment",
    "train",
    "ground",
    "prepare",
    "ask",
    "eval",
    "batch",
    "render",
    "export",
)

log = logging.getLogger("clr3d")


def load_commands() -> list[Command]:
    return [importlib.import_module(f"{__package__}.cmd_{name}").COMMAND for name in COMMAND_MODULES]


def build_parser(commands: list[Command]) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="clr3d",
        description="CLR3D: learn 3D concepts from multi-view images of indoor scenes and answer "
                    "questions about them. Run 'clr3d COMMAND --help' for the options of a command.",
    )
    parser.add_argument("--version", action="version", version=f"clr3d {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="show debug logs on stderr")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", title="commands")
    for cmd in commands:
        p = sub.add_parser(cmd.name, help=cmd.help, description=cmd.help)
        cmd.add_arguments(p)
        if cmd.json_output:
            add_json_flag(p)
        p.set_defaults(_command=cmd)
    return parser


def main(argv: list[str] | None = None) -> int:
    commands = load_commands()
    parser = build_parser(commands)
    args, extra = parser.parse_known_args(argv)
    rest = getattr(getattr(args, "_command", None), "rest", None)
    if rest is not None:  # words after the options join the command's last positional
        words = extra[:next((i for i, w in enumerate(extra) if w.startswith("-")), len(extra))]
        setattr(args, rest, [*getattr(args, rest), *words])
        extra = extra[len(words):]
    if extra:
        parser.error(f"unrecognized arguments: {' '.join(extra)}")
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO,
                        format="%(levelname)s %(name)s: %(message)s", stream=sys.stderr)
    if args.command is None:
        parser.print_help()
        return 2
    cmd: Command = args._command
    try:
        result = cmd.run(args)
    except InputError as exc:
        print(f"clr3d {cmd.name}: error: {exc}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, Cancelled):
        print(f"clr3d {cmd.name}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - the CLI reports every failure, tracebacks with -v
        log.debug("traceback", exc_info=True)
        print(f"clr3d {cmd.name}: failed: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1
    if result is not None:
        if getattr(args, "json", False):
            sys.stdout.write(json.dumps(result) + "\n")
        elif cmd.describe is not None:
            sys.stdout.write(cmd.describe(result).rstrip("\n") + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
