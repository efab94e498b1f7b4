"""Keep numba's on-disk kernel cache in step with the sources it was compiled from.

numba checks a cached kernel against its own file only (modification time and size): a
kernel that calls, and so inlines, a kernel of another module (the soil-bin load balance
and the coupling inline the wheel-soil kernel of ``physics/stresses.py`` and
``physics/side_face.py``) keeps running the old code after that other module is edited.
:func:`drop_stale` keys the whole cache on a hash of every source that holds a compiled
kernel: when the hash changes, every cached kernel of the package is dropped (each is
compiled again on its first call) and the new hash is written beside them. Best effort: a
read-only install, where numba cannot cache in the package either, is left as it is.
"""

from __future__ import annotations

import hashlib
import pathlib

from terramj.util.outdir import write_atomic

__all__ = ["STAMP", "sources_hash", "drop_stale"]

#: The file, in the package's top ``__pycache__``, that holds the hash of the sources the
#: cached kernels were compiled from.
STAMP = "kernel_sources.sha256"


def sources_hash(root: pathlib.Path) -> str:
    """SHA-256 of every ``*.py`` under ``root`` that imports numba (path and content)."""
    digest = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        text = path.read_bytes()
        if b"numba" in text:
            digest.update(str(path.relative_to(root)).encode())
            digest.update(text)
    return digest.hexdigest()


def drop_stale(root: pathlib.Path) -> int:
    """Delete the cached kernels (``__pycache__/*.nbi``, ``*.nbc``) under ``root`` when the
    kernel sources' hash differs from the stamp's, then write the stamp; the number of files
    deleted (0 when the cache is in step or cannot be written)."""
    stamp = root / "__pycache__" / STAMP
    try:
        current = sources_hash(root)
        if stamp.is_file() and stamp.read_text().strip() == current:
            return 0
        dropped = 0
        for cache in [*root.rglob("__pycache__/*.nbi"), *root.rglob("__pycache__/*.nbc")]:
            cache.unlink(missing_ok=True)
            dropped += 1
        stamp.parent.mkdir(exist_ok=True)
        write_atomic(stamp, lambda path: path.write_text(current + "\n"))
        return dropped
    except OSError:
        return 0
