"""The viewer answers only its own page: a websocket from another Origin, or a request under another
Host name (DNS rebinding), is refused with 403; the file picker lists nothing outside its folder.  A raw
websocket client (the ``websockets`` package viser itself uses) plays the foreign page."""

from __future__ import annotations

import asyncio
import os
from pathlib import Path

import pytest
import websockets.asyncio.client as ws_client
from websockets.exceptions import InvalidStatus

from viewer.app import request_refusal, start_server
from viewer.model import list_sessions


@pytest.fixture(scope="module")
def port():
    server = start_server(port=0)
    yield server.get_port()
    server.stop()


def _connect(port: int, origin: str | None, host: str | None = None) -> int:
    """The HTTP status of a websocket handshake (101 = accepted)."""

    async def go() -> int:
        try:
            async with ws_client.connect(
                f"ws://{host or f'127.0.0.1:{port}'}",  # the Host header the request carries
                origin=origin,  # type: ignore[arg-type]
                subprotocols=["viser-v1.1.1"],  # type: ignore[list-item]
                open_timeout=10,
                host="127.0.0.1",  # where it connects, whatever the name says
                port=port,
            ):
                return 101
        except InvalidStatus as exc:
            return exc.response.status_code

    return asyncio.run(go())


def test_a_foreign_origin_is_refused(port: int) -> None:
    assert _connect(port, "http://evil.example") == 403
    assert _connect(port, f"http://127.0.0.1:{port + 1}") == 403  # another local page is foreign too


def test_the_pages_own_origin_and_a_client_without_one_are_let_in(port: int) -> None:
    assert _connect(port, f"http://127.0.0.1:{port}") == 101
    assert _connect(port, f"http://localhost:{port}", host=f"localhost:{port}") == 101
    assert _connect(port, None) == 101  # not a web page (a script, a test)


def test_a_rebound_host_name_is_refused(port: int) -> None:
    # a DNS-rebinding page: its own name resolving to 127.0.0.1, Origin and Host agreeing
    assert _connect(port, f"http://evil.example:{port}", host=f"evil.example:{port}") == 403


def test_the_page_itself_is_not_served_under_a_foreign_host(port: int) -> None:
    import http.client

    c = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    c.request("GET", "/", headers={"Host": f"evil.example:{port}"})
    assert c.getresponse().status == 403
    c = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    c.request("GET", "/")
    assert c.getresponse().status == 200


def test_two_host_headers_are_refused(port: int) -> None:
    import socket

    with socket.create_connection(("127.0.0.1", port), timeout=10) as sock:
        sock.sendall(f"GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nHost: evil.example\r\n\r\n".encode())
        assert sock.recv(64).startswith(b"HTTP/1.1 403")


def test_the_refusal_rule() -> None:
    assert request_refusal("127.0.0.1:8080", "http://127.0.0.1:8080", "127.0.0.1") is None
    assert request_refusal("[::1]:8080", None, "127.0.0.1") is None
    assert request_refusal("10.1.2.3:8080", "http://10.1.2.3:8080", "10.1.2.3") is None  # --host given
    assert request_refusal("10.1.2.3:8080", None, "127.0.0.1") is not None
    assert request_refusal(None, None, "127.0.0.1") is not None


def test_the_file_picker_lists_nothing_outside_its_folder(tmp_path: Path) -> None:
    folder = tmp_path / "recordings"
    folder.mkdir()
    outside = tmp_path / "secret.h5"
    outside.write_bytes(b"x")
    (folder / "walk.h5").write_bytes(b"x")
    os.symlink(folder / "walk.h5", folder / "alias.h5")  # inside: listed
    os.symlink(outside, folder / "escape.h5")  # outside: not listed
    os.symlink(folder / "loop.h5", folder / "loop.h5")  # a loop: not listed
    os.symlink(tmp_path / "gone.h5", folder / "dangling.h5")
    (folder / "dir.h5").mkdir()
    assert [p.name for p in list_sessions(folder)] == ["alias.h5", "walk.h5"]
