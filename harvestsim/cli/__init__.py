"""The ``harvestsim`` command line: parses arguments and calls the library; nothing else lives here.

Each sub-command is a module in this package with ``register(subparsers)``; a user mistake raised as
:class:`harvestsim.errors.UserInputError` (or a missing file) becomes one line on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from harvestsim.errors import UserInputError

from . import activity as _activity
from . import benchmark as _benchmark
from . import calibrate as _calibrate
from . import detector as _detector
from . import evaluate as _evaluate
from . import generate as _generate
from . import import_cvat as _import_cvat
from . import library as _library
from . import perceive as _perceive
from . import reproduce_paper as _reproduce_paper
from . import sweep_perception as _sweep_perception
from . import sweep_robots as _sweep_robots
from . import train as _train
from . import tune as _tune

# Sub-command modules, in the order `--help` lists them. Later issues append theirs here.
_COMMANDS = [
    _benchmark,
    _evaluate,
    _sweep_perception,
    _sweep_robots,
    _library,
    _reproduce_paper,
    _perceive,
    _calibrate,
    _generate,
    _import_cvat,
    _train,
    _tune,
    _detector,
    _activity,
]


class _ArgumentParser(argparse.ArgumentParser):
    """argparse that reports errors in one line and exits with code 2 (argparse's own convention)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _ArgumentParser(
        prog="harvestsim",
        description="Testbed for scheduling tray-transport robots around human fruit pickers.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=_ArgumentParser)
    for module in _COMMANDS:
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # a usage error (exit 2, one line already printed) or --help (exit 0)
        return int(exc.code or 0)
    try:
        return int(args.handler(args) or 0)
    except (UserInputError, FileNotFoundError, NotADirectoryError, IsADirectoryError, PermissionError,
            FileExistsError) as exc:
        message = str(exc) if not isinstance(exc, OSError) or not exc.filename else f"{exc.filename}: {exc.strerror}"
        print(f"harvestsim {args.command}: error: {message}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"harvestsim {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
