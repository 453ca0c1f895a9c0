"""Typed service settings, read once from the environment (and an optional `.env`).

Contract (../shared/docs/contracts.md, "CLI"): `GAITLAB_DATA_DIR` (default `./gaitlab-data`),
`DATABASE_URL` (default the SQLite file in the data dir), `GAITLAB_MAX_UPLOAD_MB` (default 200).
The other knobs (leases, limits) exist so tests and operators can tune the queue; their defaults
suit one machine. Like the FastAPI template's `core/config.py`, the settings refuse an unsafe
configuration instead of starting with it (e.g. a world-readable data directory for patient data
is tightened, a non-positive limit is an error).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

from gaitlab.pipeline.errors import GaitlabError

ENV_PREFIX = "GAITLAB_"
MAX_TOKEN_CACHE_S = 60.0


@dataclass(frozen=True)
class Settings:
    data_dir: Path = Path("gaitlab-data")
    database_url: str = ""  # "" = sqlite file in data_dir
    max_upload_mb: float = 200.0
    max_json_kb: float = 1024.0  # every request body but an authenticated upload
    lease_s: float = 60.0  # a running job's lease; renewed by heartbeats
    heartbeat_s: float = 5.0  # how often a worker renews its leases
    poll_s: float = 0.5  # idle worker: how often it looks for work
    max_attempts: int = 3  # a job is failed after this many attempts
    backoff_s: float = 2.0  # retry n waits backoff_s * 2**(n-1)
    job_time_limit_s: float = 3600.0  # a job's child process is killed after this
    job_memory_mb: int = 4096  # address-space limit of a job's child process
    storage_url: str = ""  # "" = the uploads dir; s3://bucket/prefix = object store
    s3_endpoint_url: str = ""  # an S3-compatible server (MinIO, Ceph, …); "" = AWS
    min_free_mb: float = 256.0  # below this free space: uploads 507, workers wait, /health 503
    token_cache_s: float = 5.0  # an API process trusts a checked token this long (0: never)
    environment: str = "production"  # "development" relaxes nothing security-relevant yet

    @property
    def sqlite_path(self) -> Path:
        return self.data_dir / "gaitlab.sqlite3"

    @property
    def url(self) -> str:
        """The SQLAlchemy URL in force."""
        return self.database_url or f"sqlite:///{self.sqlite_path.resolve()}"

    @property
    def uploads_dir(self) -> Path:
        return self.data_dir / "uploads"

    @property
    def admin_token_path(self) -> Path:
        return self.data_dir / "admin-token"

    @property
    def max_upload_bytes(self) -> int:
        return int(self.max_upload_mb * 1024 * 1024)

    @property
    def max_json_bytes(self) -> int:
        return int(self.max_json_kb * 1024)

    def with_overrides(self, **changes: Any) -> Settings:
        return replace(self, **changes)


def _read_dotenv(path: Path) -> dict[str, str]:
    """KEY=VALUE lines of a `.env` file (comments and blanks skipped; no interpolation)."""
    if not path.is_file():
        return {}
    values: dict[str, str] = {}
    for line in path.read_text(encoding="utf-8").splitlines():
        line = line.strip()
        if not line or line.startswith("#") or "=" not in line:
            continue
        key, _, value = line.partition("=")
        values[key.strip().removeprefix("export ").strip()] = value.strip().strip("'\"")
    return values


def _convert(name: str, raw: str, kind: type) -> Any:
    try:
        if kind is Path:
            return Path(raw).expanduser()
        return kind(raw)
    except ValueError:
        raise GaitlabError(
            f"setting {name}={raw!r} is not a valid {kind.__name__}; fix it in the environment or .env"
        ) from None


def load_settings(environ: dict[str, str] | None = None, dotenv: Path | None = Path(".env")) -> Settings:
    """Settings from `environ` (default os.environ) over `.env` over the defaults."""
    env = {**(_read_dotenv(dotenv) if dotenv else {}), **(os.environ if environ is None else environ)}
    values = {}
    kinds = {
        "data_dir": Path,
        "database_url": str,
        "environment": str,
        "storage_url": str,
        "s3_endpoint_url": str,
    }
    for f in fields(Settings):
        key = "DATABASE_URL" if f.name == "database_url" else ENV_PREFIX + f.name.upper()
        if key in env and env[key] != "":
            kind = kinds.get(f.name, type(f.default))
            values[f.name] = _convert(key, env[key], kind)
    settings = Settings(**values)
    _check(settings)
    return settings


def _check(settings: Settings) -> None:
    for name in ("max_upload_mb", "max_json_kb", "lease_s", "heartbeat_s", "poll_s", "job_time_limit_s"):
        if getattr(settings, name) <= 0:
            raise GaitlabError(f"setting {name} must be positive (got {getattr(settings, name)})")
    if settings.max_attempts < 1 or settings.job_memory_mb < 64:
        raise GaitlabError("settings: max_attempts must be ≥ 1 and job_memory_mb ≥ 64")
    if not 0 <= settings.token_cache_s <= MAX_TOKEN_CACHE_S:
        raise GaitlabError(
            f"setting token_cache_s must be 0…{MAX_TOKEN_CACHE_S:g} s (got "
            f"{settings.token_cache_s}): a revoked token is accepted for up to this long"
        )
    if settings.heartbeat_s >= settings.lease_s:
        raise GaitlabError(
            f"setting heartbeat_s ({settings.heartbeat_s}) must be shorter than "
            f"lease_s ({settings.lease_s}), or every lease expires between heartbeats"
        )
    url = settings.database_url
    if url and not url.startswith(("sqlite", "postgresql")):
        raise GaitlabError(
            f"DATABASE_URL {url.split(':')[0]}:… is not supported; use "
            "postgresql+psycopg://user@host/db or leave it empty for SQLite"
        )


def prepare_data_dir(settings: Settings) -> None:
    """Create the data directory (mode 0700: it holds patient data and the admin token)."""
    for folder in (settings.data_dir, settings.uploads_dir):
        folder.mkdir(parents=True, exist_ok=True)
    os.chmod(settings.data_dir, 0o700)
