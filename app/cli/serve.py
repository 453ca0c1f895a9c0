"""`gaitlab serve [--host 127.0.0.1] [--port 8000] [--workers N] [--api-processes M]`: migrate the
database, create the first admin token on an empty database, start N queue workers and the HTTP
API (uvicorn; M > 1 processes share the port, each with its own caches)."""
from __future__ import annotations

import copy
import os
import signal
import subprocess
import sys

from gaitlab.app.core.config import load_settings
from gaitlab.app.core.security import ensure_admin_token
from gaitlab.app.db.setup import open_database
from gaitlab.pipeline.errors import GaitlabError


def register(subparsers) -> None:
    parser = subparsers.add_parser("serve", help="run the HTTP API (and queue workers)")
    parser.add_argument("--host", default="127.0.0.1",
                        help="address to listen on (default 127.0.0.1: this machine only; 0.0.0.0: every interface)")
    parser.add_argument("--port", type=int, default=8000, help="TCP port (default 8000)")
    parser.add_argument("--workers", type=int, default=1, metavar="N",
                        help="queue worker processes to start beside the API (0: none)")
    parser.add_argument("--api-processes", type=int, default=1, metavar="M",
                        help="HTTP API processes sharing the port (uvicorn's workers; default 1)")
    parser.set_defaults(func=run)


def run(args) -> int:
    import uvicorn

    if not 0 <= args.workers <= 64 or not 1 <= args.api_processes <= 64 or not 0 < args.port < 65536:
        raise GaitlabError("--workers must be 0…64, --api-processes 1…64 and --port 1…65535")
    settings = load_settings()
    db = open_database(settings)
    with db.write() as session:
        written = ensure_admin_token(session, settings.admin_token_path)
    db.dispose()
    if written:
        print(f"gaitlab: first start: an admin token was written to {written} (mode 0600)",
              file=sys.stderr, flush=True)
    workers = _start_workers(args.workers)
    shown = "127.0.0.1" if args.host in ("0.0.0.0", "::") else args.host
    print(f"gaitlab: open http://{shown}:{args.port}/web/ in a browser (the clinician's pages; "
          f"API docs: http://{shown}:{args.port}/docs)", file=sys.stderr, flush=True)
    try:
        uvicorn.run("gaitlab.app.api.main:app_from_env", factory=True, host=args.host, port=args.port,
                    log_level="info", log_config=_log_config(), proxy_headers=False,
                    server_header=False, workers=args.api_processes)
    finally:
        _stop_workers(workers)
    return 0


def _log_config() -> dict:
    """uvicorn's logging plus the `gaitlab` loggers at INFO (gaitlab.audit: who changed what);
    uvicorn applies it in every API process, including the ones it spawns for --api-processes."""
    from uvicorn.config import LOGGING_CONFIG
    config = copy.deepcopy(LOGGING_CONFIG)
    config["formatters"]["gaitlab"] = {"format": "%(asctime)s %(levelname)s %(name)s: %(message)s"}
    config["handlers"]["gaitlab"] = {"class": "logging.StreamHandler", "formatter": "gaitlab",
                                     "stream": "ext://sys.stderr"}
    config["loggers"]["gaitlab"] = {"handlers": ["gaitlab"], "level": "INFO", "propagate": False}
    return config


def _start_workers(n: int) -> subprocess.Popen | None:
    if n == 0:
        return None
    return subprocess.Popen([sys.executable, "-m", "gaitlab.app", "worker", "--concurrency", str(n)],
                            env=os.environ.copy(), preexec_fn=_terminate_with_parent)


def _terminate_with_parent() -> None:
    """In the worker process: get SIGTERM (a clean stop) if `serve` dies without stopping it."""
    import ctypes
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)   # PR_SET_PDEATHSIG
    except OSError:
        pass


def _stop_workers(proc: subprocess.Popen | None) -> None:
    if proc is None or proc.poll() is not None:
        return
    proc.send_signal(signal.SIGTERM)
    try:
        proc.wait(30)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
