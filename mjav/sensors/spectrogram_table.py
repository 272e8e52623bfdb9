"""Spectrogram tables: every observation of a scene and sound baked ahead, read at lookup cost.

An observation depends only on (sound, source, receiver, heading bin), and :class:`BinauralAudio`
caches the ones it meets. But a trajectory mostly meets new ones (a geodesic oracle misses 58-88%
of its steps: every forward step reaches a new receiver, every turn a new heading bin), so a
rendered observation still costs ~1-1.5 ms per step on average. A table holds all S x R x bins
observations of one scene and sound, float16, in one ``.npy`` file of the cache; it is opened
memory-mapped, so the env workers on one machine share it through the page cache, and an
observation costs a lookup and a float16 -> float32 conversion.

Sizes at 10 degree bins (36; 6.76 kB per observation): room_0 (48 x 67) 0.78 GB, apartment_0
(48 x 216) 2.5 GB; 2 degree bins are 5x that. Tables are opt-in: ``mjav-bake --scene NAME
--spectrograms --heading-bin 10``, or the task option ``spectrogram_table="bake"``.

Files: ``<scene>-<key>.npy`` (S, R, bins, 65, 26, 2) float16 and ``<scene>-<key>.json`` beside it
(written last: a table without its JSON is incomplete) with the shape and a CRC-32 per source. The
key hashes the acoustic bake (whose key holds the bake's ENGINE_VERSION), the sound's samples, the
head, the bins, the tail-noise seed, TABLE_VERSION and the renderer's RENDER_VERSION. Opening in a
main process verifies every source (a corrupt table is rebuilt with a warning); an env worker
verifies a source the first time it reads it and, if it fails, renders that source's observations
instead, with a warning that says how to rebuild.
"""
from __future__ import annotations

import dataclasses
import json
import logging
import os
import time
import warnings
import zlib
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from mjav.acoustics import render
from mjav.cache import atomic_file, atomic_write_bytes, content_hash, open_cache
from mjav.parallel import map_with_progress
from mjav.paths import keyed_cache_file

if TYPE_CHECKING:  # pragma: no cover
    from mjav.sensors.audio import BinauralAudio

log = logging.getLogger(__name__)

TABLE_VERSION = 1
TABLE_DTYPE = np.float16
OBS_SHAPE = (65, 26, 2)


def head_signature(head: Any) -> Any:
    """What a head model's output depends on, for the table key."""
    if dataclasses.is_dataclass(head):
        return [type(head).__name__, dataclasses.asdict(head)]
    if hasattr(head, "hrir"):  # measured: the data itself
        return [type(head).__name__, content_hash(head.hrir, head.ear_delay, head.directions)]
    return type(head).__name__


def table_key(audio: BinauralAudio) -> str:
    """Content hash of everything a table's observations depend on (the renderer's version included)."""
    return content_hash(audio.bake.meta["key"], audio.sound, head_signature(audio.head), audio.n_bins,
                        audio.seed, TABLE_VERSION, render.RENDER_VERSION)


def table_path(audio: BinauralAudio) -> Path:
    """Where the table of ``audio``'s bake, sound, head, bins and seed lives in the cache."""
    return keyed_cache_file("spectrograms", audio.bake.meta.get("scene", "scene"), table_key(audio), ".npy")


class SpectrogramTable:
    """A baked table, memory-mapped; :meth:`get` returns an observation or None for a corrupt source."""

    def __init__(self, path: Path, data: np.ndarray, crc: list[int]) -> None:
        self.path = Path(path)
        self.data = data
        self._crc = crc
        self._state = np.zeros(data.shape[0], np.int8)  # 0 unchecked, 1 good, -1 corrupt

    @classmethod
    def open(cls, path: Path, shape: tuple[int, ...], verify: str = "lazy") -> SpectrogramTable | None:
        """The table at ``path`` if it is complete and has ``shape``; None if absent or incomplete.

        Raises CacheCorruptError (with the path) if it exists but cannot be read, or if ``verify="full"``
        finds a source that fails its checksum.
        """
        from mjav.errors import CacheCorruptError

        meta_path = path.with_suffix(".json")
        if not meta_path.exists() or not path.exists():
            return None
        meta_shape, crc = open_cache(meta_path, _read_meta, "spectrogram table metadata")
        data = open_cache(path, _map_table, "spectrogram table")
        if tuple(data.shape) != tuple(shape) or data.dtype != TABLE_DTYPE or meta_shape != tuple(shape) \
                or len(crc) != shape[0]:
            raise CacheCorruptError(f"spectrogram table {path} has shape {data.shape} {data.dtype}, expected {tuple(shape)} "
                                    f"{np.dtype(TABLE_DTYPE)}")
        table = cls(path, data, crc)
        if verify == "full":
            bad = [s for s in range(shape[0]) if not table._check(s, warn=False)]
            if bad:
                raise CacheCorruptError(f"spectrogram table {path}: sources {bad[:5]}{'...' if len(bad) > 5 else ''} "
                                        "fail their checksums")
        return table

    def _check(self, source: int, warn: bool = True) -> bool:
        if self._state[source] == 0:
            good = zlib.crc32(np.ascontiguousarray(self.data[source])) == self._crc[source]
            self._state[source] = 1 if good else -1
            if not good and warn:
                warnings.warn(f"spectrogram table {self.path}: source {source} fails its checksum (the file is "
                              "corrupt); its observations are rendered instead. Delete the file or re-run "
                              "`mjav-bake --spectrograms` to rebuild it", stacklevel=3)
        return bool(self._state[source] == 1)

    def get(self, source: int, receiver: int, heading_bin: int) -> np.ndarray | None:
        """(65, 26, 2) float32 observation (read-only), or None if the source's block is corrupt."""
        if not self._check(source):
            return None
        out = self.data[source, receiver, heading_bin].astype(np.float32)
        out.flags.writeable = False
        return out


def _read_meta(path: Path) -> tuple[tuple[int, ...], list[int]]:
    """The shape and per-source CRC-32s a table's JSON records."""
    meta = json.loads(path.read_text())
    return tuple(int(n) for n in meta["shape"]), [int(c) for c in meta["crc32"]]


def _map_table(path: Path) -> np.ndarray:
    """Memory-map a ``.npy`` table after checking that the file holds as many bytes as its header
    promises (reading past the end of a short mapping would kill the process with SIGBUS).

    A file truncated by another process *while* it is mapped cannot be caught in Python: the next
    read of a lost page raises SIGBUS. Cache files are only ever replaced by a rename, which leaves
    mapped readers the old inode, so only an outside tool truncating in place can do that.
    """
    from mjav.errors import CacheCorruptError

    with open(path, "rb") as f:
        version = np.lib.format.read_magic(f)
        read_header = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
        shape, fortran, dtype = read_header(f)
        offset = f.tell()
        size = os.fstat(f.fileno()).st_size
    expected = offset + int(np.prod(shape, dtype=np.int64)) * dtype.itemsize
    if size != expected:
        raise CacheCorruptError(f"spectrogram table {path} holds {size} bytes but its header describes {expected} "
                                "(truncated or overwritten)")
    return np.memmap(path, dtype=dtype, mode="r", offset=offset, shape=shape, order="F" if fortran else "C")


# ---------------------------------------------------------------------- baking
@dataclasses.dataclass(frozen=True)
class _AudioRecipe:
    """What a bake worker needs to rebuild the BinauralAudio (picklable)."""

    store: Any  # the acoustic bake's mjav.acoustics.bake.SourceStore (its sources all baked)
    sound: Any  # a shipped sound's name or a float32 array
    head: Any
    heading_bin_deg: float
    seed: int

    @classmethod
    def of(cls, audio: BinauralAudio) -> _AudioRecipe:
        if audio.bake.path is None:
            raise ValueError("spectrogram tables need a cached acoustic bake (bake(..., use_cache=True))")
        sound = audio.sound_key if not audio.sound_key.startswith("array:") else np.asarray(audio.sound)
        return cls(audio.bake.store, sound, audio.head, float(np.rad2deg(audio.heading_bin)), int(audio.seed))

    def build(self) -> BinauralAudio:
        from mjav.sensors.audio import BinauralAudio

        return BinauralAudio(self.store.open(), self.sound, head=self.head, heading_bin_deg=self.heading_bin_deg,
                             seed=self.seed, cache_size=1)


_worker: dict[str, Any] = {}


def _init_worker(recipe: _AudioRecipe, path: str) -> None:
    _worker["audio"] = recipe.build()
    _worker["path"] = path


def _bake_source(source: int) -> int:
    """Fill the table's block of one source (all receivers x bins); return its CRC-32."""
    from mjav.sensors.audio import spectrogram

    audio: BinauralAudio = _worker["audio"]
    data = np.load(_worker["path"], mmap_mode="r+")
    headings = np.arange(audio.n_bins) * audio.heading_bin
    for r in range(audio.bake.num_receivers):
        waves = np.stack([audio.pairs.signal(audio.sound_key, audio.sound, source, r, h) for h in headings])
        data[source, r] = spectrogram(waves).astype(TABLE_DTYPE)
    data.flush()
    crc = zlib.crc32(np.ascontiguousarray(data[source]))
    del data
    return crc


def table_shape(audio: BinauralAudio) -> tuple[int, ...]:
    """(S, R, bins, 65, 26, 2)."""
    return (audio.bake.num_sources, audio.bake.num_receivers, audio.n_bins, *OBS_SHAPE)


def bake_table(audio: BinauralAudio, num_workers: int = 2, progress: bool = True) -> SpectrogramTable:
    """Render every observation of ``audio`` into its table file (over ``num_workers`` processes)."""
    path = table_path(audio)
    shape = table_shape(audio)
    recipe = _AudioRecipe.of(audio)
    t0 = time.perf_counter()
    audio.bake.ensure(None, num_workers=num_workers, progress=progress)  # every source, before the workers read them
    with atomic_file(path) as tmp:
        np.lib.format.open_memmap(tmp, mode="w+", dtype=TABLE_DTYPE, shape=shape).flush()
        crc = map_with_progress(_bake_source, range(shape[0]), _init_worker, (recipe, tmp), num_workers,
                                desc=f"spectrograms {path.name.split('-')[0]}", unit="source", progress=progress)
    meta = {"shape": list(shape), "crc32": crc, "key": table_key(audio), "version": TABLE_VERSION,
            "render_version": render.RENDER_VERSION,
            "scene": audio.bake.meta.get("scene"), "sound": audio.sound_key, "heading_bins": audio.n_bins,
            "head": head_signature(audio.head), "seed": audio.seed, "bake": str(audio.bake.path),
            "seconds": round(time.perf_counter() - t0, 1)}
    atomic_write_bytes(path.with_suffix(".json"), json.dumps(meta, indent=1).encode())
    log.info("baked spectrogram table %s: %s in %.1f s, %.2f GB", path, shape, meta["seconds"],
             path.stat().st_size / 1e9)
    return SpectrogramTable(path, np.load(path, mmap_mode="r"), crc)


def spectrogram_table(audio: BinauralAudio, build: bool = False, verify: str = "lazy", num_workers: int = 2,
                      progress: bool = True) -> SpectrogramTable | None:
    """``audio``'s table from the cache; baked first when ``build`` and it is absent or corrupt.

    Without ``build``, an absent table gives None and a corrupt one a warning and None (observations
    are then rendered).
    """
    from mjav.errors import CacheCorruptError

    path = table_path(audio)
    try:
        table = SpectrogramTable.open(path, table_shape(audio), verify=verify)
    except CacheCorruptError as exc:
        warnings.warn(f"{exc}; {'rebuilding it' if build else 'rendering observations instead'}", stacklevel=2)
        table = None
    if table is None and build:
        table = bake_table(audio, num_workers=num_workers, progress=progress)
    return table
