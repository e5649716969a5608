"""The ``gacar`` command line: one sub-command per module in :mod:`gacar.commands`.

Each command module exposes ``register(subparsers)``, which adds its parser and sets
``run=<callable(args) -> int>`` as a default. Errors a user can cause (bad options, bad
values, unreadable files) are printed as one line on stderr with exit code 2, never as a
traceback. One line, always: the message is made one line, and warnings raised while the
command ran are folded into it (gacar's own, :class:`~gacar.errors.GacarWarning`) or
dropped (numpy's and other libraries', which an error makes noise); a command that
succeeds prints each warning it raised as one line of its own.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import warnings
from collections.abc import Sequence

from gacar._core import __version__
from gacar.errors import GacarError, GacarWarning

#: Sub-command modules, in the order ``gacar --help`` lists them.
COMMANDS = ("train", "watch", "terrain", "plot", "replay", "test", "formats")


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line, not usage plus message."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {one_line(message)} (see '{self.prog} --help')\n")


def one_line(text: str) -> str:
    """``text`` with every run of white space, line breaks included, made one space."""
    return " ".join(text.split())


def error_line(command: str, message: str, caught: list[warnings.WarningMessage]) -> str:
    """The one line an error is: ``message``, then gacar's own warnings raised before it
    (each once), folded in; other warnings are dropped."""
    folded = list(
        dict.fromkeys(
            one_line(str(w.message)) for w in caught if issubclass(w.category, GacarWarning)
        )
    )
    line = f"gacar {command}: error: {one_line(message)}"
    return line + (f" (warned before it: {'; '.join(folded)})" if folded else "")


#: What ``gacar --help`` says first.
DESCRIPTION = (
    "Evolve neural-network drivers on procedurally generated roads, test, replay and plot them."
)


def build_parser() -> argparse.ArgumentParser:
    """The full parser with every available sub-command."""
    parser = _Parser(prog="gacar", description=DESCRIPTION)
    parser.add_argument("--version", action="version", version=f"gacar {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMANDS:
        try:
            module = importlib.import_module(f"gacar.commands.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"gacar.commands.{name}":
                raise
            continue
        module.register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``gacar`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    caught: list[warnings.WarningMessage] = []
    failed = False
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", GacarWarning)
            code = int(args.run(args) or 0)
    except (GacarError, ValueError, OSError, RecursionError, OverflowError) as exc:
        failed = True
        print(error_line(args.command, str(exc) or type(exc).__name__, caught), file=sys.stderr)
        return 2
    except MemoryError:
        failed = True
        print(error_line(args.command, "out of memory", caught), file=sys.stderr)
        return 2
    finally:
        for warning in [] if failed else caught:
            print(
                f"gacar {args.command}: warning: {one_line(str(warning.message))}", file=sys.stderr
            )
    return code


if __name__ == "__main__":
    sys.exit(main())
