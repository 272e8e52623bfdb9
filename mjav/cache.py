"""Content-addressed, atomic, multi-process-safe cache files.

Expensive products (scene builds, navigation grids, RIR bakes) are keyed by a hash of everything
they depend on. Files are written to a temporary name and renamed into place, so a reader never
sees half a file, and several worker processes asking for the same key at once are safe: each may
build, the last rename wins, and every result is identical. A file that fails to load is reported
with a warning and rebuilt.
"""
from __future__ import annotations

import contextlib
import hashlib
import json
import os
import tempfile
import warnings
import zipfile
from pathlib import Path
from typing import Any, Callable, Iterator

import numpy as np

from mjav.errors import CacheCorruptError


def content_hash(*items: Any) -> str:
    """A stable hex digest of numpy arrays, bytes, and JSON-serialisable values."""
    h = hashlib.sha256()
    for item in items:
        if isinstance(item, np.ndarray):
            h.update(str(item.dtype).encode() + str(item.shape).encode())
            h.update(np.ascontiguousarray(item).tobytes())
        elif isinstance(item, (bytes, bytearray)):
            h.update(bytes(item))
        else:
            h.update(json.dumps(item, sort_keys=True, default=str).encode())
        h.update(b"|")
    return h.hexdigest()[:24]


@contextlib.contextmanager
def atomic_file(path: Path) -> Iterator[str]:
    """Yield a temporary path beside ``path``; on success it is synced and renamed to ``path``
    (atomically: readers see the old file or the whole new one) and the folder synced, so the rename
    survives a power cut too; on an error (KeyboardInterrupt included) the temporary file is deleted.
    A process killed outright (SIGKILL) leaves only the temporary ``.<name>.*.tmp``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        yield tmp
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    _fsync_folder(path.parent)


def _fsync_folder(folder: Path) -> None:
    """Make a rename in ``folder`` durable (POSIX; Windows cannot open a folder and needs nothing)."""
    if os.name != "posix":
        return
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file and an atomic rename."""
    with atomic_file(path) as tmp, open(tmp, "wb") as f:
        f.write(data)


def save_npz(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """Atomically save arrays as a compressed .npz with an embedded checksum."""
    import io

    buf = io.BytesIO()
    digest = content_hash(*[arrays[k] for k in sorted(arrays)], sorted(arrays))
    np.savez_compressed(buf, __checksum__=np.array(digest), **arrays)
    atomic_write_bytes(path, buf.getvalue())


def load_npz(path: Path) -> dict[str, np.ndarray]:
    """Load a file written by :func:`save_npz`; raise CacheCorruptError if it does not verify."""
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files if k != "__checksum__"}
            stored = str(z["__checksum__"]) if "__checksum__" in z.files else None
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile) as exc:
        raise CacheCorruptError(f"cache file {path} is unreadable ({exc.__class__.__name__}: {exc})") from exc
    if stored != content_hash(*[arrays[k] for k in sorted(arrays)], sorted(arrays)):
        raise CacheCorruptError(f"cache file {path} failed its checksum")
    return arrays


def cached_arrays(path: Path, build: Callable[[], dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """Return the arrays cached at ``path``, building and saving them if absent or corrupt."""
    if path.exists():
        try:
            return load_npz(path)
        except CacheCorruptError as exc:
            warnings.warn(f"{exc}; rebuilding it", stacklevel=2)
    arrays = build()
    save_npz(path, arrays)
    return arrays
