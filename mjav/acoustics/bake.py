"""Bake a scene's acoustics for S sources x R receivers into a content-addressed cache file.

Each source is one task (direct + image sources + stochastic tail for all receivers at once, in
vectorised ray batches); tasks run in a process pool. The file is keyed by everything the result
depends on (scene content, material table, positions, engine version, parameters), written
atomically, and rebuilt with a warning if it fails its checksum. Every source has its own seeded
generator, so the result does not depend on the number of workers.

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

import numpy as np

from mjav.acoustics.early import early_arrivals
from mjav.acoustics.geometry import RayEngine
from mjav.acoustics.materials import BANDS, DEFAULT_TABLE, MaterialTable, air_energy_coefficient
from mjav.acoustics.response import AcousticBake
from mjav.acoustics.tracer import fit_late, neighbour_pool, trace_tail
from mjav.cache import cached_arrays, content_hash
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


_WORKER: dict = {}


def _init_worker(scene_arrays: dict, table: MaterialTable, receivers: np.ndarray, params: AcousticParams,
                 sources: np.ndarray) -> None:
    scene = Scene(**scene_arrays)
    engine = RayEngine(scene, table, close=params.close_mesh)
    _WORKER.update(engine=engine, receivers=receivers, params=params, sources=sources,
                   pool=neighbour_pool(engine, receivers, params.pool_radius))


def _bake_source(i: int) -> dict[str, np.ndarray]:
    """Early arrivals and late-tail parameters of source ``i`` at every receiver (worker side)."""
    engine, rec, p = _WORKER["engine"], _WORKER["receivers"], _WORKER["params"]
    src = _WORKER["sources"][i]
    rng = np.random.default_rng([p.seed, i])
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
    late = fit_late(hist, pool=_WORKER["pool"], min_onset=np.linalg.norm(rec - src, axis=1) / p.speed_of_sound)
    direct = np.zeros(len(rec), bool)
    direct[ea["receiver"][ea["order"] == 0]] = True
    return {
        "count": np.bincount(ea["receiver"][keep], minlength=len(rec)),
        "delay": ea["length"][keep] / p.speed_of_sound, "energy": energy[keep],
        "direction": ea["direction"][keep], "order": ea["order"][keep],
        **late, "direct_visible": direct, "escaped": np.array(hist.escaped),
    }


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
    """The content hash naming a bake's cache file."""
    return content_hash(scene.digest, table.key(), sources, receivers, ENGINE_VERSION, dataclasses.asdict(params))


def bake(scene: Scene, sources, receivers, params: AcousticParams | None = None, progress: bool = True, *,
         materials: MaterialTable | None = None, num_workers: int = 2, use_cache: bool = True) -> AcousticBake:
    """Acoustic responses of every source (S, 3) at every receiver (R, 3), world positions in metres.

    Read from the cache when an identical bake exists; otherwise computed over ``num_workers``
    processes (1: in this process) and saved.
    """
    params = params or AcousticParams()
    table = materials or DEFAULT_TABLE
    src, rec = _check_points("sources", sources), _check_points("receivers", receivers)
    table.rows_for(scene.materials, where=f"scene {scene.name!r}")  # unknown materials fail before any work
    key = bake_key(scene, src, rec, params, table)
    path = keyed_cache_file("acoustics", scene.name, key, ".npz")

    def build() -> dict[str, np.ndarray]:
        t0 = time.perf_counter()
        results = _run(scene, table, src, rec, params, progress, num_workers)
        arrays = _assemble(results, src, rec, params, table, scene, key)
        log.info("baked %s: %d sources x %d receivers in %.1f s", scene.name, len(src), len(rec),
                 time.perf_counter() - t0)
        return arrays

    if not use_cache:
        return AcousticBake(build(), None)
    loaded = _LOADED.get(str(path))
    if loaded is None:  # the envs of a worker read a scene's bake once and share it (it is read-only)
        loaded = _LOADED[str(path)] = AcousticBake(cached_arrays(path, build), path)
    return loaded


#: the bakes this process holds, by cache file (content-addressed), while something uses them
_LOADED: weakref.WeakValueDictionary = weakref.WeakValueDictionary()


def _run(scene, table, src, rec, params, progress, num_workers) -> list[dict]:
    fields = ("name", "vertices", "faces", "face_materials", "materials", "face_colors", "floor_height")
    scene_arrays = {f: getattr(scene, f) for f in fields}
    return map_with_progress(_bake_source, range(len(src)), _init_worker, (scene_arrays, table, rec, params, src),
                             num_workers, desc=f"acoustics {scene.name}", unit="source", progress=progress)


def _assemble(results: list[dict], src, rec, params: AcousticParams, table: MaterialTable, scene: Scene,
              key: str) -> dict[str, np.ndarray]:
    counts = np.concatenate([r["count"] for r in results])
    offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    cat = lambda k: np.concatenate([r[k] for r in results])  # noqa: E731
    stack = lambda k: np.stack([r[k] for r in results])  # noqa: E731
    meta = {"bands": list(BANDS), "params": dataclasses.asdict(params), "scene": scene.name,
            "scene_digest": scene.digest, "engine_version": ENGINE_VERSION, "key": key, "materials": table.key()}
    escaped = stack("escaped")
    if escaped.max() > 0.05:
        log.warning("scene %s: up to %.0f%% of the ray energy escaped through gaps in the mesh", scene.name,
                    100 * escaped.max())
    return {
        "sources": src, "receivers": rec, "arr_offsets": offsets,
        "arr_delay": cat("delay").astype(np.float32), "arr_energy": cat("energy").astype(np.float32),
        "arr_direction": cat("direction").astype(np.float16), "arr_order": cat("order").astype(np.int8),
        "late_energy": stack("late_energy").astype(np.float32), "late_tau": stack("late_tau").astype(np.float32),
        "late_onset": stack("late_onset").astype(np.float32), "late_sectors": stack("late_sectors").astype(np.float16),
        "direct_visible": stack("direct_visible"), "escaped": escaped.astype(np.float32),
        "meta": np.array(json.dumps(meta)),
    }

