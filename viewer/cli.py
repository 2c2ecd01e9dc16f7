"""Subcommands owned by the viewer package: ``view`` and ``demo``."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("view", help="browse a survey and walks (and their localization) in a web page")
    p.add_argument("survey", help="survey file (HDF5)")
    p.add_argument("walks", nargs="*", help="walk files (HDF5 or MCAP)")
    p.add_argument("--host", default="127.0.0.1", help="address to bind (default: loopback only)")
    p.add_argument("--port", type=int, default=8080, help="port (0: any free port; taken: the next one)")
    p.add_argument("--folder", help="folder whose session files the page may list")
    p.add_argument("--follow", metavar="W.mcap", help="a growing MCAP walk to re-read every ~1.5 s")
    p.set_defaults(func=_view)


def _view(args: argparse.Namespace) -> int:
    from .errors import ViewerError

    raise ViewerError("the viewer is not built yet")
