"""Issue 15 item 1 on a real `gaitlab serve`: a huge JSON body (`[{},{},…]`) POSTed with no token,
by Content-Length and chunked, is refused before it is parsed. The API process's peak RSS (VmHWM)
grows by less than 40 MB (it grew to 3.3 GB before) and /health answers during the attack.

    python tests/app/test_preauth_bomb.py URL [MB]    the same attack against any server, printing
                                                      the status and the bytes the server took
"""

from __future__ import annotations

import socket
import sys
import threading
import time
from urllib.parse import urlsplit

import httpx
import pytest

from svc_helpers import Server, fast_settings

CHUNK = b"{}," * (1 << 18)  # 768 kB of `{},`


def bomb(url: str, path: str, total_mb: int, *, chunked: bool) -> tuple[int, int]:
    """POST `[{},{},…` of about `total_mb` MB without a token (never closed: a server that reads it
    all parses 40 M objects before it finds the end missing); (HTTP status, bytes sent; status 0:
    no answer within 30 s)."""
    parts = urlsplit(url)
    sock = socket.create_connection((parts.hostname, parts.port), timeout=30)
    framing = b"Transfer-Encoding: chunked" if chunked else f"Content-Length: {total_mb * (1 << 20)}".encode()
    sock.sendall(
        b"POST " + path.encode() + b" HTTP/1.1\r\nHost: x\r\n"
        b"Content-Type: application/json\r\n" + framing + b"\r\n\r\n"
    )
    sent = 0
    try:
        sock.sendall(b"1\r\n[\r\n" if chunked else b"[")
        while sent < total_mb * (1 << 20):
            sock.sendall(b"%x\r\n%s\r\n" % (len(CHUNK), CHUNK) if chunked else CHUNK)
            sent += len(CHUNK)
    except OSError:  # the server answered and closed: expected
        pass
    try:
        head = sock.recv(4096)
    except OSError:
        head = b""
    finally:
        sock.close()
    status = int(head.split(b" ", 2)[1]) if head.startswith(b"HTTP/") else 0
    return status, sent


def vm_hwm_mb(pid: int) -> float:
    with open(f"/proc/{pid}/status") as status:
        for line in status:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    raise AssertionError("no VmHWM")


@pytest.mark.slow
def test_unauthenticated_json_bomb_is_refused_with_bounded_memory(tmp_path):
    server = Server(fast_settings(tmp_path / "data", ""), workers=0).start()
    try:
        before = vm_hwm_mb(server.proc.pid)
        health_s: list[float] = []
        stop = threading.Event()

        def probe():
            while not stop.is_set():
                started = time.perf_counter()
                httpx.get(server.url + "/health", timeout=10)
                health_s.append(time.perf_counter() - started)
                time.sleep(0.05)

        prober = threading.Thread(target=probe)
        prober.start()
        try:
            results = [
                bomb(server.url, path, 114, chunked=chunked)
                for path in ("/subjects", "/subjects/S1/fits", "/regressions")
                for chunked in (False, True)
            ]
        finally:
            stop.set()
            prober.join()
        after = vm_hwm_mb(server.proc.pid)
        print(f"API VmHWM {before:.0f} -> {after:.0f} MB; /health max {max(health_s):.3f} s; {results}")
        assert all(status == 413 for status, _ in results), results
        assert all(sent < 114 * (1 << 20) for _, sent in results), "the server stopped reading"
        assert after - before < 40, f"the API grew from {before:.0f} to {after:.0f} MB"
        assert max(health_s) < 2.0
        assert httpx.get(server.url + "/health").status_code == 200
    finally:
        server.stop()


if __name__ == "__main__":
    size = int(sys.argv[2]) if len(sys.argv) > 2 else 114
    for chunked in (False, True):
        print(
            "chunked" if chunked else "content-length", bomb(sys.argv[1], "/subjects", size, chunked=chunked)
        )
