"""Keep numba's on-disk cache of the dynamics kernels consistent with their sources.

numba (`cache=True`) re-validates a cached function against ITS OWN source file only; a cached kernel
that calls kernels of other modules (run_kernel → open_chain, closed_chain, …) would silently keep
stale machine code after one of those modules changes. On import, the package hashes all kernel
sources and, when the hash differs from the one stored beside the cache, deletes this package's
cache files so that numba recompiles. A read-only or missing cache folder is left alone.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent
SOURCES = (
    "open_chain.py",
    "closed_chain.py",
    "moment_splines.py",
    "chain_kinematics.py",
    "energy.py",
    "integrators.py",
    "kernel_cache.py",
)


def sources_hash() -> str:
    digest = hashlib.sha256()
    for name in SOURCES:
        digest.update((PACKAGE / name).read_bytes())
    return digest.hexdigest()


def cache_folder() -> Path:
    override = os.environ.get("NUMBA_CACHE_DIR")
    if override:  # numba mirrors the package path under the override
        return Path(override) / PACKAGE.relative_to(PACKAGE.anchor) / "__pycache__"
    return PACKAGE / "__pycache__"


def invalidate_stale_cache() -> bool:
    """Delete stale kernel cache files; True if anything was deleted."""
    folder = cache_folder()
    stamp = folder / "dynamics-kernels.sha256"
    try:
        current = sources_hash()
        if stamp.exists() and stamp.read_text().strip() == current:
            return False
        removed = False
        for path in list(folder.glob("*.nbi")) + list(folder.glob("*.nbc")):
            path.unlink(missing_ok=True)
            removed = True
        folder.mkdir(parents=True, exist_ok=True)
        stamp.write_text(current)
        return removed
    except OSError:
        return False
