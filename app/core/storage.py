"""Uploaded files, stored once and named by their content (sha256), outside the database.

Layout: `<uploads>/<sha[0:2]>/<sha[2:4]>/<sha>`. A file is written to a temporary name
(`.upload-*`, 0600) in the uploads folder, fsynced, then renamed into place (atomic on POSIX), so a
reader never sees half a file and an interrupted upload leaves no blob under a real name. Storing
the same content twice is a no-op. Files are read-only (0400) once stored; folders are 0700.

Two back-ends behind one class (`storage_for(settings)` picks):
    Storage            the local directory (default; one host, or a shared file system)
    ObjectStorage      an S3-compatible bucket (`GAITLAB_STORAGE_URL=s3://bucket/prefix`, optional
                       `GAITLAB_S3_ENDPOINT_URL` for MinIO, Ceph, …; credentials the AWS way), so
                       API and workers on several hosts share the files. The local directory is
                       then a cache: `path_for` fetches an object into it on first use.

Reconciliation (`sweep_temp_files`, `stored_hashes`, `rehash`) is used at start-up and by
`gaitlab check-integrity` (gaitlab.app.services.integrity).
"""

from __future__ import annotations

import errno
import functools
import hashlib
import io
import os
import re
import shutil
import tempfile
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO

from gaitlab.app.core.config import Settings
from gaitlab.app.core.errors import TooLarge, Unavailable
from gaitlab.pipeline.errors import GaitlabError

CHUNK_BYTES = 1 << 20
TEMP_PREFIX = ".upload-"
_SHA256 = re.compile(r"^[0-9a-f]{64}$")


class StorageUnavailable(Unavailable):
    """The object store cannot be reached or refused the request (API: 503)."""


@dataclass(frozen=True)
class StoredFile:
    sha256: str
    size_bytes: int
    path: Path
    head: bytes  # the first bytes, for format detection
    created: bool = True  # False: the same content was stored before


def _private_dir(folder: Path) -> None:
    folder.mkdir(parents=True, exist_ok=True, mode=0o700)
    os.chmod(folder, 0o700)


class Storage:
    """The local-directory store."""

    def __init__(self, root: Path, *, min_free_bytes: int = 0):
        self.root = Path(root)
        self.min_free_bytes = min_free_bytes

    def _check_free_space(self) -> None:
        """Refuse to start a write that would leave less than `min_free_bytes` (ENOSPC: the API
        answers 507, a worker waits)."""
        if self.min_free_bytes and shutil.disk_usage(self.root).free < self.min_free_bytes:
            raise OSError(errno.ENOSPC, "less free space than GAITLAB_MIN_FREE_MB on the uploads disk")

    def path_for(self, sha256: str) -> Path:
        """The local path of the stored file (object store: fetched into the cache first)."""
        return self._local(sha256)

    def _local(self, sha256: str) -> Path:
        if not _SHA256.match(sha256):
            raise GaitlabError(f"{sha256!r} is not a sha256 hex digest")
        return self.root / sha256[:2] / sha256[2:4] / sha256

    def exists(self, sha256: str) -> bool:
        return self._local(sha256).is_file()

    def put_stream(
        self,
        source: BinaryIO,
        *,
        max_bytes: int,
        head_bytes: int = 4096,
        check: Callable[[Path, int], None] | None = None,
    ) -> StoredFile:
        """Copy `source` into the store; raise TooLarge past `max_bytes`. `check(tmp_path, size)`
        runs before the file takes its real name; when it (or anything) raises, nothing is kept."""
        _private_dir(self.root)
        self._check_free_space()
        digest, size, head = hashlib.sha256(), 0, b""
        fd, tmp_name = tempfile.mkstemp(prefix=TEMP_PREFIX, dir=self.root)
        try:
            with os.fdopen(fd, "wb") as tmp:
                while chunk := source.read(CHUNK_BYTES):
                    size += len(chunk)
                    if size > max_bytes:
                        raise TooLarge(
                            f"the file is larger than the limit of {max_bytes} bytes (GAITLAB_MAX_UPLOAD_MB)"
                        )
                    if len(head) < head_bytes:
                        head += chunk[: head_bytes - len(head)]
                    digest.update(chunk)
                    tmp.write(chunk)
                tmp.flush()
                os.fsync(tmp.fileno())
            if check is not None:
                check(Path(tmp_name), size)
            sha = digest.hexdigest()
            final, created = self._place(Path(tmp_name), sha)
            return StoredFile(sha, size, final, head, created)
        finally:
            if os.path.exists(tmp_name):
                os.unlink(tmp_name)

    def put_bytes(self, data: bytes) -> StoredFile:
        return self.put_stream(io.BytesIO(data), max_bytes=max(len(data), 1))

    def _place(self, tmp: Path, sha: str) -> tuple[Path, bool]:
        final = self._local(sha)
        if final.is_file():
            return final, False  # same content already stored
        _private_dir(final.parent.parent)
        _private_dir(final.parent)
        os.chmod(tmp, 0o400)
        os.replace(tmp, final)
        return final, True

    # --- reconciliation -----------------------------------------------------------------------
    def sweep_temp_files(self, older_than_s: float = 0.0) -> list[str]:
        """Delete `.upload-*` temporary files left by an interrupted upload (a killed API
        process), older than `older_than_s`. Returns their names."""
        if not self.root.is_dir():
            return []
        removed, now = [], time.time()
        for path in self.root.glob(TEMP_PREFIX + "*"):
            try:
                if now - path.stat().st_mtime >= older_than_s:
                    path.unlink()
                    removed.append(path.name)
            except FileNotFoundError:  # another process swept it first
                pass
        return removed

    def stored_hashes(self) -> Iterator[tuple[str, float]]:
        """(sha256, modification time) of every stored file."""
        if not self.root.is_dir():
            return
        for path in self.root.glob("[0-9a-f][0-9a-f]/[0-9a-f][0-9a-f]/*"):
            if _SHA256.match(path.name):
                yield path.name, path.stat().st_mtime

    def open_stored(self, sha256: str) -> BinaryIO:
        return open(self._local(sha256), "rb")

    def rehash(self, sha256: str) -> str | None:
        """The sha256 of the stored content (None when it is missing)."""
        try:
            with self.open_stored(sha256) as stream:
                return _digest(stream)
        except FileNotFoundError:
            return None

    def delete(self, sha256: str) -> None:
        """Remove a stored file (orphans only: a file no trial refers to)."""
        self._local(sha256).unlink(missing_ok=True)

    def describe(self) -> str:
        return "local directory"


def _digest(stream: BinaryIO) -> str:
    digest = hashlib.sha256()
    while chunk := stream.read(CHUNK_BYTES):
        digest.update(chunk)
    return digest.hexdigest()


class ObjectStorage(Storage):
    """An S3-compatible bucket, with the local directory as a cache of what this host has used.
    Objects are written once (the key is the content's sha256), so the cache never goes stale."""

    def __init__(
        self,
        cache_root: Path,
        bucket: str,
        prefix: str = "",
        *,
        endpoint_url: str | None = None,
        client: Any = None,  # a boto3 S3 client (boto3 has no stubs here)
        min_free_bytes: int = 0,
    ):
        super().__init__(cache_root, min_free_bytes=min_free_bytes)
        self.bucket, self.prefix = bucket, prefix.strip("/")
        self.client = client or _s3_client(endpoint_url)

    def key(self, sha256: str) -> str:
        self._local(sha256)  # validates the digest
        name = f"{sha256[:2]}/{sha256[2:4]}/{sha256}"
        return f"{self.prefix}/{name}" if self.prefix else name

    def put_stream(self, source: BinaryIO, **kwargs: Any) -> StoredFile:
        stored = super().put_stream(source, **kwargs)
        if not self._remote_exists(stored.sha256):
            self._call(
                "upload", self.client.upload_file, str(stored.path), self.bucket, self.key(stored.sha256)
            )
            return StoredFile(stored.sha256, stored.size_bytes, stored.path, stored.head, True)
        return stored

    def path_for(self, sha256: str) -> Path:
        local = self._local(sha256)
        if not local.is_file() and self._remote_exists(sha256):
            self._fetch(sha256, local)
        return local

    def _fetch(self, sha256: str, local: Path) -> None:
        _private_dir(self.root)
        fd, tmp_name = tempfile.mkstemp(prefix=TEMP_PREFIX, dir=self.root)
        try:
            with os.fdopen(fd, "wb") as tmp:
                self._call("download", self.client.download_fileobj, self.bucket, self.key(sha256), tmp)
                tmp.flush()
                os.fsync(tmp.fileno())
            with open(tmp_name, "rb") as check:
                if _digest(check) != sha256:
                    raise StorageUnavailable(
                        f"object {self.key(sha256)} does not match its sha256; run `gaitlab check-integrity`"
                    )
            self._place(Path(tmp_name), sha256)
        finally:
            if os.path.exists(tmp_name):
                os.unlink(tmp_name)

    def exists(self, sha256: str) -> bool:
        return self._remote_exists(sha256)

    def _remote_exists(self, sha256: str) -> bool:
        # deferred: botocore (with boto3, the optional `s3` extra) exists only where an object store is used
        from botocore.exceptions import ClientError  # noqa: PLC0415

        try:
            self.client.head_object(Bucket=self.bucket, Key=self.key(sha256))
            return True
        except ClientError as error:
            if error.response.get("Error", {}).get("Code") in ("404", "NoSuchKey", "NotFound"):
                return False
            raise StorageUnavailable(f"the object store refused a look-up ({_code(error)})") from None
        except _outages() as error:
            raise _unavailable("look-up", error) from None

    def stored_hashes(self) -> Iterator[tuple[str, float]]:
        paginator = self.client.get_paginator("list_objects_v2")
        start = f"{self.prefix}/" if self.prefix else ""
        for page in paginator.paginate(Bucket=self.bucket, Prefix=start):
            for item in page.get("Contents", []):
                name = item["Key"].rsplit("/", 1)[-1]
                if _SHA256.match(name):
                    yield name, item["LastModified"].timestamp()

    def open_stored(self, sha256: str) -> BinaryIO:
        # deferred: botocore (with boto3, the optional `s3` extra) exists only where an object store is used
        from botocore.exceptions import ClientError  # noqa: PLC0415

        try:
            body = self.client.get_object(Bucket=self.bucket, Key=self.key(sha256))["Body"]
        except ClientError as error:
            if error.response.get("Error", {}).get("Code") in ("404", "NoSuchKey", "NotFound"):
                raise FileNotFoundError(self.key(sha256)) from None
            raise
        return body

    def delete(self, sha256: str) -> None:
        self._call("delete", self.client.delete_object, Bucket=self.bucket, Key=self.key(sha256))
        super().delete(sha256)

    def describe(self) -> str:
        return f"object store s3://{self.bucket}/{self.prefix}"

    def _call(self, what: str, method: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
        try:
            return method(*args, **kwargs)
        except _outages() as error:
            raise _unavailable(what, error) from None


def _code(error: Any) -> str:  # a botocore ClientError (no stubs)
    return str(error.response.get("Error", {}).get("Code", "error"))


def _outages() -> tuple[type[Exception], ...]:
    """What an unreachable or refusing object store raises (anything else is a bug)."""
    # deferred: botocore (with boto3, the optional `s3` extra) exists only where an object store is used
    from botocore.exceptions import BotoCoreError, ClientError  # noqa: PLC0415

    return BotoCoreError, ClientError, ConnectionError


def _unavailable(what: str, error: Exception) -> StorageUnavailable:
    return StorageUnavailable(
        f"the object store failed a {what} ({type(error).__name__}); "
        "check GAITLAB_STORAGE_URL, GAITLAB_S3_ENDPOINT_URL and credentials"
    )


def _s3_client(endpoint_url: str | None) -> Any:  # a boto3 S3 client (no stubs)
    try:
        # deferred: boto3 is the optional `s3` extra, which only object-store deployments install
        import boto3  # noqa: PLC0415
    except ImportError:
        raise GaitlabError("GAITLAB_STORAGE_URL=s3://… needs boto3: pip install 'gaitlab[s3]'") from None
    return boto3.client("s3", endpoint_url=endpoint_url or None)


def storage_for(settings: Settings) -> Storage:
    """The store the settings name: the uploads directory, or the S3 bucket with it as cache
    (one client per process and bucket: creating a boto3 client costs tens of ms)."""
    min_free = int(settings.min_free_mb * 1024 * 1024)
    if not settings.storage_url:
        return Storage(settings.uploads_dir, min_free_bytes=min_free)
    return _object_storage(settings.storage_url, settings.s3_endpoint_url, settings.uploads_dir, min_free)


@functools.lru_cache(maxsize=8)
def _object_storage(url: str, endpoint_url: str, cache_root: Path, min_free: int) -> ObjectStorage:
    if not url.startswith("s3://") or len(url) <= len("s3://"):
        raise GaitlabError(
            f"GAITLAB_STORAGE_URL {url!r} is not supported; use s3://bucket/prefix "
            "or leave it empty for the local uploads directory"
        )
    bucket, _, prefix = url[len("s3://") :].partition("/")
    return ObjectStorage(
        cache_root, bucket, prefix, endpoint_url=endpoint_url or None, min_free_bytes=min_free
    )
