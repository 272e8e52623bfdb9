"""Mesh acoustics: exact direct and image-source paths, reverberation against theory and
pyroomacoustics, occlusion, caching and determinism."""
from __future__ import annotations

import gc
import itertools

import numpy as np
import pytest

from mjav.acoustics.bake import AcousticParams, BakeInputError, bake, source_file
from mjav.acoustics.early import early_arrivals
from mjav.acoustics.geometry import RayEngine
from mjav.acoustics.materials import (BANDS, DEFAULT_TABLE, MaterialTable, air_attenuation_db_per_m,
                                     air_energy_coefficient)
from mjav.acoustics.rooms import shoebox, two_rooms
from mjav.errors import SceneFormatError
from mjav.scenes.materials import MATERIALS

FS = 16000
C = 343.0
FAST = AcousticParams(search_rays=3000, tail_rays=1500, max_time=0.8)
SRC = np.array([1.5, 1.2, 1.2])  # not mid-height: floor and ceiling images differ
REC = np.array([[4.2, 2.9, 1.6], [3.0, 2.3, 1.5]])


def uniform(alpha: float, scattering: float = 0.1) -> MaterialTable:
    return MaterialTable.uniform(DEFAULT_TABLE.names, alpha, scattering)


def eyring(dims, alpha: float) -> np.ndarray:
    """Eyring RT60 per band, with the air term 4 m V."""
    lx, ly, lz = dims
    v, s = lx * ly * lz, 2 * (lx * ly + lx * lz + ly * lz)
    return 24 * np.log(10) * v / (C * (-s * np.log(1 - alpha) + 4 * air_energy_coefficient() * v))


def image_lengths(dims, src, rec, max_order: int) -> np.ndarray:
    """Path lengths of all shoebox image sources up to ``max_order`` (analytic)."""
    out = []
    for n in itertools.product(range(-2, 3), repeat=3):
        for p in itertools.product((0, 1), repeat=3):
            # 2nL + x has 2|n| reflections, 2nL - x has |2n - 1|
            order = sum(2 * abs(ni) if pi == 0 else abs(2 * ni - 1) for ni, pi in zip(n, p))
            if order > max_order:
                continue
            img = np.array([2 * ni * L + (1 - 2 * pi) * s for ni, pi, L, s in zip(n, p, dims, src)])
            out.append(np.linalg.norm(img - rec))
    return np.sort(out)


def test_ray_engine_is_embree():
    engine = RayEngine(shoebox((4, 3, 2.5)), DEFAULT_TABLE)
    assert engine.ray_engine_name == "trimesh.ray.ray_pyembree.RayMeshIntersector"
    assert type(engine.mesh.ray).__module__ == "trimesh.ray.ray_pyembree"


def test_shoebox_image_sources_are_exact_and_complete():
    dims = (6.0, 4.0, 3.0)
    engine = RayEngine(shoebox(dims), uniform(0.2))
    ea = early_arrivals(engine, SRC, REC, max_order=3, n_rays=6000, rng=np.random.default_rng(0))
    for r in range(len(REC)):
        got = np.sort(ea["length"][ea["receiver"] == r])
        want = image_lengths(dims, SRC, REC[r], 3)
        assert [int(np.sum((ea["receiver"] == r) & (ea["order"] == k))) for k in range(4)] == [1, 6, 18, 38]
        np.testing.assert_allclose(got, want, atol=1e-6)


def test_direct_delay_matches_pyroomacoustics_within_one_sample():
    pra = pytest.importorskip("pyroomacoustics")
    dims = [6.0, 4.0, 3.0]
    room = pra.ShoeBox(dims, fs=FS, materials=pra.Material(0.2), max_order=0, air_absorption=False)
    room.add_source(SRC)
    room.add_microphone(REC[0])
    room.compute_rir()
    pra_delay = np.argmax(np.abs(room.rir[0][0])) - pra.constants.get("frac_delay_length") // 2
    b = bake(shoebox(dims), SRC[None], REC, FAST, progress=False, materials=uniform(0.2), num_workers=1,
             use_cache=False)
    ours = b.arrivals(0, 0).delay[0] * FS
    assert abs(ours - pra_delay) <= 1.0
    assert abs(ours - np.linalg.norm(SRC - REC[0]) / C * FS) < 1e-3
    # the rendered RIR (omni ears) peaks there too
    from mjav.sensors.audio import BinauralAudio

    h = BinauralAudio(b, head="none").rir(0, 0, 0.0)
    assert abs(np.argmax(np.abs(h[0])) - ours) <= 1.0


def test_rt60_matches_eyring_and_pyroomacoustics():
    pra = pytest.importorskip("pyroomacoustics")
    dims, alpha = (6.0, 4.0, 3.0), 0.2
    b = bake(shoebox(dims), SRC[None], REC, FAST, progress=False, materials=uniform(alpha), num_workers=1,
             use_cache=False)
    ours = np.mean([b.rt60(0, r) for r in range(len(REC))], axis=0)
    ref = eyring(dims, alpha)
    mid = slice(1, 5)  # 250 Hz - 2 kHz
    np.testing.assert_array_less(np.abs(ours[mid] / ref[mid] - 1), 0.15)
    room = pra.ShoeBox(list(dims), fs=FS, materials=pra.Material(alpha), max_order=24, air_absorption=False)
    room.add_source(SRC)
    room.add_microphone(REC[0])
    room.compute_rir()
    pra_rt = pra.experimental.measure_rt60(room.rir[0][0], fs=FS, decay_db=30)
    assert abs(ours[3] / pra_rt - 1) < 0.15, (ours[3], pra_rt, ref[3])


def test_rt60_grows_with_volume_and_falls_with_absorption():
    def rt(dims, alpha):
        src = np.array([1.0, 1.0, 1.2])
        rec = np.array([[dims[0] - 1.0, dims[1] - 1.2, 1.5]])
        b = bake(shoebox(dims), src[None], rec, FAST, progress=False, materials=uniform(alpha), num_workers=1,
                 use_cache=False)
        return b.rt60(0, 0)[2]

    small, big = rt((4.0, 3.0, 2.5), 0.2), rt((9.0, 7.0, 3.5), 0.2)
    live, dead = rt((6.0, 4.0, 3.0), 0.1), rt((6.0, 4.0, 3.0), 0.4)
    assert big > 1.5 * small
    assert live > 2.5 * dead


def test_wall_blocks_direct_sound_and_doorway_passes_it():
    scene = two_rooms(width=8.0, depth=4.0, door=(3.0, 4.0))
    src = np.array([[1.5, 3.5, 1.2]])
    behind_wall = [6.0, 0.8, 1.5]  # the wall at x = 4 spans y in [0, 3]: no line of sight
    through_door = [6.5, 3.7, 1.3]  # line of sight through the opening at y in [3, 4]
    b = bake(scene, src, np.array([behind_wall, through_door]), FAST, progress=False, num_workers=1,
             use_cache=False)
    assert not b.direct_visible(0, 0)
    assert not np.any(b.arrivals(0, 0).order == 0)
    assert b.late(0, 0).energy.sum() > 0  # it still hears the room, through reflections
    assert b.direct_visible(0, 1)
    a = b.arrivals(0, 1)
    d = np.linalg.norm(src[0] - np.array(through_door))
    assert a.order[0] == 0 and abs(a.delay[0] - d / C) < 1e-6
    np.testing.assert_allclose(a.direction[0], (src[0] - through_door) / d, atol=2e-3)
    expected = np.exp(-air_energy_coefficient() * d) / (4 * np.pi * d**2)
    np.testing.assert_allclose(a.energy[0], expected, rtol=1e-4)


def test_corrupt_cache_file_is_rebuilt_with_a_warning(tmp_path, monkeypatch):
    monkeypatch.setenv("MJAV_CACHE", str(tmp_path))
    scene = shoebox((4.0, 3.0, 2.5))
    args = (scene, SRC[None], REC[:1] * [0.8, 1.0, 1.0], FAST)
    first = bake(*args, progress=False, num_workers=1)
    path, expect = source_file(first.path, 0), {k: np.copy(v) for k, v in first.source_arrays(0).items()}
    assert path.exists() and path.is_relative_to(tmp_path)
    assert bake(*args, progress=False, num_workers=1) is first, "held in this process: one copy, shared"
    del first
    gc.collect()
    again = bake(*args, progress=False, num_workers=1)  # from the cache file
    del again
    gc.collect()
    path.write_bytes(b"not an npz file")
    with pytest.warns(UserWarning, match="rebuilding"):
        rebuilt = bake(*args, progress=False, num_workers=1)
    for k in expect:
        np.testing.assert_array_equal(rebuilt.source_arrays(0)[k], expect[k])


def _same_bake(a, b) -> bool:
    return all(np.array_equal(a.source_arrays(s)[k], b.source_arrays(s)[k]) and
               a.source_arrays(s)[k].dtype == b.source_arrays(s)[k].dtype
               for s in range(a.num_sources) for k in a.source_arrays(s))


def test_same_inputs_give_identical_bakes_for_any_worker_count():
    scene = two_rooms()
    src = np.array([[1.5, 3.5, 1.2], [6.0, 1.0, 1.0]])
    rec = np.array([[2.0, 1.0, 1.5], [6.5, 3.5, 1.5], [3.0, 2.0, 1.5]])
    one = bake(scene, src, rec, FAST, progress=False, num_workers=1, use_cache=False)
    same = bake(scene, src, rec, FAST, progress=False, num_workers=1, use_cache=False)
    pool = bake(scene, src, rec, FAST, progress=False, num_workers=2, use_cache=False)
    assert _same_bake(same, one) and _same_bake(pool, one)
    other = bake(scene, src, rec, AcousticParams(search_rays=3000, tail_rays=1500, max_time=0.8, seed=1),
                 progress=False, num_workers=1, use_cache=False)
    assert not np.array_equal(other.source_arrays(0)["late_energy"], one.source_arrays(0)["late_energy"])


def test_a_source_first_used_is_baked_alone_and_equals_the_full_bake(tmp_path, monkeypatch):
    """A bake asked for no source ahead reads or bakes each source when it is first used, in this process,
    and writes only that source's file; what it gives is bit for bit the source of a full parallel bake
    (each source has its own random stream), and a full bake afterwards bakes only the missing ones."""
    from mjav.acoustics import bake as bake_module

    monkeypatch.setenv("MJAV_CACHE", str(tmp_path))
    scene = two_rooms()
    src = np.array([[1.5, 3.5, 1.2], [6.0, 1.0, 1.0], [3.0, 2.0, 1.0]])
    rec = np.array([[2.0, 1.0, 1.5], [6.5, 3.5, 1.5], [3.0, 2.0, 1.5]])
    full = bake(scene, src, rec, FAST, progress=False, num_workers=2, use_cache=False)
    lazy = bake(scene, src, rec, FAST, progress=False, num_workers=2, ahead=())
    assert not list(lazy.path.glob("*.npz")), "nothing baked before it is used"
    np.testing.assert_array_equal(lazy.arrivals(2, 1).delay, full.arrivals(2, 1).delay)
    assert sorted(f.name for f in lazy.path.glob("*.npz")) == ["source-0002.npz"]
    calls, real_map = [], bake_module.map_with_progress
    monkeypatch.setattr(bake_module, "map_with_progress",
                        lambda fn, items, *a, **k: calls.append(list(items)) or real_map(fn, items, *a, **k))
    lazy.ensure(None, num_workers=1, progress=False)
    assert calls == [[0, 1]]
    assert _same_bake(lazy, full)
    del lazy
    gc.collect()
    again = bake(scene, src, rec, FAST, progress=False, num_workers=1)  # every file read: nothing baked
    assert calls == [[0, 1]] and _same_bake(again, full)


def test_bad_inputs_fail_with_clear_errors():
    scene = shoebox((4.0, 3.0, 2.5))
    with pytest.raises(BakeInputError, match=r"sources\[1\] is not finite"):
        bake(scene, [[1, 1, 1], [np.nan, 1, 1]], REC, FAST, progress=False, use_cache=False)
    with pytest.raises(BakeInputError, match="receivers must be a non-empty"):
        bake(scene, SRC[None], np.zeros((0, 3)), FAST, progress=False, use_cache=False)
    table = MaterialTable(("glass",), np.full((1, len(BANDS)), 0.1), np.array([0.1]))
    with pytest.raises(SceneFormatError, match="material 'plaster' has no acoustic data"):
        bake(scene, SRC[None], REC, FAST, progress=False, materials=table, use_cache=False)


def test_material_table_and_air_absorption():
    assert set(MATERIALS) <= set(DEFAULT_TABLE.names)
    a = DEFAULT_TABLE.absorption
    assert a.shape == (len(DEFAULT_TABLE.names), len(BANDS)) and (a > 0).all() and (a < 1).all()
    carpet, tile = DEFAULT_TABLE.rows_for(("carpet", "tile"))[0]
    assert carpet[3] > 10 * tile[3]  # soft floors absorb far more at 1 kHz than tiles
    # ISO 9613-1 table, 20 degC, 50 % RH: 1 kHz 4.66 dB/km, 4 kHz ~29.7 dB/km
    db_km = air_attenuation_db_per_m() * 1000
    np.testing.assert_allclose(db_km[[3, 5]], [4.66, 29.7], rtol=0.03)


def test_lookup_api():
    rec = np.array([[1.0, 1.0, 1.5], [3.0, 2.0, 1.5], [2.0, 2.5, 1.5]])
    b = bake(shoebox((4.0, 3.0, 2.5)), SRC[None] * [0.5, 1.0, 1.0], rec, FAST, progress=False, num_workers=1,
             use_cache=False)
    assert b.nearest_receiver([2.9, 2.1]) == 1
    assert list(b.nearest_receiver(np.array([[1.1, 0.9], [2.1, 2.4]]))) == [0, 2]
    a = b.arrivals(0, 2)
    assert np.all(np.diff(a.delay) >= 0) and a.energy.shape == (len(a.delay), len(BANDS))
    np.testing.assert_allclose(np.linalg.norm(a.direction, axis=1), 1.0, atol=2e-3)
    late = b.late(0, 2)
    assert late.sectors.shape == (FAST.sectors,) and abs(late.sectors.sum() - 1) < 1e-2
    assert np.all(late.tau > 0) and np.all(late.energy > 0)
    with pytest.raises(IndexError):
        b.arrivals(1, 0)


def test_blocked_pairs_of_every_catalog_scene_have_plausible_decay_times():
    """Receivers behind walls that few tail rays reach gave runaway decay fits (4 kHz RT60 26 s in
    apartment_0, up to 1e14 s in office_4, against ~1 s in line of sight). Each catalog scene, one
    source and a few receivers of a coarse lattice (a cheap bake): every band RT60 of a blocked pair,
    the baked tail's and the T30 measured on its energy response, stays within 0.1 - 4 s. (T30 is NaN
    where one early reflection takes the Schroeder curve past -35 dB at once: no decay to measure.)"""
    from mjav.acoustics.points import scene_points
    from mjav.scenes.catalog import load_scene, scene_names

    params = AcousticParams(search_rays=500, tail_rays=1000)
    measured = []
    for name in scene_names():
        scene = load_scene(name)
        src, rec = scene_points(scene, 1.0, params)
        rng = np.random.default_rng(0)
        b = bake(scene, src[rng.choice(len(src), 1)], rec[rng.choice(len(rec), min(10, len(rec)), replace=False)],
                 params, progress=False, num_workers=1, use_cache=False)
        blocked = np.flatnonzero(~b.source_arrays(0)["direct_visible"])
        assert len(blocked), name
        for r in blocked:
            rt = b.late(0, r).tau * 6 * np.log(10)
            t30 = b.rt60(0, r)
            measured.append(np.isfinite(t30))
            assert np.all((rt > 0.1) & (rt < 4.0)), (name, r, rt)
            t30 = t30[np.isfinite(t30)]
            assert np.all((t30 > 0.1) & (t30 < 4.0)), (name, r, t30)
    assert np.mean(measured) > 0.8  # the T30 check is not vacuous


def test_tail_never_starts_before_the_direct_sound():
    """The tail's onset is quantised to the 5 ms histogram bins: a receiver near the source had its
    tail start at the bin's start, before distance / c."""
    scene = shoebox((4.0, 3.0, 2.5))
    src = np.array([[0.3, 0.3, 1.2]])  # in a corner: scattered rays reach the receivers within 5 ms
    rec = np.array([[1.0, 0.6, 1.5], [1.3, 0.4, 1.5], [0.8, 1.1, 1.5]])
    b = bake(scene, src, rec, FAST, progress=False, materials=uniform(0.1, 0.5), num_workers=1, use_cache=False)
    d = np.linalg.norm(rec - src, axis=1)
    for r in range(len(rec)):
        assert np.all(b.late(0, r).onset >= d[r] / C - 1e-6), (r, b.late(0, r).onset, d[r] / C)


def test_robust_decay_keeps_smooth_fits_and_replaces_runaway_ones():
    from mjav.acoustics.tracer import decay_time, robust_decay

    dt, t = 0.005, (np.arange(200) + 0.5) * 0.005
    rng = np.random.default_rng(0)
    smooth = np.exp(-t / 0.2)[:, None] * rng.uniform(0.8, 1.2, (200, 6))  # a well-sampled receiver, tau 0.2 s
    sparse = np.zeros((200, 6))
    sparse[[10, 40, 90, 140, 190], :] = np.array([1.0, 0.6, 0.4, 0.3, 0.2])[:, None]  # five rays: a staircase
    pooled = np.stack([smooth, sparse])
    tau = decay_time(pooled, dt)
    # the raw fit runs long, or (its curve ends within TRUNCATION_MARGIN_DB of the range) is refused
    assert np.all(~(tau[1] <= 1.5 * 0.2))
    ref = np.full(6, 0.15)
    out = robust_decay(tau, pooled, ref, dt)
    np.testing.assert_allclose(out[0], tau[0])  # reliable: kept
    np.testing.assert_allclose(out[1], ref)  # no reliable band: the reference


def test_reference_decay_replaces_a_band_that_runs_away_from_the_others():
    """Furnished office_4 (a coarse bake): the all-receiver 4 kHz fit read 4,091 s against 0.5-0.8 s
    below; a runaway band takes its nearest sane neighbour, sane bands (a dead room's too) are kept."""
    from mjav.acoustics.tracer import decay_time, reference_decay

    dt, t = 0.005, (np.arange(200) + 0.5) * 0.005
    taus = np.array([0.05, 0.06, 0.07, 0.08, 0.09, 0.1])
    energy = np.exp(-t[:, None] / taus[None])[None].repeat(3, 0)  # 3 receivers, 6 bands
    np.testing.assert_allclose(reference_decay(energy, dt, 0.3), decay_time(energy.sum(0, keepdims=True), dt)[0])
    energy[:, :, 5] = 0.0
    energy[:, [10, 40, 90, 140, 190], 5] = [1.0, 0.6, 0.4, 0.3, 0.2]  # a top band of five late rays: a staircase
    assert not decay_time(energy.sum(0, keepdims=True), dt)[0, 5] <= 3 * 0.1  # its raw fit runs away or is refused
    ref = reference_decay(energy, dt, 0.3)
    assert ref[5] == pytest.approx(ref[4]) and ref[4] == pytest.approx(0.09, rel=0.1)
    assert np.all(reference_decay(np.zeros_like(energy), dt, 0.3) == 0.3)  # nothing recorded: the fallback


def test_a_bundles_bake_points_are_its_goals_and_lattice_at_source_and_ear_height(monkeypatch):
    """scene_acoustics bakes at scene_points (one definition) with the bundle's own goals and navgrid."""
    from mjav.acoustics import points
    from mjav.suite.physics import scene_bundle

    bundle = scene_bundle("room_0")
    seen = {}
    monkeypatch.setattr(points, "bake", lambda scene, src, rec, params, **kw: seen.update(src=src, rec=rec))
    points.scene_acoustics(bundle, 0.5)
    p, z0 = AcousticParams(), bundle.scene.floor_height
    assert np.array_equal(seen["src"][:, :2], bundle.goals) and np.allclose(seen["src"][:, 2], z0 + p.source_height)
    assert np.array_equal(seen["rec"][:, :2], bundle.navgrid.sample_points(0.5))
    assert np.allclose(seen["rec"][:, 2], z0 + p.ear_height) and p.ear_height != p.source_height


def test_a_lone_late_ray_does_not_set_the_decay():
    """Furnished frl_apartment_5's kitchen (generator 2): one ray flying level between hard walls held the
    1 kHz tail at -25 dB from 0.7 s on and the fit read RT60 3.5 s (0.63 s from 20,000 rays). The fit now
    stops where fewer than MIN_RAY_SUPPORT rays carry the histogram."""
    from mjav.acoustics.tracer import MIN_RAY_SUPPORT, TailHistogram, fit_late, supported_bins

    dt, t = 0.005, (np.arange(200) + 0.5) * 0.005
    tau = 0.04  # RT60 0.55 s
    diffuse = np.exp(-t / tau)
    lone = np.where(t > 0.3, 10 ** (-2.5) * np.exp(-(t - 0.3) / 2.0), 0.0)  # one ray, almost undamped
    energy = np.repeat((diffuse + lone)[None, :, None], 6, axis=2).repeat(4, axis=0)  # 4 receivers, 6 bands
    rays = 3000 * diffuse / (diffuse + lone * 3000)  # many rays early, the lone one late
    support = np.where(lone > 0, np.maximum(rays, 1.0), 3000.0)
    assert supported_bins(support, 200) == int(np.flatnonzero(support < MIN_RAY_SUPPORT)[0])
    h = TailHistogram(energy, np.ones((4, 12)), dt, 0.0, support)
    fitted = fit_late(h)["late_tau"]
    np.testing.assert_allclose(fitted, tau, rtol=0.1)
    unsupported = fit_late(TailHistogram(energy, np.ones((4, 12)), dt, 0.0))["late_tau"]
    assert np.all(unsupported > 2 * tau)  # without ray statistics the lone ray sets the decay


def test_traced_ray_support_counts_the_rays_behind_each_bin():
    """A closed absorbing shoebox: every early bin is carried by hundreds of rays, and the decay fit
    uses the bins up to where the survivors thin out."""
    from mjav.acoustics.geometry import RayEngine as Engine
    from mjav.acoustics.tracer import MIN_RAY_SUPPORT, supported_bins, trace_tail

    engine = Engine(shoebox((6.0, 4.0, 3.0)), uniform(0.3, 0.5))
    rec = np.array([[4.2, 2.9, 1.6], [3.0, 2.3, 1.5], [5.0, 1.0, 1.4]])
    h = trace_tail(engine, SRC, rec, n_rays=1000, max_order=2, radius=0.4, dt=0.005, max_time=0.8, c=C,
                   air=air_energy_coefficient(), n_sectors=12, step=0.3, energy_floor_db=-60.0,
                   rng=np.random.default_rng(0))
    assert h.ray_support.shape == (160, len(BANDS)) and h.ray_support.max() <= 1000
    assert np.all(np.median(h.ray_support[4:20], 0) > 15)  # 20-100 ms: many rays cross the three 0.4 m spheres
    cut = supported_bins(h.ray_support, 160)
    assert cut.shape == (len(BANDS),)
    for b, c in enumerate(cut):
        assert 20 < c <= 160 and (c == 160 or h.ray_support[c, b] < MIN_RAY_SUPPORT)
