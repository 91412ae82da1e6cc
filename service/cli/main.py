"""The ``gearcm`` command line: one explicit list of verb groups, each a module of this package.

Every verb module has ``register(subparsers)``; a handler returns an exit code. Errors of our own packages
(:class:`simcore.SimcoreError`, :class:`classifier.ClassifierError`, :class:`service.exceptions.ServiceError`)
are bad input or a state the user can change: they are printed as one line naming the problem (exit 2).
Anything else is a bug and shows its traceback.
"""

from __future__ import annotations

import argparse
import sys

from classifier import ClassifierError
from service.exceptions import ServiceError
from simcore import SimcoreError

from . import assets, datasets, models, recording, replay, reproduce, serve, simulate, studies

#: Every verb group, in the order of ``gearcm --help``.
VERB_GROUPS = (simulate, reproduce, recording, datasets, models, assets, serve, replay, studies)

#: The package errors that are the user's to fix; anything else is a bug.
USER_ERRORS: tuple[type[BaseException], ...] = (SimcoreError, ClassifierError, ServiceError)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="gearcm",
        description="Gear condition monitoring: simulate, generate datasets, train, diagnose, replay, serve.",
    )
    parser.add_argument("--version", action="store_true", help="print the software version and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for module in VERB_GROUPS:
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.version:
        from service import __version__

        print(__version__)
        return 0
    if not getattr(args, "func", None):
        parser.print_help()
        return 1
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except USER_ERRORS as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
