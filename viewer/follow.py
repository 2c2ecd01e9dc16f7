"""Live view of a walk being recorded: re-read the growing MCAP every ~1.5 s, re-localize, redraw.

``sessions.load_walk`` recovers an unfinished MCAP (everything up to the recorder's last flush), so the
file can be read while ``magloc walk`` is still writing it.
"""

from __future__ import annotations

import contextlib
import logging
import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from collections.abc import Callable, Iterator

    import viser

    from .scene import ViewerState

log = logging.getLogger(__name__)

FOLLOW_INTERVAL_S = 1.5


class _SayOnce(logging.Filter):
    """Lets each distinct log message through once: a page re-localizes its walks at every reading of a
    growing file (and at every re-run), and the localizer's notes (a missing survey cell) would repeat."""

    def __init__(self) -> None:
        super().__init__()
        self.seen: set[tuple[str, int, str]] = set()

    def filter(self, record: logging.LogRecord) -> bool:
        key = (record.name, record.levelno, record.getMessage())
        if key in self.seen:
            return False
        self.seen.add(key)
        return True


@contextlib.contextmanager
def say_once() -> Iterator[None]:
    """While inside: every handler of the root logger shows each distinct message once."""
    filters = [(h, _SayOnce()) for h in logging.getLogger().handlers]  # one per handler: each says it once
    for h, once in filters:
        h.addFilter(once)
    try:
        yield
    finally:
        for h, once in filters:
            h.removeFilter(once)


class Follower:
    """Re-reads ``path`` whenever its size or modification time changes and puts it on ``state``.

    The walk is added to the page on the first successful reading (the file may not exist yet when the
    follower starts); later readings replace it and keep the timeline where it was.
    """

    def __init__(self, state: ViewerState, path: Path, *, interval_s: float = FOLLOW_INTERVAL_S) -> None:
        self.state = state
        self.path = Path(path)
        self.interval_s = interval_s
        self.readings = 0
        self.last_error = ""
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._signature: tuple[int, int] | None = None
        self._index: int | None = None

    def poll(self) -> bool:
        """Read the file once if it changed; returns True when the page was updated."""
        from sessions import load_walk
        from sessions.errors import MaglocError

        try:
            st = self.path.stat()
        except OSError:
            self.state.set_status(f"following {self.path.name}: waiting for the file")
            return False
        signature = (st.st_size, st.st_mtime_ns)
        if signature == self._signature:
            return False
        try:
            walk = load_walk(self.path, growing=True)
        except (MaglocError, OSError, ValueError, KeyError) as exc:
            message = f"{self.path}: cannot read yet: {exc}"
            if message != self.last_error:
                log.info("%s", message)  # normal before the recorder's first flush; shown on the page
            self.last_error = message
            self.state.set_status(f"following {self.path.name}: cannot read yet: {exc}")
            return False
        self._signature = signature
        self.last_error = ""
        if walk.n_samples < 2:
            self.state.set_status(f"following {self.path.name}: {walk.n_samples} sample(s) so far")
            return False
        self.state.set_status(
            f"following {self.path.name}: {walk.n_samples} samples, {walk.duration_s:.1f} s "
            f"(reading {self.readings + 1})"
        )
        if self._index is None:
            entry = self.state.add_walk_path(self.path, refresh=False, walk=walk, live=True)
            self._index = self.state.walks.index(entry)
            self.state.selected_walk = self._index
        self.state.replace_walk(self._index, walk)
        self.readings += 1
        return True

    def run(self) -> None:
        while not self._stop.is_set():
            t0 = time.monotonic()
            try:
                self.poll()
            except Exception:  # a follower must not die silently on one bad reading
                log.exception("follow: reading %s failed", self.path)
            self._stop.wait(max(0.0, self.interval_s - (time.monotonic() - t0)))

    def start(self) -> None:
        self._thread = threading.Thread(target=self.run, name="viewer-follow", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)


def follow(
    survey_path: str | Path,
    mcap_path: str | Path,
    server: viser.ViserServer,
    *,
    interval_s: float = FOLLOW_INTERVAL_S,
    stop: threading.Event | None = None,
    on_state: Callable[[ViewerState], None] | None = None,
) -> None:
    """Show ``survey_path`` on ``server`` and follow the growing walk ``mcap_path`` until ``stop`` is set.

    Blocks; run it in a thread beside a recorder (``magloc walk --view``).  ``on_state`` is called
    with the page's :class:`~viewer.scene.ViewerState` once it is built (to watch or drive it).
    """
    from .model import recordings_folder
    from .scene import ViewerState

    state = ViewerState(server, Path(survey_path), [], folder=recordings_folder())
    follower = Follower(state, Path(mcap_path), interval_s=interval_s)
    if on_state is not None:
        on_state(state)
    stop = stop or threading.Event()
    try:
        with say_once():
            while not stop.is_set():
                t0 = time.monotonic()
                follower.poll()
                stop.wait(max(0.0, interval_s - (time.monotonic() - t0)))
    finally:
        state.close()
