"""Content-addressed, atomic, multi-process-safe cache files.

Expensive products (scene builds, navigation grids, RIR bakes) are keyed by a hash of everything
they depend on. Files are written to a temporary name and renamed into place, so a reader never
sees half a file, and several worker processes asking for the same key at once are safe: each may
build, the last rename wins, and every result is identical.

Every cache read goes through :func:`open_cache` (any load error becomes a CacheCorruptError naming
the file) or :func:`read_cache` (the same, as a one-line warning and a miss), so a damaged file of
any kind is reported with its path and rebuilt. Formats that could load garbage silently carry a
checksum (``.npz`` an embedded digest, spectrogram tables a CRC-32 per source, episode files and
scene folders a content digest). Files are created with the permissions the umask allows (as
``open`` would), not tempfile's private 0600, so a cache folder can be shared between users.
"""
from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import os
import tempfile
import time
import warnings
from pathlib import Path
from typing import Any, Callable, Iterator, TypeVar

import numpy as np

from mjav.errors import CacheCorruptError

try:
    import fcntl
except ImportError:  # Windows
    fcntl = None  # type: ignore[assignment]

log = logging.getLogger(__name__)

T = TypeVar("T")


def current_umask() -> int:
    """The process umask, read without changing it where /proc allows (os.umask must set one)."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def follow_umask(path: str | Path, folder: bool = False) -> None:
    """Give a file (0666) or folder (0777) made by tempfile (0600 / 0700) the umask's permissions."""
    os.chmod(path, (0o777 if folder else 0o666) & ~current_umask())


def open_cache(path: Path, load: Callable[[Path], T], what: str = "cache file") -> T:
    """``load(path)``; any error it raises becomes a CacheCorruptError naming ``what`` and the path.

    Loaders of mjav's formats raise anything from EOFError (a zero-length .npy) to zlib.error (a
    flipped byte in an .npz member) or NotImplementedError (a flipped compression flag); all mean
    the same thing to a cache: the file is unusable.
    """
    try:
        return load(path)
    except (CacheCorruptError, MemoryError):  # out of memory says nothing about the file
        raise
    except Exception as exc:  # noqa: BLE001 - see above: the loaders raise many unrelated types
        raise CacheCorruptError(f"{what} {path} is unreadable ({exc.__class__.__name__}: {exc})") from exc


def read_cache(path: Path, load: Callable[[Path], T], what: str = "cache file",
               then: str = "rebuilding it") -> T | None:
    """``load(path)``, or None when the file is absent or unusable (then after a one-line warning
    naming the file and ``then``, what the caller does instead)."""
    if not os.path.exists(path):
        return None
    try:
        return open_cache(path, load, what)
    except CacheCorruptError as exc:
        warnings.warn(f"{exc}; {then}", stacklevel=3)
        return None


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
    A writer killed outright (kill -9, out of memory) leaves its temporary ``.<name>.*.tmp`` behind;
    the next write into the same folder removes it (:func:`clean_stale_temps`)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    clean_stale_temps(path.parent)
    fd, tmp = _locked_temp(path)
    try:
        follow_umask(tmp)
        yield tmp
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
        _fsync_folder(path.parent)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    finally:
        _release_temp(fd, tmp)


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


def _read_npz(path: Path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files if k != "__checksum__"}
        stored = str(z["__checksum__"]) if "__checksum__" in z.files else None
    if stored != content_hash(*[arrays[k] for k in sorted(arrays)], sorted(arrays)):
        raise CacheCorruptError(f"cache file {path} failed its checksum")
    return arrays


def load_npz(path: Path) -> dict[str, np.ndarray]:
    """Load a file written by :func:`save_npz`; raise CacheCorruptError if it does not verify."""
    return open_cache(Path(path), _read_npz)


def cached_arrays(path: Path, build: Callable[[], dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """Return the arrays cached at ``path``, building and saving them if absent or corrupt."""
    arrays = read_cache(path, load_npz)
    if arrays is not None:
        return arrays
    arrays = build()
    save_npz(path, arrays)
    return arrays


# ---------------------------------------------------------------------- temporary files of killed writers
# A writer holds an exclusive lock on its temporary file until the rename; the OS drops the lock when
# the writer dies (kill -9 included), so an unlocked temporary file belongs to nobody and is removed.
_OWN_TEMPS: set[str] = set()  # this process's live temporary files (NFS locks do not exclude their own process)


def _locked_temp(path: Path) -> tuple[int | None, str]:
    """A new temporary file beside ``path``, held locked (no lock where fcntl is missing: Windows)."""
    while True:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        if fcntl is None:
            os.close(fd)
            return None, tmp
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            if os.stat(tmp).st_ino == os.fstat(fd).st_ino:  # not removed by a cleaner before the lock
                _OWN_TEMPS.add(tmp)
                return fd, tmp
        except OSError:  # a cleaner holds it, or it is gone
            pass
        os.close(fd)


def _release_temp(fd: int | None, tmp: str) -> None:
    _OWN_TEMPS.discard(tmp)
    if fd is not None:
        os.close(fd)


def clean_stale_temps(folder: Path, min_age_without_locks: float = 86400.0) -> int:
    """Delete the temporary files in ``folder`` left by writers that died (unlocked ones; where file
    locks are missing, those older than ``min_age_without_locks`` seconds). Returns the bytes freed."""
    freed = 0
    try:
        names = [n for n in os.listdir(folder) if n.startswith(".") and n.endswith(".tmp")]
    except OSError:
        return 0
    for name in names:
        tmp = os.path.join(folder, name)
        if tmp in _OWN_TEMPS:
            continue
        try:
            if fcntl is None:
                st = os.stat(tmp)
                if time.time() - st.st_mtime > min_age_without_locks:
                    os.unlink(tmp)
                    freed += st.st_size
                continue
            fd = os.open(tmp, os.O_RDONLY)
        except OSError:
            continue
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            st = os.fstat(fd)
            if os.stat(tmp).st_ino == st.st_ino:
                os.unlink(tmp)
                freed += st.st_size
        except OSError:  # locked by a live writer, or already gone
            pass
        finally:
            os.close(fd)
    if freed:
        log.info("removed %.1f MB of temporary files of interrupted writes in %s", freed / 1e6, folder)
    return freed
