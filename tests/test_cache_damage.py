"""Every kind of cache file survives damage: a seeded sweep of byte flips and truncations (plus zero
length, garbage and deletion) over the navgrid, acoustic bake, scene folder (scene.json, mesh.ply,
face_materials.npy), episode set and spectrogram table (.npy, .json). Each damaged read must end with
the same product as the intact file, and any warning must name the damaged file; nothing may raise."""
from __future__ import annotations

import dataclasses
import os
import stat
import warnings
from pathlib import Path
from typing import Callable

import numpy as np
import pytest

import mjav.scenes.catalog as catalog
from mjav.acoustics.bake import AcousticParams, bake, source_file
from mjav.acoustics.materials import DEFAULT_TABLE, MaterialTable
from mjav.acoustics.rooms import shoebox
from mjav.cache import atomic_write_bytes
from mjav.scenes.episodes import EpisodeSampler
from mjav.scenes.navgrid import NavGrid
from mjav.sensors.audio import BinauralAudio
from mjav.sensors.spectrogram_table import spectrogram_table, table_path
from mjav.suite.episode_source import fixed_episode_set

from conftest import boxes_scene, room_boxes

FAST = AcousticParams(search_rays=2000, tail_rays=800, max_time=0.5)
FLIPS = 14  # seeded random one-byte flips per file ...
CUTS = 6  # ... and truncations: 20 damages per file, plus zero length, garbage and deletion


@pytest.fixture()
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("MJAV_CACHE", str(tmp_path))
    return tmp_path


def _damages(data: bytes, seed: int) -> list[tuple[str, bytes | None]]:
    rng = np.random.default_rng(seed)
    out: list[tuple[str, bytes | None]] = []
    for pos in rng.integers(0, len(data), FLIPS):
        b = bytearray(data)
        b[pos] ^= 1 << int(rng.integers(8))
        out.append((f"flip@{pos}", bytes(b)))
    for n in rng.integers(1, len(data), CUTS):
        out.append((f"cut@{n}", data[:n]))
    return out + [("empty", b""), ("garbage", bytes(rng.integers(0, 256, 300, dtype=np.uint8))), ("deleted", None)]


def _sweep(path: Path, read: Callable[[], object], same: Callable[[object], bool], seed: int,
           named: str | None = None) -> int:
    """Damage ``path`` each way, read through ``read``; return how many reads warned (each warning
    must contain ``named``, by default the file's path)."""
    named = named or str(path)
    good = path.read_bytes()
    warned = 0
    for what, data in _damages(good, seed):
        if data is None:
            path.unlink()
        else:
            path.write_bytes(data)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                result = read()
            except Exception as exc:  # noqa: BLE001 - the test reports which damage escaped
                pytest.fail(f"{path.name} {what}: {exc.__class__.__name__}: {exc}")
        assert same(result), f"{path.name} {what}: the product differs from the intact one"
        for w in caught:
            assert named in str(w.message), f"{path.name} {what}: warning without {named}: {w.message}"
        warned += bool(caught)
        atomic_write_bytes(path, good)
    return warned


def test_navgrid_cache_damage_is_rebuilt(cache, open_room):
    grid = NavGrid.build(open_room)
    (path,) = (cache / "navgrid").glob("*.npz")
    same = lambda g: np.array_equal(g.navigable, grid.navigable) and np.array_equal(g.free, grid.free)  # noqa: E731
    assert _sweep(path, lambda: NavGrid.build(open_room), same, seed=1) >= CUTS


@pytest.fixture()
def tiny_bake(cache):
    table = MaterialTable.uniform(DEFAULT_TABLE.names, 0.3, 0.3)
    args = (shoebox((4.0, 3.0, 2.5)), np.array([[1.0, 1.0, 1.2]]), np.array([[3.0, 2.0, 1.5], [2.0, 1.5, 1.5]]), FAST)
    return lambda: bake(*args, progress=False, materials=table, num_workers=1)


def test_acoustic_bake_cache_damage_is_rebuilt(tiny_bake):
    from mjav.acoustics import bake as bake_module

    first = tiny_bake()
    expect = first.source_arrays(0)
    same = lambda b: all(np.array_equal(b.source_arrays(0)[k], expect[k]) for k in expect)  # noqa: E731

    def from_disk():  # a bake this process holds is shared without reading the file again: forget it
        bake_module._LOADED.clear()
        return tiny_bake()

    assert _sweep(source_file(first.path, 0), from_disk, same, seed=2) >= CUTS


@pytest.mark.parametrize("file", ["scene.json", "mesh.ply", "face_materials.npy"])
def test_scene_folder_damage_is_rebuilt(cache, monkeypatch, file):
    small = boxes_scene(room_boxes(3.0, 2.0), name="room_0")
    small.meta["generator_version"] = catalog.GENERATOR_VERSION
    monkeypatch.setattr(catalog, "generate_apartment", lambda *a, **k: dataclasses.replace(small))
    first = catalog.load_scene("room_0")
    path = catalog.scene_dir("room_0") / file
    same = lambda s: s.digest == first.digest and s.name == first.name  # noqa: E731
    # a flip that still parses is caught by the folder's digest, which names the folder
    assert _sweep(path, lambda: catalog.load_scene("room_0"), same, seed=3, named=str(path.parent)) >= CUTS


def test_episode_cache_damage_is_rebuilt(cache, open_room):
    grid = NavGrid.build(open_room, use_cache=False)
    sampler = EpisodeSampler("open_room", grid, grid.sample_points(1.0))
    bundle = type("Bundle", (), {"scene": open_room, "sampler": sampler})()
    read = lambda: fixed_episode_set(["open_room"], lambda _: bundle, 6, seed=5)  # noqa: E731
    first = read()
    (path,) = (cache / "episodes").glob("*.json")
    # a flipped digit parses as another episode: only the checksum tells
    assert _sweep(path, read, lambda eps: eps == first, seed=4) >= FLIPS // 2


@pytest.mark.parametrize("suffix", [".npy", ".json"])
def test_spectrogram_table_damage_is_rebuilt_or_skipped(tiny_bake, suffix):
    audio = BinauralAudio(tiny_bake(), "telephone", heading_bin_deg=90.0)
    first = spectrogram_table(audio, build=True, verify="full", num_workers=1, progress=False)
    good = np.array(first.data)
    del first
    path = table_path(audio).with_suffix(suffix)

    def read():
        return spectrogram_table(audio, build=True, verify="full", num_workers=1, progress=False)

    assert _sweep(path, read, lambda t: np.array_equal(np.asarray(t.data), good), seed=6) >= CUTS
    # an optional table (not built) that is damaged is skipped with a warning, never raised
    path.write_bytes(b"")
    with pytest.warns(UserWarning, match="rendering observations instead"):
        assert spectrogram_table(audio) is None


def test_cache_files_and_scene_folders_follow_the_umask(cache, monkeypatch, open_room):
    old = os.umask(0o002)  # a group-shared cache
    try:
        small = boxes_scene(room_boxes(3.0, 2.0), name="room_1")
        small.meta["generator_version"] = catalog.GENERATOR_VERSION
        monkeypatch.setattr(catalog, "generate_apartment", lambda *a, **k: dataclasses.replace(small))
        catalog.load_scene("room_1")
        NavGrid.build(open_room)
    finally:
        os.umask(old)
    folder = catalog.scene_dir("room_1")
    assert stat.S_IMODE(folder.stat().st_mode) == 0o775
    for f in [*folder.iterdir(), *(cache / "navgrid").iterdir()]:
        assert stat.S_IMODE(f.stat().st_mode) == 0o664, f


def test_mjav_cache_pointing_at_a_file_is_named(tmp_path, monkeypatch, open_room):
    blocker = tmp_path / "not_a_folder"
    blocker.write_text("x")
    monkeypatch.setenv("MJAV_CACHE", str(blocker))
    with pytest.raises(NotADirectoryError, match=f"MJAV_CACHE={blocker}.* is a file, not a folder"):
        NavGrid.build(open_room)
