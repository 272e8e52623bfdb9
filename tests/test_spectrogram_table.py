"""Spectrogram tables: baked observations equal rendered ones, are read without rendering, and a
corrupt or incomplete table is detected (rebuilt, or replaced by rendering) instead of being used."""
from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from mjav import suite
from mjav.acoustics.bake import AcousticParams, bake
from mjav.acoustics.materials import DEFAULT_TABLE, MaterialTable
from mjav.acoustics.rooms import shoebox
from mjav.errors import CacheCorruptError
from mjav.sensors.audio import BinauralAudio
from mjav.sensors.spectrogram_table import SpectrogramTable, spectrogram_table, table_path, table_shape

FAST = AcousticParams(search_rays=3000, tail_rays=1500, max_time=0.8)
BIN_DEG = 30.0  # 12 bins keep the tables tiny


@pytest.fixture()
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("MJAV_CACHE", str(tmp_path))
    return tmp_path


@pytest.fixture()
def room_bake(cache):
    """Two sources x three receivers in a reverberant shoebox, cached (a table needs the bake's file)."""
    table = MaterialTable.uniform(DEFAULT_TABLE.names, 0.25, 0.3)
    return bake(shoebox((6.0, 4.0, 2.7)), np.array([[1.2, 3.0, 1.2], [5.0, 1.0, 1.2]]),
                np.array([[3.5, 1.6, 1.5], [4.5, 2.5, 1.5], [2.0, 1.0, 1.5]]), FAST, progress=False,
                materials=table, num_workers=1)


def _audio(b, **kw) -> BinauralAudio:
    return BinauralAudio(b, kw.pop("sound", "telephone"), heading_bin_deg=BIN_DEG, **kw)


def _rendered(b, s: int, r: int, k: int) -> np.ndarray:
    """The observation of (s, r, bin k) rendered without any table."""
    return _audio(b).spectrogram(s, b.receivers[r, :2], np.deg2rad(BIN_DEG) * k)


@pytest.mark.parametrize("workers", [1, 2])
def test_table_holds_the_rendered_observations(room_bake, workers):
    audio = _audio(room_bake)
    table = spectrogram_table(audio, build=True, num_workers=workers, progress=False)
    assert table.data.shape == (2, 3, 12, 65, 26, 2) == table_shape(audio)
    for s, r, k in [(0, 0, 0), (1, 2, 7), (0, 1, 11), (1, 0, 3)]:
        expected = _rendered(room_bake, s, r, k)
        got = table.get(s, r, k)
        assert got.dtype == np.float32 and got.shape == (65, 26, 2)
        np.testing.assert_allclose(got, expected, rtol=2e-3, atol=2e-3)  # float16 storage
    assert not np.array_equal(table.get(0, 0, 0), table.get(0, 0, 1))  # heading bins differ


def test_audio_reads_the_table_without_rendering(room_bake, monkeypatch):
    audio = _audio(room_bake)
    table = spectrogram_table(audio, build=True, num_workers=1, progress=False)
    audio.table = table
    monkeypatch.setattr(audio.pairs, "signal", lambda *a: pytest.fail("rendered despite the table"))
    xy = room_bake.receivers[2, :2] + 0.1
    heading = np.deg2rad(BIN_DEG) * 5 + 0.05  # within bin 5
    assert np.array_equal(audio.spectrogram(1, xy, heading), table.get(1, 2, 5))
    audio.set_sound("alarm")  # another sound: this table does not hold it
    assert audio.table is None


def test_table_key_follows_what_the_observation_depends_on(room_bake):
    base = table_path(_audio(room_bake))
    assert table_path(_audio(room_bake)) == base
    for other in (_audio(room_bake, sound="alarm"), _audio(room_bake, head="none"), _audio(room_bake, seed=1),
                  BinauralAudio(room_bake, "telephone", heading_bin_deg=10.0)):
        assert table_path(other) != base


def test_table_key_follows_the_renderer_version(room_bake, monkeypatch):
    """A change to the rendered RIR (RENDER_VERSION) must not reuse tables baked with the old one."""
    from mjav.acoustics import render

    base = table_path(_audio(room_bake))
    monkeypatch.setattr(render, "RENDER_VERSION", render.RENDER_VERSION + 1)
    assert table_path(_audio(room_bake)) != base


def test_a_missing_or_incomplete_table_is_not_used(room_bake):
    audio = _audio(room_bake)
    assert spectrogram_table(audio) is None  # not baked, not asked to bake
    table = spectrogram_table(audio, build=True, num_workers=1, progress=False)
    table.path.with_suffix(".json").unlink()  # the JSON is written last: without it the table is unfinished
    assert spectrogram_table(audio) is None


def _corrupt(path, source: int) -> None:
    data = np.load(path, mmap_mode="r+")
    data[source, 1, 2, 10, 5, 0] += np.float16(1.0)
    data.flush()
    del data


def test_a_corrupt_table_is_detected_and_rebuilt(room_bake):
    audio = _audio(room_bake)
    table = spectrogram_table(audio, build=True, num_workers=1, progress=False)
    good = table.get(1, 1, 2).copy()
    del table
    path = table_path(audio)
    _corrupt(path, 1)
    with pytest.raises(CacheCorruptError, match=r"sources \[1\] fail their checksums"):
        SpectrogramTable.open(path, table_shape(audio), verify="full")
    with pytest.warns(UserWarning, match="rendering observations instead"):
        assert spectrogram_table(audio, verify="full") is None
    with pytest.warns(UserWarning, match="rebuilding it"):
        rebuilt = spectrogram_table(audio, build=True, verify="full", num_workers=1, progress=False)
    assert np.array_equal(rebuilt.get(1, 1, 2), good)
    SpectrogramTable.open(path, table_shape(audio), verify="full")  # verifies again


def test_a_corrupt_source_read_lazily_falls_back_to_rendering(room_bake):
    audio = _audio(room_bake)
    spectrogram_table(audio, build=True, num_workers=1, progress=False)
    _corrupt(table_path(audio), 1)
    audio.table = spectrogram_table(audio)  # lazy: each source is checked on first use
    xy = room_bake.receivers[1, :2]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        audio.spectrogram(0, xy, 0.0)  # source 0 is intact: no warning
    with pytest.warns(UserWarning, match="source 1 fails its checksum"):
        obs = audio.spectrogram(1, xy, np.deg2rad(BIN_DEG) * 2)
    np.testing.assert_array_equal(obs, _rendered(room_bake, 1, 1, 2))  # rendered, not the corrupt entry


def test_a_truncated_table_names_its_file(room_bake):
    audio = _audio(room_bake)
    spectrogram_table(audio, build=True, num_workers=1, progress=False)
    path = table_path(audio)
    path.write_bytes(path.read_bytes()[:5000])
    with pytest.raises(CacheCorruptError, match=str(path.name)):
        SpectrogramTable.open(path, table_shape(audio))
    meta = json.loads(path.with_suffix(".json").read_text())
    assert meta["shape"] == [2, 3, 12, 65, 26, 2]


def test_task_bakes_and_uses_its_table(two_rooms, cache):
    kw = {"scene": two_rooms, "seed": 3, "receiver_spacing": 1.0, "num_goals": 6, "heading_bin_deg": BIN_DEG}

    def episode(mode: str) -> list[np.ndarray]:
        env = suite.load("apartment", "audiopointgoal_blind", {**kw, "spectrogram_table": mode})
        out = [env.reset().observation["spectrogram"]]
        for a in (2, 1, 3, 1):
            out.append(env.step(a).observation["spectrogram"])
        return out

    baked = episode("bake")
    assert len(list((cache / "spectrograms").glob("*.npy"))) == 1
    for a, b in zip(baked, episode("off")):
        np.testing.assert_allclose(a, b, rtol=2e-3, atol=2e-3)
    with pytest.raises(ValueError, match="option spectrogram_table='yes' is not allowed; it must be one of"):
        suite.load("apartment", "audiopointgoal_blind", {**kw, "spectrogram_table": "yes"})  # refused at build
