"""Bake a scene's acoustics for S sources x R receivers into content-addressed cache files, one per source.

Each source is one task (direct + image sources + stochastic tail for all receivers at once, in
vectorised ray batches); tasks run in a process pool, or one at a time where a source is first used.
A bake's folder is keyed by everything the result depends on (scene content, material table,
positions, engine version, parameters); each source's file is written atomically and rebuilt with a
warning if it fails its checksum. Every source has its own seeded generator, so the result does not
depend on the number of workers, nor on which sources were baked first or where.

The points a scene is baked at (its goal candidates and navgrid lattice) and a scene's bake are
``mjav.acoustics.points``; command line: ``mjav-bake --scene NAME [--spacing 0.5]`` (``mjav.cli.bake_main``:
it also bakes the suite's spectrogram tables, so it lives above ``mjav.suite``).
"""
from __future__ import annotations

import dataclasses
import json
import logging
import time
import weakref
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable

import numpy as np

from mjav.acoustics.early import early_arrivals
from mjav.acoustics.geometry import RayEngine
from mjav.acoustics.materials import BANDS, DEFAULT_TABLE, MaterialTable, air_energy_coefficient
from mjav.acoustics.response import AcousticBake
from mjav.acoustics.tracer import fit_late, neighbour_pool, trace_tail
from mjav.cache import content_hash, load_npz, read_cache, save_npz
from mjav.errors import MjavError
from mjav.parallel import map_with_progress
from mjav.paths import keyed_cache_file
from mjav.scenes.scene import Scene

log = logging.getLogger(__name__)

#: Bumped whenever the engine's output changes for the same inputs (part of every cache key).
#: 2: robust band decay fits (tracer.robust_decay), tail onset never before the direct sound's delay.
#: 3: the all-receiver reference decay is itself checked per band (tracer.reference_decay).
#: 4: the decay is fitted only on the time bins that enough rays carry, per band (tracer.supported_bins).
ENGINE_VERSION = 4


class BakeInputError(MjavError, ValueError):
    """Source or receiver positions that cannot be baked."""


@dataclass(frozen=True)
class AcousticParams:
    """Everything a bake depends on besides the scene, materials and positions."""

    sample_rate: int = 16000
    speed_of_sound: float = 343.0  # m/s (20 degC)
    source_height: float = 1.0  # m above the floor: a phone or speaker on a table (used by the CLI glue)
    ear_height: float = 1.5  # m above the floor: the robot's head, at its depth camera
    max_order: int = 2  # image-source reflection order of the exact early part
    search_rays: int = 6000  # specular rays proposing image sources
    tail_rays: int = 3000  # stochastic rays of the late tail
    receiver_radius: float = 0.4  # m, receiver sphere of the tail's track-length estimator
    pool_radius: float = 1.0  # m, mutually visible receivers this close share their decay-time fit
    sample_step: float = 0.3  # m, step of the points that find which receiver spheres a ray crosses
    hist_dt: float = 0.005  # s, tail histogram bin
    max_time: float = 1.0  # s, longest traced path (the 1 s observation needs no more)
    energy_floor_db: float = -60.0  # rays below this (per ray, relative to emission) stop
    sectors: int = 12  # world azimuth sectors of the late direction histogram
    max_arrivals: int = 64  # strongest early arrivals kept per pair (the direct one always)
    temperature_c: float = 20.0
    humidity: float = 50.0  # % relative humidity, for ISO 9613-1 air absorption
    close_mesh: bool = True  # add a lid and base plate so gaps in the mesh do not leak rays
    seed: int = 0


class SourceBaker:
    """Bakes one source at a time: the scene's ray engine and receiver pool, built once (in a worker, or
    in the process that meets an unbaked source first)."""

    def __init__(self, scene_arrays: dict, table: MaterialTable, receivers: np.ndarray, params: AcousticParams,
                 sources: np.ndarray) -> None:
        self.engine = RayEngine(Scene(**scene_arrays), table, close=params.close_mesh)
        self.receivers, self.params, self.sources = receivers, params, sources
        self.pool = neighbour_pool(self.engine, receivers, params.pool_radius)

    def __call__(self, i: int) -> dict[str, np.ndarray]:
        """Early arrivals and late-tail parameters of source ``i`` at every receiver, as stored."""
        engine, rec, p, src = self.engine, self.receivers, self.params, self.sources[i]
        rng = np.random.default_rng([p.seed, i])  # the source's own stream: any order, any worker count
        air = air_energy_coefficient(BANDS, temperature_c=p.temperature_c, humidity=p.humidity)
        ea = early_arrivals(engine, src, rec, p.max_order, p.search_rays, rng)
        energy = ea["gain"] / (4 * np.pi * ea["length"][:, None] ** 2) * np.exp(-np.outer(ea["length"], air))
        audible = np.flatnonzero(energy.max(1) > 0)  # a fully absorbing reflector leaves nothing to render
        ea, energy = {k: v[audible] for k, v in ea.items()}, energy[audible]
        keep = _strongest(ea["receiver"], energy.mean(1), ea["order"] == 0, p.max_arrivals)
        order = np.lexsort((ea["length"][keep], ea["receiver"][keep]))
        keep = keep[order]
        hist = trace_tail(engine, src, rec, n_rays=p.tail_rays, max_order=p.max_order, radius=p.receiver_radius,
                          dt=p.hist_dt, max_time=p.max_time, c=p.speed_of_sound, air=air, n_sectors=p.sectors,
                          step=p.sample_step, energy_floor_db=p.energy_floor_db, rng=rng)
        late = fit_late(hist, pool=self.pool, min_onset=np.linalg.norm(rec - src, axis=1) / p.speed_of_sound)
        direct = np.zeros(len(rec), bool)
        direct[ea["receiver"][ea["order"] == 0]] = True
        count = np.bincount(ea["receiver"][keep], minlength=len(rec))
        return {
            "offsets": np.concatenate([[0], np.cumsum(count)]).astype(np.int64),
            "delay": (ea["length"][keep] / p.speed_of_sound).astype(np.float32),
            "energy": energy[keep].astype(np.float32), "direction": ea["direction"][keep].astype(np.float16),
            "order": ea["order"][keep].astype(np.int8),
            "late_energy": late["late_energy"].astype(np.float32), "late_tau": late["late_tau"].astype(np.float32),
            "late_onset": late["late_onset"].astype(np.float32),
            "late_sectors": late["late_sectors"].astype(np.float16),
            "direct_visible": direct, "escaped": np.array(hist.escaped, np.float32),
        }


_WORKER: dict = {}


def _init_worker(scene_arrays: dict, table: MaterialTable, receivers: np.ndarray, params: AcousticParams,
                 sources: np.ndarray, folder: str | None) -> None:
    _WORKER.update(baker=SourceBaker(scene_arrays, table, receivers, params, sources), folder=folder)


def _bake_source(i: int) -> dict[str, np.ndarray] | float:
    """Bake source ``i`` (worker side): saved into the bake's folder (its escaped fraction returned), or
    returned whole for a bake without a cache."""
    arrays = _WORKER["baker"](i)
    if _WORKER["folder"] is None:
        return arrays
    save_source(Path(_WORKER["folder"]), i, arrays)
    return float(arrays["escaped"].max())


def _strongest(receiver: np.ndarray, level: np.ndarray, always: np.ndarray, k: int) -> np.ndarray:
    """Indices of at most ``k`` arrivals per receiver, strongest first, ``always`` ones included."""
    order = np.lexsort((-np.where(always, np.inf, level), receiver))
    rank = np.arange(len(order)) - np.searchsorted(receiver[order], receiver[order])
    return np.sort(order[rank < k])


def _check_points(name: str, pts) -> np.ndarray:
    a = np.asarray(pts, np.float64)
    if a.ndim != 2 or a.shape[1] != 3 or len(a) == 0:
        raise BakeInputError(f"bake: {name} must be a non-empty (N, 3) array of world positions, got shape {a.shape}")
    if not np.isfinite(a).all():
        raise BakeInputError(f"bake: {name}[{int(np.flatnonzero(~np.isfinite(a).all(1))[0])}] is not finite")
    return a


def bake_key(scene: Scene, sources: np.ndarray, receivers: np.ndarray, params: AcousticParams,
             table: MaterialTable) -> str:
    """The content hash naming a bake's cache folder (its sources' files are named by index inside)."""
    return content_hash(scene.digest, table.key(), sources, receivers, ENGINE_VERSION, dataclasses.asdict(params))


def bake(scene: Scene, sources, receivers, params: AcousticParams | None = None, progress: bool = True, *,
         materials: MaterialTable | None = None, num_workers: int = 2, use_cache: bool = True,
         ahead: Iterable[int] | None = None) -> AcousticBake:
    """Acoustic responses of every source (S, 3) at every receiver (R, 3), world positions in metres.

    The cache holds one file per source (``<cache>/acoustics/<scene>-<key>/source-NNNN.npz``). The
    sources ``ahead`` names (all by default) are baked now when missing, over ``num_workers`` processes
    (1: in this process); any other is read, or baked in this process, the first time it is used: an
    episode in a new scene waits for its own source (seconds), not for the scene's 48. Without the
    cache (``use_cache=False``) every source is baked now and held in memory.
    """
    params = params or AcousticParams()
    table = materials or DEFAULT_TABLE
    src, rec = _check_points("sources", sources), _check_points("receivers", receivers)
    table.rows_for(scene.materials, where=f"scene {scene.name!r}")  # unknown materials fail before any work
    key = bake_key(scene, src, rec, params, table)
    folder = keyed_cache_file("acoustics", scene.name, key, "") if use_cache else None
    loaded = _LOADED.get(str(folder)) if folder is not None else None
    if loaded is None:  # the envs of a worker read a scene's bake once and share it (it is read-only)
        loaded = SourceStore(scene, table, src, rec, params, key, folder).open()
        if folder is not None:
            _LOADED[str(folder)] = loaded
        else:
            ahead = None
    loaded.ensure(range(len(src)) if ahead is None else ahead, num_workers=num_workers, progress=progress)
    return loaded


#: the bakes this process holds, by cache folder (content-addressed), while something uses them
_LOADED: weakref.WeakValueDictionary = weakref.WeakValueDictionary()


def source_file(folder: Path, i: int) -> Path:
    """The cache file of source ``i`` in a bake's folder."""
    return folder / f"source-{i:04d}.npz"


def save_source(folder: Path, i: int, arrays: dict[str, np.ndarray]) -> None:
    """Write source ``i``'s arrays into a bake's folder (atomically, with a checksum)."""
    folder.mkdir(parents=True, exist_ok=True)
    save_npz(source_file(folder, i), arrays)


class SourceStore:
    """A bake's sources: read from the cache folder, or baked (here, or over a pool) and saved there.

    Picklable without its ray engine, so a spectrogram table's workers rebuild the bake from it.
    Two processes that bake the same missing source at once both bake it; the files are identical and
    the last rename wins (mjav.cache).
    """

    def __init__(self, scene: Scene, table: MaterialTable, sources: np.ndarray, receivers: np.ndarray,
                 params: AcousticParams, key: str, folder: Path | None) -> None:
        fields = ("name", "vertices", "faces", "face_materials", "materials", "face_colors", "floor_height")
        self.scene_arrays = {f: getattr(scene, f) for f in fields}
        self.table, self.sources, self.receivers, self.params, self.folder = table, sources, receivers, params, folder
        self.meta = {"bands": list(BANDS), "params": dataclasses.asdict(params), "scene": scene.name,
                     "scene_digest": scene.digest, "engine_version": ENGINE_VERSION, "key": key,
                     "materials": table.key()}
        self._held: dict[int, dict[str, np.ndarray]] = {}  # a bake without a cache, and what bake() just read
        self._baker: SourceBaker | None = None
        self._warned = False

    def __getstate__(self) -> dict:
        return {**self.__dict__, "_baker": None, "_held": {}}

    def open(self) -> AcousticBake:
        """A bake reading its sources from this store (nothing is read before a source is used)."""
        return AcousticBake(self.sources, self.receivers, self.meta, self, self.folder)

    def _read(self, i: int) -> dict[str, np.ndarray] | None:
        """Source ``i``'s file, verified; None when absent or damaged (then after a one-line warning)."""
        return None if self.folder is None else read_cache(source_file(self.folder, i), load_npz)

    def load(self, i: int) -> dict[str, np.ndarray]:
        """Source ``i``'s arrays: held, read from its file, or baked here (and saved) when absent or damaged."""
        arrays = self._held.pop(i, None)
        if arrays is None:
            arrays = self._read(i)
        if arrays is None:
            t0 = time.perf_counter()
            if self._baker is None:
                self._baker = SourceBaker(self.scene_arrays, self.table, self.receivers, self.params, self.sources)
            arrays = self._baker(i)
            if self.folder is not None:
                save_source(self.folder, i, arrays)
            log.info("baked source %d of %s on first use: %d receivers in %.1f s", i, self.meta["scene"],
                     len(self.receivers), time.perf_counter() - t0)
            self._check_escaped(float(arrays["escaped"].max()))
        return arrays

    def ensure(self, indices: Iterable[int], num_workers: int = 2, progress: bool = True) -> None:
        """Bake the sources of ``indices`` that have no readable file, over ``num_workers`` processes."""
        wanted = sorted({int(i) for i in indices})
        for i in wanted:
            if not 0 <= i < len(self.sources):
                raise IndexError(f"source {i} outside the bake's {len(self.sources)} sources")
        for i in wanted:  # a file is read (and verified) once: what bake() reads, the first load() takes
            if i not in self._held:
                arrays = self._read(i)
                if arrays is not None:
                    self._held[i] = arrays
        missing = [i for i in wanted if i not in self._held]
        if not missing:
            return
        t0 = time.perf_counter()
        folder = None if self.folder is None else str(self.folder)
        results = map_with_progress(_bake_source, missing, _init_worker,
                                    (self.scene_arrays, self.table, self.receivers, self.params, self.sources, folder),
                                    num_workers, desc=f"acoustics {self.meta['scene']}", unit="source",
                                    progress=progress)
        _WORKER.clear()  # a map run in this process (one worker or one source) leaves its ray engine there
        if folder is None:
            self._held.update(zip(missing, results))
            results = [float(r["escaped"].max()) for r in results]
        self._check_escaped(max(results))
        log.info("baked %s: %d of %d sources x %d receivers in %.1f s", self.meta["scene"], len(missing),
                 len(self.sources), len(self.receivers), time.perf_counter() - t0)

    def _check_escaped(self, escaped: float) -> None:
        if escaped > 0.05 and not self._warned:
            self._warned = True
            log.warning("scene %s: up to %.0f%% of the ray energy escaped through gaps in the mesh",
                        self.meta["scene"], 100 * escaped)
