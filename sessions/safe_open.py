"""Opening session files safely: only regular files, and HDF5 reads that cannot crash or hang magloc.

Two guards, used by every reader in :mod:`sessions`:

- :func:`regular_file` refuses anything but a regular file (a directory, a FIFO, a device, a socket, a
  symbolic-link loop or a dangling link), each with one line naming what it is.  It never opens the path,
  so a FIFO cannot block it.
- :func:`run_guarded` runs an HDF5 read in a **forked child** of the current process with a time limit
  and hands back its result (pickled through a pipe).  A damaged HDF5 file can make the HDF5 library
  dereference garbage (SIGSEGV) or loop forever; in the child that becomes one :class:`SessionError` line
  in the parent.  Files this process wrote itself (:func:`trust`) are read in-process, without the fork.

The fork costs a few milliseconds (no interpreter start: the child is a copy of this process); see
docs/formats.md ("Damage").  ``MAGLOC_HDF5_TIMEOUT_S`` overrides the time limit (default: 10 s plus 1 s
per 10 MB of file).
"""

from __future__ import annotations

import errno
import faulthandler
import logging
import os
import pickle
import select
import signal
import stat
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

from .errors import SessionError

T = TypeVar("T")

_BASE_TIMEOUT_S = 10.0
_BYTES_PER_EXTRA_S = 10_000_000

_trusted: dict[str, tuple[int, int, int, int]] = {}
"""Files written by this process: real path -> (device, inode, size, mtime_ns) when written."""


def _kind_of_mode(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "is a directory, not a session file"
    if stat.S_ISFIFO(mode):
        return "is a FIFO (named pipe), not a session file"
    if stat.S_ISCHR(mode):
        return "is a character device, not a session file"
    if stat.S_ISBLK(mode):
        return "is a block device, not a session file"
    if stat.S_ISSOCK(mode):
        return "is a socket, not a session file"
    return "is not a regular file"


def regular_file(path: str | os.PathLike[str]) -> Path:
    """``path`` as a :class:`Path` if it names a regular file (symbolic links followed); else a
    :class:`SessionError` saying what it is.  Never opens the file."""
    p = Path(path)
    try:
        st = os.stat(p)
    except FileNotFoundError:
        if os.path.islink(p):
            raise SessionError(p, "is a dangling symbolic link (its target does not exist)") from None
        raise SessionError(p, "no such file") from None
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise SessionError(p, "is a symbolic link loop (too many levels of symbolic links)") from None
        if exc.errno == errno.ENOTDIR:
            raise SessionError(p, "no such file (a part of its path is not a folder)") from None
        if exc.errno == errno.EACCES:
            raise SessionError(p, "permission denied") from None
        raise SessionError(p, f"cannot be read: {exc.strerror or exc}") from None
    if not stat.S_ISREG(st.st_mode):
        raise SessionError(p, _kind_of_mode(st.st_mode))
    return p


def read_head(path: str | os.PathLike[str], n: int) -> bytes:
    """The first ``n`` bytes of a regular file; opened non-blocking, so a FIFO swapped in after
    :func:`regular_file` does not block either."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        regular_file(path)  # names a loop, a dangling link, ...
        raise SessionError(path, f"cannot be read: {exc.strerror or exc}") from None
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            raise SessionError(path, _kind_of_mode(mode))
        return os.read(fd, n)
    except OSError as exc:
        raise SessionError(path, f"cannot be read: {exc.strerror or exc}") from None
    finally:
        os.close(fd)


# --------------------------------------------------------------------------------------- trusted files


def _identity(path: Path) -> tuple[str, tuple[int, int, int, int]] | None:
    try:
        st = os.stat(path)
        return os.path.realpath(path), (st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns)
    except OSError:
        return None


def trust(path: str | os.PathLike[str]) -> None:
    """Record that this process has just written ``path`` completely: it is read without the fork guard
    until it changes on disk (another size, inode or modification time)."""
    ident = _identity(Path(path))
    if ident is not None:
        _trusted[ident[0]] = ident[1]


def is_trusted(path: str | os.PathLike[str]) -> bool:
    ident = _identity(Path(path))
    return ident is not None and _trusted.get(ident[0]) == ident[1]


# -------------------------------------------------------------------------------------------- the guard


def timeout_for(path: str | os.PathLike[str]) -> float:
    """The time limit of a guarded read of ``path``."""
    env = os.environ.get("MAGLOC_HDF5_TIMEOUT_S", "")
    if env:
        try:
            return max(0.1, float(env))
        except ValueError:
            pass
    try:
        size = os.stat(path).st_size
    except OSError:
        size = 0
    return _BASE_TIMEOUT_S + size / _BYTES_PER_EXTRA_S


class _Collector(logging.Handler):
    """Keeps the child's log records, made picklable, for the parent to emit."""

    def __init__(self) -> None:
        super().__init__()
        self.records: list[logging.LogRecord] = []

    def emit(self, record: logging.LogRecord) -> None:
        record.msg, record.args, record.exc_info, record.exc_text = record.getMessage(), None, None, None
        self.records.append(record)


def _child(write_fd: int, fn: Callable[..., Any], args: tuple[Any, ...]) -> None:
    """In the forked child: run ``fn``, send ("ok", result) or ("error", problem), never return."""
    code = 0
    try:
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        faulthandler.disable()  # a crash of the library here is reported by the parent, in one line
        collector = _Collector()
        logging.getLogger().handlers = [collector]  # the parent emits them (once, to its own handlers)
        try:
            result: tuple[str, Any] = ("ok", fn(*args))
        except SessionError as exc:
            result = ("error", exc.problem)
        except MemoryError:
            result = ("error", "unreadable HDF5 (damaged: it asks for more memory than there is)")
        except Exception as exc:  # noqa: BLE001 - a damaged file may make h5py raise anything
            text = str(exc).splitlines()[0] if str(exc) else ""
            result = ("error", f"unreadable HDF5 (damaged?): {type(exc).__name__}: {text}")
        payload = (*result, collector.records)
        data = pickle.dumps(payload, protocol=pickle.HIGHEST_PROTOCOL)
        view = memoryview(data)
        while view:
            written = os.write(write_fd, view)
            view = view[written:]
    except BaseException:  # noqa: BLE001 - the child must never return into the parent's code
        code = 3
    finally:
        os._exit(code)


def _fork() -> int:
    """``os.fork`` while holding h5py's global lock, so that no other thread holds it in the child."""
    try:
        from h5py._objects import phil
    except ImportError:  # pragma: no cover - h5py is a dependency
        return os.fork()
    with phil:
        return os.fork()


def run_guarded(path: str | os.PathLike[str], fn: Callable[..., T], *args: Any) -> T:
    """``fn(*args)``, which reads the HDF5 file ``path``, run so that a crash or a hang of the HDF5
    library becomes a :class:`SessionError` naming ``path``.

    ``fn``'s result must be picklable; a :class:`SessionError` it raises is raised again here (with
    its problem), any other exception becomes "unreadable HDF5".  Files :func:`trust`-ed by this process,
    and platforms without ``fork``, run ``fn`` directly.
    """
    if is_trusted(path) or not hasattr(os, "fork"):
        return fn(*args)
    limit_s = timeout_for(path)
    read_fd, write_fd = os.pipe()
    sys.stdout.flush()
    sys.stderr.flush()
    pid = _fork()
    if pid == 0:  # pragma: no cover - runs in the child (coverage does not follow it)
        os.close(read_fd)
        _child(write_fd, fn, args)
    os.close(write_fd)
    chunks: list[bytes] = []
    deadline = time.monotonic() + limit_s
    timed_out = False
    try:
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                timed_out = True
                break
            ready, _, _ = select.select([read_fd], [], [], left)
            if not ready:
                continue
            chunk = os.read(read_fd, 1 << 20)
            if not chunk:
                break
            chunks.append(chunk)
    finally:
        os.close(read_fd)
        if timed_out:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        _, status = os.waitpid(pid, 0)
    if timed_out:
        raise SessionError(
            path, f"unreadable HDF5 (damaged?): the HDF5 library was still reading it after {limit_s:.0f} s"
        )
    if os.WIFSIGNALED(status):
        sig = os.WTERMSIG(status)
        try:
            name = signal.Signals(sig).name
        except ValueError:
            name = f"signal {sig}"
        raise SessionError(path, f"unreadable HDF5 (damaged): the HDF5 library crashed ({name}) reading it")
    try:
        kind, value, records = pickle.loads(b"".join(chunks))
    except Exception:  # noqa: BLE001 - a child that died before sending its whole answer
        raise SessionError(path, "unreadable HDF5 (damaged?): its reader stopped without an answer") from None
    for record in records:
        logging.getLogger(record.name).handle(record)
    if kind == "error":
        raise SessionError(path, str(value))
    return value  # type: ignore[no-any-return]
