"""The ``hmamp`` command: ``hmamp <group> <command> [options]``.

Each area registers its own commands (``register(subparsers)`` in its ``commands`` module);
this module only builds the parser and turns a :class:`UserError` into one line and exit 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from typing import Callable, Sequence

from hmamp import __version__
from hmamp.errors import UserError

# Modules that contribute commands, in the order they appear in ``hmamp --help``.
COMMAND_MODULES = (
    "hmamp.motion.commands",
    "hmamp.sim.commands",
    "hmamp.train_commands",
    "hmamp.eval.commands",
    "hmamp.deploy.commands",
)


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one-line ``hmamp: error:`` messages."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise UserError(message, self.prog)


def add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--debug", action="store_true", help="show full tracebacks")


def build_parser() -> Parser:
    parser = Parser(prog="hmamp", description="Human-style tool use for robot arms (AMP + PPO).")
    parser.add_argument("--version", action="version", version=f"hmamp {__version__}")
    add_common(parser)
    sub = parser.add_subparsers(dest="group", metavar="<group>", required=True)
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as e:
            if e.name and e.name.startswith("hmamp"):
                continue  # an area not built yet
            raise
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    try:
        args = build_parser().parse_args(argv)
        func: Callable[[argparse.Namespace], int | None] = args.func
        return int(func(args) or 0)
    except UserError as e:
        if debug:
            raise
        print(f"hmamp: error: {e.line()}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # e.g. `hmamp motion inspect ... | head`
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:
        print("hmamp: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
