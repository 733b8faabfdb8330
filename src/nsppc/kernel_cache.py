"""The on-disk cache of the compiled kernels, kept in step with the package's sources.

Numba's cache (``cache=True``) is invalidated when the file of the cached function changes, but not when a
kernel it calls from another file changes (a documented limitation): after an edit of ``nullspace.py`` alone, a
cached ``control_law.control_step`` would go on running the old basis code. :func:`refresh` therefore keys the
whole cache folder on a hash of every source file of the package, and empties it when the hash changes. It runs
once, when :mod:`nsppc.linalg` (imported by every kernel module) is imported, before any kernel is loaded.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numba

from .atomic import atomic_write_bytes

#: The file, in the cache folder, holding the hash of the sources the cached kernels were compiled from.
STAMP_NAME = "nsppc-sources.sha256"
PACKAGE = Path(__file__).resolve().parent


@numba.njit(cache=True)
def _probe() -> int:  # never called: its cache locator tells where this package's kernels are cached
    return 0


def sources_hash(package: Path = PACKAGE) -> str:
    """SHA-256 of the names and contents of the package's Python files."""
    digest = hashlib.sha256()
    for source in sorted(package.glob("*.py")):
        digest.update(source.name.encode())
        digest.update(source.read_bytes())
    return digest.hexdigest()


def cache_folder() -> Path | None:
    """Where Numba caches this package's kernels (in ``__pycache__``, or under ``NUMBA_CACHE_DIR``)."""
    folder = getattr(getattr(_probe, "_cache", None), "cache_path", None)
    return None if folder is None else Path(folder)


def refresh(folder: Path | None = None, package: Path = PACKAGE) -> bool:
    """Empty the kernel cache ``folder`` if it was filled from other sources than ``package``'s.

    Returns:
        Whether cached kernels were dropped (the next call of each kernel compiles it again). A folder that cannot
        be read or written is left alone: Numba then compiles in memory.
    """
    folder = cache_folder() if folder is None else folder
    if folder is None:
        return False
    stamp = sources_hash(package)
    stamp_file = folder / STAMP_NAME
    try:
        if stamp_file.read_text() == stamp:
            return False
    except OSError:
        pass
    try:
        for cached in (*folder.glob("*.nbi"), *folder.glob("*.nbc")):
            cached.unlink(missing_ok=True)
        folder.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(stamp_file, stamp.encode())
    except OSError:
        return False
    return True
