"""`gaitlab bench api`: the service under load, measured against baselines from the same run.

Starts `gaitlab serve --workers 2` on a free loopback port with a fresh SQLite data dir, then:
- upload accepted: POST of walk.c3d (4.8 MB; each copy made distinct by trailing bytes, which C3D
  ignores) until 201, median of UPLOADS. Baseline: sha256 + atomic write of the same bytes to
  local disk in this process (the least an upload must do). Goal ≤ 50 ms.
- upload → processed: from the POST until GET /trials/{id} says processed (polled every 10 ms),
  median. Baseline: `gaitlab.pipeline.process.process_trial` on the same file in this process.
- GET /subjects/{id}/report under 50 concurrent clients: p50 and p99 of REQUESTS requests, the
  median of ROUNDS rounds. Baseline: GET /health (no token, no report) under the same load, in
  the same rounds (interleaved). Goal p99 ≤ 50 ms on SQLite. The same against a second server on
  the same database with `--api-processes 2 --workers 0`, interleaved with the first; and against
  a third with `--http h11 --loop asyncio` (the pure-Python stack `serve` used before 18 Dec 2026)
  beside the default (httptools + uvloop when installed), interleaved too.
- the load generator's own CPU per report request (it runs on the same cores as the server),
  beside the API process's CPU per request (Linux: /proc).
- the issue-15 mix: 50 clients at once — 40 reading the JSON report, 5 its HTML page (Accept:
  text/html with the token), 5 uploading walk.c3d (each copy distinct) for another subject — against
  `serve --workers 0` on the same database once the first server and its workers have stopped
  (the uploads stay queued: what is measured is the API process under this mix, not the cores
  the uploads' processing would take from it): JSON p50/p99, HTML p99, upload p99, the
  median of ROUNDS rounds. With GAITLAB_BENCH_BASELINE_PYTHON=/path/to/python (an interpreter
  with an older checkout of gaitlab installed) the same mix also runs against that code's server
  on the same database, interleaved round by round, and the figures compare the two.
"""

from __future__ import annotations

import asyncio
import hashlib
import importlib.util
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import httpx

from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.process import process_trial

REPO = Path(__file__).resolve().parents[2]
UPLOADS = 5
CLIENTS = 50
REQUESTS = 1000
ROUNDS = 3


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _trial_bytes() -> bytes:
    for path in (REPO / "tests" / "data" / "walk.c3d", REPO.parent / "shared/data/real/walk.c3d"):
        if path.exists():
            return path.read_bytes()
    raise GaitlabError("walk.c3d is not in tests/data or ../shared/data/real; cannot benchmark")


def _start(data_dir: Path, port: int, *options: str, python: str = sys.executable) -> subprocess.Popen[bytes]:
    env = {k: v for k, v in os.environ.items() if k != "DATABASE_URL"}
    env.update(GAITLAB_DATA_DIR=str(data_dir), GAITLAB_POLL_S="0.05")
    proc = subprocess.Popen(
        [python, "-m", "gaitlab.app", "serve", "--port", str(port), *(options or ("--workers", "2"))],
        env=env,
        cwd=REPO,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.monotonic() + 240  # a loaded machine starts slowly
    while time.monotonic() < deadline:
        try:
            # 503: up, but without live queue workers (`--workers 0` with none elsewhere)
            if httpx.get(f"http://127.0.0.1:{port}/health", timeout=2).status_code in (200, 503):
                return proc
        except httpx.HTTPError:
            time.sleep(0.2)
        if proc.poll() is not None:
            break
    proc.kill()
    raise GaitlabError("the benchmark server did not start (try `gaitlab serve` by hand)")


def _local_store_s(data: bytes, folder: Path) -> float:
    started = time.perf_counter()
    digest = hashlib.sha256(data).hexdigest()
    tmp = folder / f".{digest}.tmp"
    with open(tmp, "wb") as out:
        out.write(data)
        out.flush()
        os.fsync(out.fileno())
    os.replace(tmp, folder / digest)
    return time.perf_counter() - started


def _uploads(client: httpx.Client, data: bytes) -> tuple[list[float], list[float]]:
    accepted, processed = [], []
    for i in range(UPLOADS):
        body = data + f"gaitlab-bench-{i}-{time.time_ns()}".encode().ljust(512, b"\0")
        started = time.perf_counter()
        answer = client.post("/subjects/BENCH/trials", files={"file": ("walk.c3d", body)})
        accepted.append(time.perf_counter() - started)
        if answer.status_code != 201:
            raise GaitlabError(f"upload answered {answer.status_code}: {answer.text[:200]}")
        trial_id = answer.json()["trial_id"]
        while (state := client.get(f"/trials/{trial_id}").json()["state"]) in ("queued", "running"):
            time.sleep(0.01)
        if state != "processed":
            raise GaitlabError(f"trial {trial_id} was not processed ({state})")
        processed.append(time.perf_counter() - started)
    return accepted, processed


async def _load(url: str, headers: dict[str, Any]) -> list[float]:
    """CLIENTS closed-loop clients on keep-alive connections share REQUESTS GETs of `url`.

    The clients speak HTTP/1.1 over asyncio streams rather than through httpx.AsyncClient: the
    load generator shares the machine's cores with the server, and httpx's async pool costs about
    5 ms of CPU per request at 50 connections (more than the server spends on GET /health)."""
    target = httpx.URL(url)
    head = (
        f"GET {target.raw_path.decode()} HTTP/1.1\r\nHost: {target.host}:{target.port}\r\n"
        + "".join(f"{k}: {v}\r\n" for k, v in headers.items())
        + "\r\n"
    ).encode()
    latencies: list[float] = []
    remaining = iter(range(REQUESTS))

    async def one_client() -> None:
        reader, writer = await asyncio.open_connection(target.host, target.port)
        try:
            for _ in remaining:
                started = time.perf_counter()
                writer.write(head)
                status, length = _head(await reader.readuntil(b"\r\n\r\n"))
                await reader.readexactly(length)
                latencies.append(time.perf_counter() - started)
                if status != 200:
                    raise GaitlabError(f"GET {url} answered {status}")
        finally:
            writer.close()

    await asyncio.gather(*(one_client() for _ in range(CLIENTS)))
    return latencies


MIX = {"json": 40, "html": 5, "upload": 5}  # clients of each kind (issue 15)
MIX_UPLOAD_SUBJECT = "BENCH-UPLOADS"  # the lab uploads a new session while others read reports


async def _mixed(url: str, token: str, data: bytes) -> dict[str, list[float]]:
    """MIX's clients at once, closed-loop on keep-alive connections, until the JSON readers have
    made REQUESTS requests between them: each kind's latencies."""
    target = httpx.URL(url)
    host_auth = f"Host: {target.host}:{target.port}\r\nAuthorization: Bearer {token}\r\n"
    report = "GET /subjects/BENCH/report HTTP/1.1\r\n" + host_auth
    heads = {"json": (report + "\r\n").encode(), "html": (report + "Accept: text/html\r\n\r\n").encode()}
    boundary = "gaitlab-bench-boundary"
    part = (
        f'--{boundary}\r\nContent-Disposition: form-data; name="file"; filename="walk.c3d"\r\n'
        "Content-Type: application/octet-stream\r\n\r\n"
    ).encode()
    uploads = iter(range(1 << 30))

    def upload_request() -> bytes:  # each copy distinct by trailing bytes, which C3D ignores
        trailer = f"gaitlab-bench-{os.getpid()}-{next(uploads)}-{time.time_ns()}".encode().ljust(512, b"\0")
        body = part + data + trailer + f"\r\n--{boundary}--\r\n".encode()
        return (
            f"POST /subjects/{MIX_UPLOAD_SUBJECT}/trials HTTP/1.1\r\n{host_auth}"
            f"Content-Type: multipart/form-data; boundary={boundary}\r\nContent-Length: {len(body)}\r\n\r\n"
        ).encode() + body

    latencies: dict[str, list[float]] = {kind: [] for kind in MIX}
    remaining = iter(range(REQUESTS))
    done = asyncio.Event()

    async def one_client(kind: str) -> None:
        reader, writer = await asyncio.open_connection(target.host, target.port)
        try:
            while not done.is_set():
                if kind == "json" and next(remaining, None) is None:
                    done.set()
                    break
                request = upload_request() if kind == "upload" else heads[kind]
                started = time.perf_counter()
                writer.write(request)
                status, length = _head(await reader.readuntil(b"\r\n\r\n"))
                await reader.readexactly(length)
                latencies[kind].append(time.perf_counter() - started)
                if status not in (200, 201):
                    raise GaitlabError(f"{kind} request to {url} answered {status}")
        finally:
            writer.close()

    await asyncio.gather(*(one_client(kind) for kind, n in MIX.items() for _ in range(n)))
    return latencies


def _mixed_rounds(targets: dict[str, str], token: str, data: bytes) -> dict[str, dict[str, Any]]:
    """ROUNDS rounds of the mix against each target in turn: per target and kind the median
    over rounds of p50 and p99, and the 1-minute load average over the rounds."""
    samples: dict[str, list[dict[str, Any]]] = {name: [] for name in targets}
    loads = []
    for _ in range(ROUNDS):
        for name, url in targets.items():
            latencies = asyncio.run(_mixed(url, token, data))
            loads.append(os.getloadavg()[0])
            samples[name].append(
                {
                    f"{kind}_{q}": _percentile(values, level)
                    for kind, values in latencies.items()
                    for q, level in (("p50", 0.5), ("p99", 0.99))
                }
            )
    out = {
        name: {key: statistics.median(r[key] for r in rows) for key in rows[0]}
        for name, rows in samples.items()
    }
    out["load_average"] = {"min": min(loads), "max": max(loads)}
    return out


def _head(raw: bytes) -> tuple[int, int]:
    """Status and Content-Length of a response head (the server always sends a length)."""
    lines = raw.decode("latin-1").split("\r\n")
    length = next(
        int(line.split(":", 1)[1]) for line in lines[1:] if line.lower().startswith("content-length:")
    )
    return int(lines[0].split()[1]), length


def _sequential(client: httpx.Client, path: str, n: int = 200) -> list[float]:
    """Latency of one client's back-to-back requests: the server's own time per request."""
    latencies = []
    for _ in range(n):
        started = time.perf_counter()
        client.get(path).raise_for_status()
        latencies.append(time.perf_counter() - started)
    return latencies


def _percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(round(q * (len(ordered) - 1))))]


def _cpu_s(pid: int) -> float | None:
    """CPU time (user + system) of one process so far, or None without Linux's /proc."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _rounds(targets: dict[str, tuple[str, dict[str, Any]]], server_pid: int) -> dict[str, dict[str, Any]]:
    """ROUNDS rounds, each loading every target in turn (so that a change in the machine's load
    hits all of them): per target the median over rounds of p50, p99, and the CPU per request of
    this process and of `server_pid` (None without /proc)."""
    samples: dict[str, list[dict[str, Any]]] = {name: [] for name in targets}
    for _ in range(ROUNDS):
        for name, (url, headers) in targets.items():
            client_0, server_0 = time.process_time(), _cpu_s(server_pid)
            latencies = asyncio.run(_load(url, headers))
            client_s, server_1 = time.process_time() - client_0, _cpu_s(server_pid)
            samples[name].append(
                {
                    "p50": _percentile(latencies, 0.5),
                    "p99": _percentile(latencies, 0.99),
                    "client_cpu": client_s / len(latencies),
                    "server_cpu": (
                        None
                        if server_0 is None or server_1 is None
                        else (server_1 - server_0) / len(latencies)
                    ),
                }
            )
    return {
        name: {
            key: None if None in (values := [row[key] for row in rows]) else statistics.median(values)
            for key in rows[0]
        }
        for name, rows in samples.items()
    }


def _figure(name: str, value_s: float, baseline_name: str, baseline_s: float, goal: str) -> dict[str, Any]:
    return {
        "name": name,
        "value": round(value_s * 1000, 2),
        "unit": "ms",
        "baseline_name": baseline_name,
        "baseline_value": round(baseline_s * 1000, 2),
        "ratio": round(value_s / baseline_s, 2) if baseline_s > 0 else None,
        "goal": goal,
    }


def _stack() -> str:
    """What `serve`'s defaults run here (--http/--loop auto)."""
    found = [name for name in ("httptools", "uvloop") if importlib.util.find_spec(name)]
    return " + ".join(found) if found else "h11 + asyncio (httptools/uvloop not installed)"


def _mix_against(data_dir: Path, token: str, data: bytes) -> dict[str, dict[str, Any]]:
    """The mix against `serve --workers 0` of this code and, with GAITLAB_BENCH_BASELINE_PYTHON,
    of the baseline's, on the same database; each server stopped afterwards."""
    baseline = os.environ.get("GAITLAB_BENCH_BASELINE_PYTHON")
    servers, targets = [], {}
    try:
        for name, python in (("now", sys.executable), ("baseline", baseline)):
            if python:
                port = _free_port()
                servers.append(_start(data_dir, port, "--workers", "0", python=python))
                targets[name] = f"http://127.0.0.1:{port}"
        return _mixed_rounds(targets, token, data)
    finally:
        for proc in servers:
            proc.terminate()
            proc.wait(60)


def _mix_figures(mixed: dict[str, dict[str, Any]]) -> list[dict[str, Any]]:
    load = mixed["load_average"]
    under = (
        f"{sum(MIX.values())} clients: {MIX['json']} JSON, {MIX['html']} HTML, {MIX['upload']} uploads; "
        f"median of {ROUNDS} rounds, load average {load['min']:.1f}–{load['max']:.1f}"
    )
    now, baseline = mixed["now"], mixed.get("baseline")
    figures = []
    for key, goal in (
        ("json_p50", "report"),
        ("json_p99", "≤ 50 ms"),
        ("html_p99", "report"),
        ("upload_p99", "report"),
    ):
        kind, q = key.split("_")
        name = f"mix: {'GET report' if kind == 'json' else 'GET report page' if kind == 'html' else 'upload'} {q} ({under})"
        if baseline is not None:
            figures.append(
                _figure(
                    name,
                    now[key],
                    "the same, baseline code (GAITLAB_BENCH_BASELINE_PYTHON)",
                    baseline[key],
                    goal,
                )
            )
        elif key != "json_p50":
            figures.append(_figure(name, now[key], "GET report p50, same mix", now["json_p50"], goal))
    return figures


def run() -> list[dict[str, Any]]:
    data = _trial_bytes()
    with tempfile.TemporaryDirectory(prefix="gaitlab-bench-api-") as tmp:
        tmp_path, port, port_2, port_3 = Path(tmp), _free_port(), _free_port(), _free_port()
        server, server_2, server_3 = _start(tmp_path / "data", port), None, None
        try:
            base, base_2 = f"http://127.0.0.1:{port}", f"http://127.0.0.1:{port_2}"
            base_3 = f"http://127.0.0.1:{port_3}"
            token = (tmp_path / "data" / "admin-token").read_text().strip()
            headers = {"Authorization": f"Bearer {token}"}
            with httpx.Client(base_url=base, headers=headers, timeout=60) as client:
                for code in ("BENCH", MIX_UPLOAD_SUBJECT):
                    client.post("/subjects", json={"id": code, "height_m": 1.7, "mass_kg": 70})
                accepted, processed = _uploads(client, data)
                single = _sequential(client, "/subjects/BENCH/report")
                single_health = _sequential(client, "/health")
            server_2 = _start(tmp_path / "data", port_2, "--workers", "0", "--api-processes", "2")
            server_3 = _start(
                tmp_path / "data", port_3, "--workers", "0", "--http", "h11", "--loop", "asyncio"
            )
            report = "/subjects/BENCH/report"
            load = _rounds(
                {
                    "report": (base + report, headers),
                    "health": (base + "/health", {}),
                    "report_2": (base_2 + report, headers),
                    "health_2": (base_2 + "/health", {}),
                    "report_3": (base_3 + report, headers),
                },
                server.pid,
            )
        finally:
            for proc in (server, server_2, server_3):
                if proc is not None:
                    proc.terminate()
                    proc.wait(60)
        # after the workers have stopped: the mix's uploads stay queued (their processing would
        # take the shared cores from the API process, and from any server on these cores)
        mixed = _mix_against(tmp_path / "data", token, data)
        local = statistics.median(_local_store_s(data, tmp_path) for _ in range(UPLOADS))
        direct_path = tmp_path / "walk.c3d"
        direct_path.write_bytes(data)
        started = time.perf_counter()
        process_trial(direct_path)
        direct = time.perf_counter() - started
    size = f"{len(data) / 1e6:.1f} MB"
    under = f"{CLIENTS} clients, {REQUESTS} requests, median of {ROUNDS} rounds"
    figures = [
        _figure(
            f"upload accepted ({size}, median of {UPLOADS})",
            statistics.median(accepted),
            "sha256 + fsync'd write of the same bytes here",
            local,
            "≤ 50 ms",
        ),
        _figure(
            f"upload → processed (median of {UPLOADS})",
            statistics.median(processed),
            "process_trial in this process",
            direct,
            "report",
        ),
        _figure(
            "GET report p99, one client (200 requests)",
            _percentile(single, 0.99),
            "GET /health p99, one client",
            _percentile(single_health, 0.99),
            "report",
        ),
        _figure(
            f"GET report p50 ({under})",
            load["report"]["p50"],
            "GET /health p50, same load",
            load["health"]["p50"],
            "report",
        ),
        _figure(
            f"GET report p99 ({under})",
            load["report"]["p99"],
            "GET /health p99, same load",
            load["health"]["p99"],
            "≤ 50 ms (SQLite)",
        ),
        _figure(
            f"GET report p50, --api-processes 2 ({under})",
            load["report_2"]["p50"],
            "GET /health p50, same server and load",
            load["health_2"]["p50"],
            "report",
        ),
        _figure(
            f"GET report p99, --api-processes 2 ({under})",
            load["report_2"]["p99"],
            "GET /health p99, same server and load",
            load["health_2"]["p99"],
            "≤ 50 ms (SQLite)",
        ),
    ]
    figures += [
        _figure(
            f"GET report p50, {_stack()} ({under})",
            load["report"]["p50"],
            "the same with --http h11 --loop asyncio (pure Python), same load",
            load["report_3"]["p50"],
            "report",
        ),
        _figure(
            f"GET report p99, {_stack()} ({under})",
            load["report"]["p99"],
            "the same with --http h11 --loop asyncio (pure Python), same load",
            load["report_3"]["p99"],
            "≤ 50 ms (SQLite)",
        ),
    ]
    figures += _mix_figures(mixed)
    if load["report"]["server_cpu"] is not None:
        figures.append(
            _figure(
                "load generator CPU per report request (this process)",
                load["report"]["client_cpu"],
                "API process CPU per report request",
                load["report"]["server_cpu"],
                "report",
            )
        )
    return figures
