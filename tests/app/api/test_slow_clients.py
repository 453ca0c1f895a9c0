"""Slow clients against a real `gaitlab serve` (issue 15): a connection that has not finished a
request's headers within GAITLAB_HEADER_TIMEOUT_S of opening is closed, however it trickles them;
a request body that stalls for GAITLAB_BODY_TIMEOUT_S is answered 408; other clients are answered
meanwhile. (uvicorn's own keep-alive timeout only runs between requests.)"""

from __future__ import annotations

import socket
import threading
import time

import httpx
import pytest

from svc_helpers import Server, auth, fast_settings

BOUND_S = 1.0
SLACK_S = 4.0  # a loaded machine's scheduling delay on top of the bound


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("slow-clients")
    served = Server(fast_settings(tmp / "data", f"sqlite:///{tmp / 'db.sqlite3'}"), workers=1)
    served.env.update(GAITLAB_HEADER_TIMEOUT_S=str(BOUND_S), GAITLAB_BODY_TIMEOUT_S=str(BOUND_S))
    served.start()
    yield served
    served.stop()


def _connect(server) -> socket.socket:
    sock = socket.create_connection(("127.0.0.1", server.port), timeout=BOUND_S + SLACK_S + 5)
    return sock


def _until_closed(sock: socket.socket) -> tuple[float, bytes]:
    """Seconds until the server closes the connection, and what it sent before."""
    started, received = time.monotonic(), b""
    try:
        while chunk := sock.recv(65536):
            received += chunk
    except (ConnectionResetError, TimeoutError):
        pass
    return time.monotonic() - started, received


def test_headers_that_never_end_are_cut_off(server):
    with _connect(server) as sock:
        sock.sendall(b"GET /health HTTP/1.1\r\nHost: x\r\n")  # no blank line: the head never ends
        took, received = _until_closed(sock)
    assert received == b"" and BOUND_S * 0.8 <= took <= BOUND_S + SLACK_S, took


def test_trickled_headers_do_not_reset_the_deadline(server):
    stop = threading.Event()
    with _connect(server) as sock:
        opened = time.monotonic()

        def trickle():
            for byte in b"GET /health HTTP/1.1\r\nX-Slow: " + b"a" * 1000:
                if stop.wait(0.1):
                    return
                try:
                    sock.send(bytes([byte]))
                except OSError:
                    return

        sender = threading.Thread(target=trickle)
        sender.start()
        _until_closed(sock)
        took = time.monotonic() - opened
        stop.set()
        sender.join()
    assert took <= BOUND_S + SLACK_S, took


def test_a_stalled_body_gets_408_and_others_are_answered(server):
    token = (server.settings.data_dir / "admin-token").read_text().strip()
    with _connect(server) as sock:
        sock.sendall(
            b"POST /subjects HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
            + f"Authorization: Bearer {token}\r\nContent-Length: 200\r\n\r\n".encode()
            + b'{"id": "SLOW", '
        )
        started = time.monotonic()
        assert httpx.get(server.url + "/health", timeout=5).status_code == 200  # not blocked
        sock.settimeout(BOUND_S + SLACK_S)
        head = sock.recv(65536)
        took = time.monotonic() - started
        _, rest = _until_closed(sock)  # `connection: close`
    answer = head + rest
    assert answer.startswith(b"HTTP/1.1 408"), answer[:300]
    assert b"application/problem+json" in answer and b"stalled" in answer, answer
    assert BOUND_S * 0.8 <= took <= BOUND_S + SLACK_S, took
    assert httpx.get(server.url + "/subjects/SLOW", headers=auth(token)).status_code == 404
