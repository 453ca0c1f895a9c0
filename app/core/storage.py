"""Uploaded files, stored once and named by their content (sha256), outside the database.

Layout: `<uploads>/<sha[0:2]>/<sha[2:4]>/<sha>`. A file is written to a temporary name in the
same folder, fsynced, then renamed into place (atomic on POSIX), so a reader never sees half a file
and an interrupted upload leaves no blob under a real name. Storing the same content twice is a
no-op. Files are read-only (0400) once stored.
"""
from __future__ import annotations

import hashlib
import os
import re
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO, Callable

from gaitlab.app.core.errors import TooLarge
from gaitlab.pipeline.errors import GaitlabError

CHUNK_BYTES = 1 << 20
_SHA256 = re.compile(r"^[0-9a-f]{64}$")


@dataclass(frozen=True)
class StoredFile:
    sha256: str
    size_bytes: int
    path: Path
    head: bytes          # the first bytes, for format detection


class Storage:
    def __init__(self, root: Path):
        self.root = Path(root)

    def path_for(self, sha256: str) -> Path:
        if not _SHA256.match(sha256):
            raise GaitlabError(f"{sha256!r} is not a sha256 hex digest")
        return self.root / sha256[:2] / sha256[2:4] / sha256

    def exists(self, sha256: str) -> bool:
        return self.path_for(sha256).is_file()

    def put_stream(self, source: BinaryIO, *, max_bytes: int, head_bytes: int = 4096,
                   check: Callable[[Path, int], None] | None = None) -> StoredFile:
        """Copy `source` into the store; raise TooLarge past `max_bytes`. `check(tmp_path, size)`
        runs before the file takes its real name; when it (or anything) raises, nothing is kept."""
        self.root.mkdir(parents=True, exist_ok=True)
        digest, size, head = hashlib.sha256(), 0, b""
        fd, tmp_name = tempfile.mkstemp(prefix=".upload-", dir=self.root)
        try:
            with os.fdopen(fd, "wb") as tmp:
                while chunk := source.read(CHUNK_BYTES):
                    size += len(chunk)
                    if size > max_bytes:
                        raise TooLarge(f"the file is larger than the limit of {max_bytes} bytes "
                                       "(GAITLAB_MAX_UPLOAD_MB)")
                    if len(head) < head_bytes:
                        head += chunk[: head_bytes - len(head)]
                    digest.update(chunk)
                    tmp.write(chunk)
                tmp.flush()
                os.fsync(tmp.fileno())
            if check is not None:
                check(Path(tmp_name), size)
            sha = digest.hexdigest()
            final = self._place(Path(tmp_name), sha)
            return StoredFile(sha, size, final, head)
        finally:
            if os.path.exists(tmp_name):
                os.unlink(tmp_name)

    def put_bytes(self, data: bytes) -> StoredFile:
        import io
        return self.put_stream(io.BytesIO(data), max_bytes=max(len(data), 1))

    def _place(self, tmp: Path, sha: str) -> Path:
        final = self.path_for(sha)
        if final.is_file():
            return final                    # same content already stored
        final.parent.mkdir(parents=True, exist_ok=True)
        os.chmod(tmp, 0o400)
        os.replace(tmp, final)
        return final
