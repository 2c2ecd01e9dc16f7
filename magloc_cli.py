"""The ``magloc`` command: a thin dispatcher over the packages' own subcommands.

Each package owns its subcommands in ``<package>/cli.py`` through a ``register(subparsers)`` function;
this module only joins them and turns every expected error into one line on stderr and a non-zero exit.
"""

from __future__ import annotations

import os

# magloc's matrix products are many small ones (a segment's points × a chunk of windows): OpenBLAS's
# threads cost more than they give there — one floor search of 6 corridors took 17.8 ms with 2 threads
# and 2.4 ms with 1 on this 2-core machine (localizer.bench.bench_floor_search, one run each). Set
# before numpy is first imported; an OPENBLAS_NUM_THREADS given by the user wins.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import importlib
import logging
import sys
import typing

# Nothing heavy is imported at module level: numpy, h5py, scipy and viser come in with the packages'
# ``cli`` modules inside main(), where a Ctrl-C during those imports is one line, not a traceback.

# Packages whose ``cli.register`` adds subcommands, in the order they appear in ``magloc --help``;
# ``magloc_app`` (the cross-package wiring: demo, bench, walk --view) comes last.
_PACKAGES = ("sessions", "recorder", "localizer", "viewer", "magloc_app")

EXIT_ERROR = 2
EXIT_INTERRUPTED = 130


class _Parser(argparse.ArgumentParser):
    """argparse with its usage errors as one line (the usage block stays behind ``--help``)."""

    def error(self, message: str) -> typing.NoReturn:
        self.exit(EXIT_ERROR, f"{self.prog}: error: {message} (see {self.prog} --help)\n")

    def parse_known_args(self, args=None, namespace=None):  # type: ignore[no-untyped-def, override]
        """A subcommand reports its own extra arguments (``magloc session info: error: …``); a value that
        starts with '-' follows its option (``--hard-iron -0.3,0.7,-0.2``: sessions.cli_values)."""
        from sessions.cli_values import join_negative_values

        args = join_negative_values(sys.argv[1:] if args is None else list(args))
        namespace, extras = super().parse_known_args(args, namespace)
        if extras and self.prog != "magloc":
            self.error(f"unrecognized arguments: {' '.join(extras)}")
        return namespace, extras


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="magloc",
        description="Indoor localization from ambient magnetic fields: record, simulate, localize, view.",
    )
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output on stderr")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in _PACKAGES:
        importlib.import_module(f"{name}.cli").register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    try:
        return _main(argv)
    except KeyboardInterrupt:  # while the packages import (a second or more on a busy machine)
        words = [a for a in (sys.argv[1:] if argv is None else argv) if not a.startswith("-")]
        print(f"magloc{' ' + words[0] if words else ''}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


def _main(argv: list[str] | None) -> int:
    from sessions.errors import MaglocError

    parser = build_parser()
    args = parser.parse_args(argv)
    level = logging.WARNING - 10 * min(args.verbose, 2)
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s", stream=sys.stderr)
    try:
        result = args.func(args)
    except MaglocError as exc:
        print(f"magloc {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_ERROR
    except KeyboardInterrupt:
        print(f"magloc {args.command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        return 0
    except OSError as exc:
        print(f"magloc {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_ERROR
    return int(result or 0)


if __name__ == "__main__":
    sys.exit(main())
