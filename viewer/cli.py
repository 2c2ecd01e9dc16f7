"""Subcommands owned by the viewer package: ``view`` (docs/viewer.md)."""

from __future__ import annotations

import argparse

from localizer.cli import add_settings_arguments, settings_from_args


def port_number(text: str) -> int:
    """An argparse type: a TCP port, 0..65535 (0 = any free port)."""
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a port number, got {text!r}") from None
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"a port is 0..65535, got {port}")
    return port


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("view", help="inspect a survey, walks and their localization in a web page")
    p.add_argument("survey", help="survey file (HDF5)")
    p.add_argument("walks", nargs="*", help="walk files (HDF5 or MCAP)")
    p.add_argument(
        "--host", default="127.0.0.1", help="address to bind (default 127.0.0.1: this machine only)"
    )
    p.add_argument("--port", type=port_number, default=8080, help="port (default 8080; 0 = any free port)")
    p.add_argument(
        "--folder", help="folder the page's file picker lists (default $MAGLOC_RECORDINGS or ./recordings)"
    )
    p.add_argument("--follow", metavar="W.mcap", help="a walk being recorded: re-read it every ~1.5 s")
    add_settings_arguments(p)  # --profile, --config, --track and every setting, as for localize
    p.set_defaults(func=_view)


def _view(args: argparse.Namespace) -> int:
    from pathlib import Path

    from sessions import SessionError

    from .app import run_view

    # A path that is not there is a typo: say so and stop. A file that is there but cannot be read keeps
    # the server up with the error and the folder's picker on the page (docs/viewer.md).
    if not Path(args.survey).exists():
        raise SessionError(args.survey, "no such file (the survey to view)")
    if args.folder is not None and not Path(args.folder).is_dir():
        what = "is not a folder" if Path(args.folder).exists() else "no such folder"
        raise SessionError(args.folder, f"{what} (--folder)")
    settings = settings_from_args(args)
    return run_view(
        args.survey,
        args.walks,
        host=args.host,
        port=args.port,
        folder=args.folder,
        follow_path=args.follow,
        settings=settings,
    )
