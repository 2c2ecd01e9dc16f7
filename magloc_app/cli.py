"""Subcommands of the top-level wiring: ``demo``, ``bench``, and ``--view`` on the recorder's ``walk``."""

from __future__ import annotations

import argparse

from sessions.cli_values import add_json, print_json


def register(sub: argparse._SubParsersAction) -> None:
    from viewer.cli import port_number

    from .walk_view import extend_walk

    d = sub.add_parser("demo", help="the whole tool with no hardware: emulate, record, localize, view")
    d.add_argument("--out", help="recordings folder (default $MAGLOC_RECORDINGS or ./recordings)")
    d.add_argument("--fast", action="store_true", help="a short non-interactive run (CI): small, no viewer")
    d.add_argument("--no-view", action="store_true", help="do not start the viewer at the end")
    d.add_argument(
        "--port", type=port_number, default=8080, help="viewer port (default 8080; 0 = any free port)"
    )
    d.add_argument(
        "--simulated",
        action="store_true",
        help="make the sessions with the simulator, not through the emulator",
    )
    d.set_defaults(func=_demo)

    b = sub.add_parser("bench", help="speed of the segment search, of a 1-hour walk, and of the Xbus decoder")
    add_json(b)
    b.add_argument("--quick", action="store_true", help="shorter measurements (for tests)")
    b.set_defaults(func=_bench)

    extend_walk(sub)


def _demo(args: argparse.Namespace) -> int:
    from .demo import run_demo

    return run_demo(
        out=args.out, fast=args.fast, view=not args.no_view, port=args.port, simulated=args.simulated
    )


def _bench(args: argparse.Namespace) -> int:
    from .bench import run_bench

    result = run_bench(quick=args.quick)
    if args.json:
        print_json(result)
    else:
        for key, value in result.items():
            print(f"{key:36s} {value:.4g}" if isinstance(value, float) else f"{key:36s} {value}")
    return 0
