"""Starting and serving the viewer page (``magloc view``): the server, the URL, the error page, Ctrl-C.

Policy for bad files given on the command line: a bad walk is listed on the page with its error (and one
line on stderr); a bad survey leaves the server up with a page that shows the error and lets the user
open a survey from the recordings folder.  Only a server that cannot start at all is a CLI error.
"""

from __future__ import annotations

import contextlib
import logging
import signal
import sys
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

from . import model
from .errors import ViewerError

if TYPE_CHECKING:
    import viser

    from localizer.settings import LocalizerSettings

    from .scene import ViewerState

log = logging.getLogger(__name__)

LOOPBACK_HOSTS = ("127.0.0.1", "localhost", "::1")


def start_server(host: str = "127.0.0.1", port: int = 8080) -> viser.ViserServer:
    """A viser server bound to ``host`` (loopback by default) with the share button hidden.

    Port 0 asks the OS for a free port; a taken port is replaced by a later one; read the real one with
    ``server.get_port()``.  Binding anything but loopback logs a warning: the page has no authentication.
    """
    import viser

    _check_address(host, port)
    if host not in LOOPBACK_HOSTS:
        log.warning(
            "binding %s: anyone who can reach this address can open the page (no authentication)", host
        )
    try:
        with _own_origin_only(host):
            server = viser.ViserServer(host=host, port=port, verbose=False)
    except OSError as exc:
        raise ViewerError(f"cannot serve on {host}:{port}: {exc}") from None
    server.gui.configure_theme(show_share_button=False)
    return server


LOCAL_NAMES = ("127.0.0.1", "localhost", "[::1]")
"""The names a browser on this machine reaches a loopback viewer by."""


def request_refusal(host_header: str | None, origin: str | None, bind_host: str) -> str | None:
    """Why a request to the viewer is refused, or None.

    Binding loopback is not enough: any web page open in the user's browser can open
    ``ws://127.0.0.1:PORT``, and a DNS-rebinding page can even fetch the page under its own name.  So the
    ``Host`` must be one of this viewer's own names (the loopback names, or the address given to
    ``--host``), and a browser's ``Origin`` (sent with every websocket) must be the page's own,
    ``http://`` + that Host.  A client that sends no Origin is no web page and is let through."""
    names = {*LOCAL_NAMES, bind_host if ":" not in bind_host else f"[{bind_host}]"}
    if not host_header:
        return "no Host header"
    name = host_header.rsplit(":", 1)[0] if not host_header.endswith("]") else host_header
    if name.lower() not in names:
        return f"Host {host_header!r} is not this viewer's"
    if origin is not None and origin.rstrip("/").lower() != f"http://{host_header}".lower():
        return f"Origin {origin!r} is not this viewer's page (http://{host_header})"
    return None


@contextlib.contextmanager
def _own_origin_only(bind_host: str) -> Iterator[None]:
    """While viser starts its server, wrap the websockets ``serve`` it calls so that every request first
    passes :func:`request_refusal` (403 otherwise) — viser itself checks neither Host nor Origin."""
    import http

    import websockets.asyncio.server as ws_server
    from websockets.datastructures import Headers
    from websockets.http11 import Response

    original = ws_server.serve

    def serve(*args: Any, **kwargs: Any) -> Any:
        inner = kwargs.get("process_request")

        def process_request(connection: Any, request: Any) -> Any:
            hosts, origins = request.headers.get_all("Host"), request.headers.get_all("Origin")
            if len(hosts) != 1 or len(origins) > 1:
                why: str | None = f"{len(hosts)} Host and {len(origins)} Origin headers"
            else:
                why = request_refusal(hosts[0], origins[0] if origins else None, bind_host)
            if why is not None:
                log.warning("viewer: refused a request: %s", why)
                return Response(http.HTTPStatus.FORBIDDEN, "Forbidden", Headers(), b"forbidden\n")
            return inner(connection, request) if inner is not None else None

        kwargs["process_request"] = process_request
        return original(*args, **kwargs)

    ws_server.serve = serve  # type: ignore[assignment, misc]
    try:
        yield
    finally:
        ws_server.serve = original  # type: ignore[assignment, misc]


def _check_address(host: str, port: int) -> None:
    """Raise ViewerError unless ``host`` is an address of this machine that a socket can bind.

    viser retries port after port on *any* bind error and, when all fail, never returns from its
    constructor; an address that is not ours (or not an address) would hang ``magloc view``.  Binding
    port 0 tests the address alone (a taken port is fine: viser moves to the next one).
    """
    import socket

    try:
        infos = socket.getaddrinfo(host, None, type=socket.SOCK_STREAM)
    except (socket.gaierror, UnicodeError) as exc:
        raise ViewerError(f"cannot serve on {host}:{port}: {exc}") from None
    family, _, _, _, address = infos[0]
    with socket.socket(family, socket.SOCK_STREAM) as sock:
        try:
            sock.bind((address[0], 0, *address[2:]))
        except OSError as exc:
            raise ViewerError(f"cannot serve on {host}:{port}: {exc}") from None


def url_of(server: viser.ViserServer, host: str) -> str:
    shown = "127.0.0.1" if host in ("127.0.0.1", "localhost") else host
    if ":" in shown:
        shown = f"[{shown}]"
    return f"http://{shown}:{server.get_port()}/"


class SurveyErrorPage:
    """What the page shows when the survey could not be read: the error and a survey picker."""

    def __init__(
        self,
        server: viser.ViserServer,
        message: str,
        folder: Path,
        on_survey: Any,
    ) -> None:
        self.server = server
        self.folder = folder
        self._on_survey = on_survey
        gui = server.gui
        self.title = gui.add_markdown("### magloc view")
        self.notice = gui.add_markdown(f"**⚠ {message}**")
        names = [p.name for p in model.list_sessions(folder)]
        self.help = gui.add_markdown(f"Open a survey from `{folder}` ({len(names)} session file(s)):")
        self.dropdown = gui.add_dropdown(
            "Survey", ["(choose a file)", *names], initial_value="(choose a file)"
        )
        self.button = gui.add_button("open survey")
        self.button.on_click(lambda _: self.open(str(self.dropdown.value)))

    def open(self, name: str) -> None:
        listed = {p.name: p for p in model.list_sessions(self.folder)}
        if name not in listed:
            self.notice.content = f"**⚠ {name!r} is not a session file in {self.folder}**"
            return
        try:
            model.load_floor_checked(listed[name])  # a corridor or a floor
        except ViewerError as exc:
            self.notice.content = f"**⚠ {exc}**"
            log.error("%s", exc)
            return
        for h in (self.title, self.notice, self.help, self.dropdown, self.button):
            h.remove()
        self._on_survey(listed[name])


def build_page(
    server: viser.ViserServer,
    survey_path: Path,
    walk_paths: list[Path],
    *,
    folder: Path,
    settings: LocalizerSettings | None = None,
    on_state: Any = None,
) -> ViewerState | None:
    """The viewer state on ``server`` — a corridor's page, or a floor's for a floor survey of several
    corridors (:mod:`viewer.floor_page`) — or the error page (and None) when the survey is bad.

    A survey of the other kind opened from the page's file picker replaces the page by a new one of its
    kind, with the same walks and settings (``on_state`` is called with each page made)."""
    from .floor_page import page_class

    def make(path: Path, walks: list[Path], page_settings: LocalizerSettings | None) -> ViewerState:
        state = page_class(path)(server, path, walks, folder=folder, settings=page_settings)

        def replace(new_path: Path) -> None:
            page_class(new_path)  # a bad file: ViewerError, and this page stays
            state.close()
            server.gui.reset()
            server.scene.reset()
            make(new_path, [e.path for e in state.walks], state.settings)

        state.replace_page = replace
        if on_state is not None:
            on_state(state)
        return state

    try:
        return make(survey_path, walk_paths, settings)
    except ViewerError as exc:
        log.error("%s", exc)
        SurveyErrorPage(server, str(exc), folder, lambda path: make(path, walk_paths, settings))
        return None


def run_view(
    survey: str,
    walks: list[str],
    *,
    host: str = "127.0.0.1",
    port: int = 8080,
    folder: str | None = None,
    follow_path: str | None = None,
    settings: LocalizerSettings | None = None,
    stop: threading.Event | None = None,
    banner: str = "magloc view",
) -> int:
    """Serve the page until Ctrl-C / SIGTERM (or ``stop``); prints the URL first."""
    from .follow import Follower, say_once

    folder_path = model.recordings_folder(folder)
    stop = stop or threading.Event()
    server = start_server(host, port)
    followers: list[Follower] = []
    pages: list[ViewerState] = []

    def on_state(state: ViewerState) -> None:
        pages.append(state)  # the last is the page shown (another replaces it: see build_page)
        for old in followers:
            old.stop()
        if follow_path is not None:
            f = Follower(state, Path(follow_path))
            f.start()
            followers.append(f)

    walk_paths = [Path(w) for w in walks]
    build_page(
        server,
        Path(survey),
        walk_paths,
        folder=folder_path,
        settings=settings,
        on_state=on_state,
    )
    previous = None
    if threading.current_thread() is threading.main_thread():  # before the URL: a reader may signal at once
        previous = signal.signal(signal.SIGTERM, lambda signum, frame: stop.set())
    print(f"{banner}: serving {url_of(server, host)} (Ctrl-C to stop)", flush=True)
    try:
        with say_once():
            while not stop.wait(0.5):
                pass
    except KeyboardInterrupt:
        print(f"{banner}: stopped", file=sys.stderr)
    finally:
        for f in followers:
            f.stop()
        if pages:
            pages[-1].close()
        server.stop()
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
    return 0
