"""`gaitlab bench api`: the service under load, measured against baselines from the same run.

Starts `gaitlab serve --workers 2` on a free loopback port with a fresh SQLite data dir, then:
- upload accepted: POST of walk.c3d (4.8 MB; each copy made distinct by trailing bytes, which C3D
  ignores) until 201, median of UPLOADS. Baseline: sha256 + atomic write of the same bytes to
  local disk in this process (the least an upload must do). Goal ≤ 50 ms.
- upload → processed: from the POST until GET /trials/{id} says processed (polled every 10 ms),
  median. Baseline: `pipeline.process.process_trial` on the same file in this process.
- GET /subjects/{id}/report under 50 concurrent clients: p50 and p99 of REQUESTS requests.
  Baseline: GET /health (no token, no report) under the same load. Goal p99 ≤ 50 ms on SQLite.
"""
from __future__ import annotations

import asyncio
import hashlib
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx

from pipeline.errors import GaitlabError

REPO = Path(__file__).resolve().parents[2]
UPLOADS = 5
CLIENTS = 50
REQUESTS = 1000


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _trial_bytes() -> bytes:
    for path in (REPO / "tests" / "data" / "walk.c3d", REPO.parent / "shared/data/real/walk.c3d"):
        if path.exists():
            return path.read_bytes()
    raise GaitlabError("walk.c3d is not in tests/data or ../shared/data/real; cannot benchmark")


def _start(data_dir: Path, port: int) -> subprocess.Popen:
    env = {k: v for k, v in os.environ.items() if k != "DATABASE_URL"}
    env.update(GAITLAB_DATA_DIR=str(data_dir), GAITLAB_POLL_S="0.05")
    proc = subprocess.Popen([sys.executable, "-m", "app", "serve", "--port", str(port),
                             "--workers", "2"], env=env, cwd=REPO,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline:
        try:
            if httpx.get(f"http://127.0.0.1:{port}/health", timeout=2).status_code == 200:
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


async def _load(url: str, headers: dict) -> list[float]:
    latencies: list[float] = []
    queue: asyncio.Queue[int] = asyncio.Queue()
    for i in range(REQUESTS):
        queue.put_nowait(i)
    limits = httpx.Limits(max_connections=CLIENTS, max_keepalive_connections=CLIENTS)
    async with httpx.AsyncClient(headers=headers, timeout=30, limits=limits) as client:
        async def one_client():
            while not queue.empty():
                queue.get_nowait()
                started = time.perf_counter()
                answer = await client.get(url)
                latencies.append(time.perf_counter() - started)
                if answer.status_code != 200:
                    raise GaitlabError(f"GET {url} answered {answer.status_code}")
        await asyncio.gather(*(one_client() for _ in range(CLIENTS)))
    return latencies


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


def _figure(name, value_s, baseline_name, baseline_s, goal) -> dict:
    return {"name": name, "value": round(value_s * 1000, 2), "unit": "ms",
            "baseline_name": baseline_name, "baseline_value": round(baseline_s * 1000, 2),
            "ratio": round(value_s / baseline_s, 2) if baseline_s > 0 else None, "goal": goal}


def run() -> list[dict]:
    from pipeline.process import process_trial

    data = _trial_bytes()
    with tempfile.TemporaryDirectory(prefix="gaitlab-bench-api-") as tmp:
        tmp_path, port = Path(tmp), _free_port()
        server = _start(tmp_path / "data", port)
        try:
            base = f"http://127.0.0.1:{port}"
            token = (tmp_path / "data" / "admin-token").read_text().strip()
            headers = {"Authorization": f"Bearer {token}"}
            with httpx.Client(base_url=base, headers=headers, timeout=60) as client:
                client.post("/subjects", json={"id": "BENCH", "height_m": 1.7, "mass_kg": 70})
                accepted, processed = _uploads(client, data)
                single = _sequential(client, "/subjects/BENCH/report")
                single_health = _sequential(client, "/health")
            report = asyncio.run(_load(f"{base}/subjects/BENCH/report", headers))
            health = asyncio.run(_load(f"{base}/health", {}))
        finally:
            server.terminate()
            server.wait(60)
        local = statistics.median(_local_store_s(data, tmp_path) for _ in range(UPLOADS))
        direct_path = tmp_path / "walk.c3d"
        direct_path.write_bytes(data)
        started = time.perf_counter()
        process_trial(direct_path)
        direct = time.perf_counter() - started
    size = f"{len(data) / 1e6:.1f} MB"
    return [
        _figure(f"upload accepted ({size}, median of {UPLOADS})", statistics.median(accepted),
                "sha256 + fsync'd write of the same bytes here", local, "≤ 50 ms"),
        _figure(f"upload → processed (median of {UPLOADS})", statistics.median(processed),
                "process_trial in this process", direct, "report"),
        _figure("GET report p99, one client (200 requests)", _percentile(single, 0.99),
                "GET /health p99, one client", _percentile(single_health, 0.99), "report"),
        _figure(f"GET report p50 ({CLIENTS} clients, {REQUESTS} requests)",
                _percentile(report, 0.5), "GET /health p50, same load", _percentile(health, 0.5),
                "report"),
        _figure(f"GET report p99 ({CLIENTS} clients, {REQUESTS} requests)",
                _percentile(report, 0.99), "GET /health p99, same load", _percentile(health, 0.99),
                "≤ 50 ms (SQLite)"),
    ]
