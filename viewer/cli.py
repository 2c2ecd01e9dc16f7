"""Subcommands owned by the viewer package: ``view`` and ``demo`` (docs/viewer.md, docs/demo.md)."""

from __future__ import annotations

import argparse

from localizer.cli import add_settings_arguments, settings_and_profile_from_args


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

    _extend_walk(sub)


def _extend_walk(sub: argparse._SubParsersAction) -> None:
    """Give the recorder's ``magloc walk`` a ``--view SURVEY`` option: the page follows the MCAP being
    written (the viewer extends the recorder's command; the recorder never imports the viewer)."""
    walk = sub.choices.get("walk")
    if walk is None:
        return
    walk.add_argument(
        "--view", metavar="SURVEY", help="follow the recording live in the browser against SURVEY"
    )
    walk.add_argument(
        "--view-port", type=port_number, default=8080, help="viewer port for --view (0 = any free port)"
    )
    record = walk.get_default("func")

    def walk_with_view(args: argparse.Namespace) -> int:
        if not args.view:
            return int(record(args) or 0)
        import threading

        from sessions import load_survey
        from sessions.outputs import check_output

        from .app import start_server
        from .follow import follow

        check_output(args.out, (), args.overwrite, writes="MCAP")  # before the page shows an old file
        load_survey(args.view)  # a bad survey is one clear line before anything is recorded
        server = start_server(port=args.view_port)
        print(f"viewer: http://127.0.0.1:{server.get_port()}/ (following {args.out})", flush=True)
        stop = threading.Event()
        thread = threading.Thread(
            target=follow, args=(args.view, args.out, server), kwargs={"stop": stop}, daemon=True
        )
        thread.start()
        try:
            return int(record(args) or 0)
        finally:
            stop.set()
            thread.join(timeout=5)
            server.stop()

    walk.set_defaults(func=walk_with_view)


def _view(args: argparse.Namespace) -> int:
    from pathlib import Path

    from sessions import SessionError

    from .app import run_view

    # A path that is not there is a typo: say so and stop. A file that is there but cannot be read keeps
    # the server up with the error and the folder's picker on the page (docs/viewer.md).
    if not Path(args.survey).exists():
        raise SessionError(args.survey, "no such file (the survey to view)")
    if args.folder is not None and not Path(args.folder).is_dir():
        raise SessionError(args.folder, "no such folder (--folder)")
    settings, profile = settings_and_profile_from_args(args)
    return run_view(
        args.survey,
        args.walks,
        host=args.host,
        port=args.port,
        folder=args.folder,
        follow_path=args.follow,
        settings=settings,
        profile=profile,
    )


def _demo(args: argparse.Namespace) -> int:
    from .demo import run_demo

    return run_demo(
        out=args.out, fast=args.fast, view=not args.no_view, port=args.port, simulated=args.simulated
    )
