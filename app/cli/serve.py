"""`gaitlab serve [--host 127.0.0.1] [--port 8000] [--workers N] [--api-processes M]
[--proxy-headers --forwarded-allow-ips IPS] [--http auto|h11|httptools] [--loop auto|asyncio|uvloop]`: migrate the database,
create the first admin token on an empty database, sweep what an interrupted run left (temporary
upload files, orphan files), start the queue workers and the HTTP API (uvicorn; M > 1 processes
share the port, each with its own caches).

Supervision: the worker supervisor (`gaitlab worker --concurrency N`) is restarted when it dies,
after 0.5 · 2^(n−1) s (≤ 30 s) when it keeps dying. SIGTERM/SIGINT: uvicorn stops taking
requests and finishes the ones in flight, then the workers get SIGTERM and `serve` waits for them
to finish or release their jobs (GAITLAB_SHUTDOWN_GRACE_S + 10 s) before it exits — as PID 1 in a
container nothing is killed before its job is given back.
"""

from __future__ import annotations

import argparse
import copy
import importlib.util
import logging
import os
import signal
import subprocess
import sys
import threading
import time
from typing import Any

import uvicorn
from uvicorn.config import LOGGING_CONFIG

from gaitlab.app.api.slow_clients import protocol_path
from gaitlab.app.cli.worker import PARENT_PID_ENV
from gaitlab.app.core.config import load_settings
from gaitlab.app.core.security import ensure_admin_token
from gaitlab.app.db.setup import open_database
from gaitlab.app.jobs.worker import (
    HEALTHY_RUN_S,
    SHUTDOWN_GRACE_S,
    restart_delay_s,
)
from gaitlab.app.services.integrity import startup_sweep
from gaitlab.pipeline.errors import GaitlabError

log = logging.getLogger("gaitlab.serve")


def register(parser: argparse.ArgumentParser) -> None:
    """`gaitlab serve`'s arguments (its one-line help is in gaitlab.app.cli.main.COMMANDS)."""
    parser.add_argument(
        "--host",
        default="127.0.0.1",
        help="address to listen on (default 127.0.0.1: this machine only; 0.0.0.0: every interface)",
    )
    parser.add_argument("--port", type=int, default=8000, help="TCP port (default 8000)")
    parser.add_argument(
        "--workers",
        type=int,
        default=1,
        metavar="N",
        help="queue worker processes to start beside the API (0: none)",
    )
    parser.add_argument(
        "--api-processes",
        type=int,
        default=1,
        metavar="M",
        help="HTTP API processes sharing the port (uvicorn's workers; default 1)",
    )
    parser.add_argument(
        "--proxy-headers",
        action="store_true",
        help="trust X-Forwarded-Proto/-For from --forwarded-allow-ips (behind a "
        "TLS-terminating proxy: the session cookie is then Secure)",
    )
    parser.add_argument(
        "--forwarded-allow-ips",
        default="127.0.0.1",
        metavar="IPS",
        help="comma-separated proxy addresses whose X-Forwarded-* are trusted (default 127.0.0.1)",
    )
    parser.add_argument(
        "--http",
        choices=("auto", "h11", "httptools"),
        default="auto",
        help="HTTP parser: httptools (C) when installed, else h11 (default auto)",
    )
    parser.add_argument(
        "--loop",
        choices=("auto", "asyncio", "uvloop"),
        default="auto",
        help="event loop: uvloop when installed, else asyncio (default auto)",
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if not 0 <= args.workers <= 64 or not 1 <= args.api_processes <= 64 or not 0 < args.port < 65536:
        raise GaitlabError("--workers must be 0…64, --api-processes 1…64 and --port 1…65535")
    http = _http(args.http)  # before any start-up work: an HTTP parser that is not installed is an error
    settings = load_settings()
    db = open_database(settings)
    with db.write() as session:
        written = ensure_admin_token(session, settings.admin_token_path)
    swept = startup_sweep(settings, db)
    db.dispose()
    if written:
        print(
            f"gaitlab: first start: an admin token was written to {written} (mode 0600)",
            file=sys.stderr,
            flush=True,
        )
    if swept.temp_files or swept.orphans_removed:
        print(
            f"gaitlab: start-up sweep: {len(swept.temp_files)} temporary upload file(s) and "
            f"{len(swept.orphans_removed)} orphan file(s) removed",
            file=sys.stderr,
            flush=True,
        )
    supervisor = WorkerSupervisor(args.workers)
    signals = _keep_signals()
    supervisor.start()
    shown = "127.0.0.1" if args.host in ("0.0.0.0", "::") else args.host
    print(
        f"gaitlab: open http://{shown}:{args.port}/web/ in a browser (the clinician's pages; "
        f"API docs: http://{shown}:{args.port}/docs)",
        file=sys.stderr,
        flush=True,
    )
    try:
        uvicorn.run(
            # each API process imports only the app's module (not this one, which pulls in the
            # workers' pipeline): --api-processes M start M times faster
            "gaitlab.app.api.main:served_app",
            factory=True,
            host=args.host,
            port=args.port,
            log_level="info",
            log_config=_log_config(),
            proxy_headers=args.proxy_headers,
            forwarded_allow_ips=args.forwarded_allow_ips,
            server_header=False,
            workers=args.api_processes,
            http=http,
            loop=args.loop,
            timeout_keep_alive=5,
            timeout_graceful_shutdown=int(SHUTDOWN_GRACE_S) + 5,
        )
    finally:
        supervisor.stop()
        _restore(signals)
    return 0


def _http(choice: str) -> str:
    if choice == "auto":
        choice = "httptools" if importlib.util.find_spec("httptools") else "h11"
    return protocol_path(choice)


def _keep_signals() -> dict[signal.Signals, Any]:
    """Python handlers for SIGTERM/SIGINT while uvicorn runs: uvicorn re-raises the signal that
    stopped it once it has shut down, and with the default handler that would kill `serve`
    before it has stopped its workers."""
    previous: dict[signal.Signals, Any] = {}  # signal.signal returns a handler, SIG_DFL/SIG_IGN or None
    for sig in (signal.SIGTERM, signal.SIGINT):
        previous[sig] = signal.signal(
            sig,
            lambda number, _frame: log.info("serve: %s: stopping the workers", signal.Signals(number).name),
        )
    return previous


def _restore(previous: dict[signal.Signals, Any]) -> None:
    for sig, handler in previous.items():
        signal.signal(sig, handler)


def _log_config() -> dict[str, Any]:
    """uvicorn's logging plus the `gaitlab` loggers at INFO (gaitlab.audit: who changed what);
    uvicorn applies it in every API process, including the ones it spawns for --api-processes."""
    config = copy.deepcopy(LOGGING_CONFIG)
    config["formatters"]["gaitlab"] = {"format": "%(asctime)s %(levelname)s %(name)s: %(message)s"}
    config["handlers"]["gaitlab"] = {
        "class": "logging.StreamHandler",
        "formatter": "gaitlab",
        "stream": "ext://sys.stderr",
    }
    config["loggers"]["gaitlab"] = {"handlers": ["gaitlab"], "level": "INFO", "propagate": False}
    return config


class WorkerSupervisor:
    """Keeps `gaitlab worker --concurrency N` running beside the API: restarts it when it dies
    (kill -9, a crash), with backoff when it keeps dying; stops it and waits on shutdown."""

    def __init__(self, concurrency: int):
        self.concurrency = concurrency
        self.proc: subprocess.Popen[bytes] | None = None
        self.restarts = 0
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._watch, name="worker-supervisor", daemon=True)

    def start(self) -> None:
        if self.concurrency == 0:
            return
        self._spawn()
        self._thread.start()

    def _spawn(self) -> None:
        with self._lock:
            if self._stop.is_set():
                return
            self.proc = subprocess.Popen(
                [sys.executable, "-m", "gaitlab.app", "worker", "--concurrency", str(self.concurrency)],
                env={**os.environ, PARENT_PID_ENV: str(os.getpid())},
            )
            self.started = time.monotonic()

    def _watch(self) -> None:
        failures = 0
        while not self._stop.wait(0.5):
            with self._lock:
                proc = self.proc
            if proc is None:  # stopped before the first spawn
                return
            code = proc.poll()
            if code is None:
                continue
            lived = time.monotonic() - self.started
            failures = 0 if lived >= HEALTHY_RUN_S else failures + 1
            delay = restart_delay_s(max(failures, 1))
            log.warning(
                "serve: the worker supervisor exited with %s after %.1f s; restarting it in %.1f s",
                code,
                lived,
                delay,
            )
            if self._stop.wait(delay):
                return
            self.restarts += 1
            self._spawn()

    def stop(self) -> None:
        self._stop.set()
        with self._lock:
            proc = self.proc
        if proc is None or proc.poll() is not None:
            return
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(SHUTDOWN_GRACE_S + 10)
        except subprocess.TimeoutExpired:
            log.error("serve: the workers did not stop in time; killing them")
            proc.kill()
            proc.wait()
