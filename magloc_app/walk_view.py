"""``magloc walk --view SURVEY``: the recorder's walk command, followed live in the browser.

The recorder never imports the viewer; this module adds ``--view`` to the recorder's ``walk`` subparser
and runs the viewer's follower beside the recording.
"""

from __future__ import annotations

import argparse


def extend_walk(sub: argparse._SubParsersAction) -> None:
    """Give ``magloc walk`` a ``--view SURVEY`` option: the page follows the MCAP being written."""
    from viewer.cli import port_number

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
        return record_and_view(args, record)

    walk.set_defaults(func=walk_with_view)


def record_and_view(args: argparse.Namespace, record) -> int:  # noqa: ANN001 - the recorder's handler
    """Serve the page following ``args.out`` against ``args.view`` while ``record(args)`` records."""
    import threading

    from sessions import load_survey
    from sessions.outputs import check_output
    from viewer.app import start_server
    from viewer.follow import follow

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
