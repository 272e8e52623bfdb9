"""The binaural spectrogram sensor: SoundSpaces' observation format, head-model cues, heading
continuity and caching."""
from __future__ import annotations

import itertools
import time

import numpy as np
import pytest

from mjav.acoustics.bake import AcousticParams, bake
from mjav.acoustics.materials import DEFAULT_TABLE, MaterialTable
from mjav.acoustics.rooms import shoebox
from mjav.sensors.audio import BinauralAudio, load_sound, sound_names, spectrogram
from mjav.sensors.audio_cache import BLAS_ONE_THREAD_MNK, delay_phasors, matmul_one_thread
from mjav.sensors.head import SphericalHead

FS = 16000
FAST = AcousticParams(search_rays=3000, tail_rays=1500, max_time=0.8)
REC = np.array([[3.0, 2.0, 1.5]])


@pytest.fixture(scope="module")
def free_field():
    """A room with fully absorbing surfaces: only the direct sound, source 2 m to the receiver's +y."""
    table = MaterialTable.uniform(DEFAULT_TABLE.names, 1.0, 0.0)
    src = np.array([[3.0, 4.0, 1.5], [3.0, 0.5, 1.5]])
    return bake(shoebox((6.0, 6.0, 3.0)), src, REC, FAST, progress=False, materials=table, num_workers=1,
                use_cache=False)


@pytest.fixture(scope="module")
def room():
    """A furnished-like room (absorption 0.25, scattering 0.3: RT60 ~0.36 s); one source at (1.2, 3.0)."""
    table = MaterialTable.uniform(DEFAULT_TABLE.names, 0.25, 0.3)
    return bake(shoebox((6.0, 4.0, 2.7)), np.array([[1.2, 3.0, 1.2]]), np.array([[3.5, 1.6, 1.5], [4.5, 2.5, 1.5]]),
                FAST, progress=False, materials=table, num_workers=1, use_cache=False)


def reference_spectrogram(x: np.ndarray) -> np.ndarray:
    """librosa.stft(n_fft=512, hop=160, win=400, center=True, reflect) + block_reduce(4x4, mean) + log1p."""
    win = np.zeros(512)
    n = np.arange(400)
    win[56:456] = 0.5 - 0.5 * np.cos(2 * np.pi * n / 400)
    out = []
    for ch in x:
        padded = np.pad(ch, 256, mode="reflect")
        frames = np.stack([padded[i * 160:i * 160 + 512] for i in range(1 + len(ch) // 160)], 1)
        mag = np.abs(np.fft.rfft(frames * win[:, None], axis=0))  # (257, 101)
        pad = np.zeros((260, 104))
        pad[:257, :101] = mag
        out.append(np.log1p(pad.reshape(65, 4, 26, 4).mean(axis=(1, 3))))
    return np.stack(out, -1)


def test_spectrogram_matches_soundspaces_definition():
    x = np.random.default_rng(0).normal(size=(2, FS)) * np.array([[1.0], [0.3]])
    s = spectrogram(x)
    assert s.shape == (65, 26, 2) and s.dtype == np.float32
    np.testing.assert_allclose(s, reference_spectrogram(x), rtol=1e-5, atol=1e-6)
    with pytest.raises(ValueError, match=r"\(2, 16000\)"):
        spectrogram(np.zeros((2, 100)))


def test_shipped_sounds_are_distinct_one_second_clips():
    names = sound_names()
    assert {"telephone", "alarm", "doorbell", "kettle", "speech", "music"} <= set(names)
    specs = []
    for name in names:
        x = load_sound(name)
        assert x.shape == (FS,) and x.dtype == np.float32 and 0.05 < np.sqrt(np.mean(x**2)) < 0.2
        mag = np.abs(np.fft.rfft(x))
        specs.append(np.log(np.add.reduceat(mag, np.arange(0, 8000, 250)) + 1e-9))
    corr = np.corrcoef(np.array(specs))
    assert np.all(corr[~np.eye(len(names), dtype=bool)] < 0.97)  # no two share a spectral shape
    with pytest.raises(ValueError, match="shipped sounds"):
        load_sound("trumpet")


def _itd_ild(h: np.ndarray) -> tuple[float, float]:
    """ITD in samples (right after left, by cross-correlation peak, parabolic refinement) and ILD in dB."""
    left, right = h
    lags = np.arange(-30, 31)
    n = len(left)
    xc = np.array([np.dot(left[max(0, -k):n - max(0, k)], right[max(0, k):n - max(0, -k)]) for k in lags])
    i = int(np.argmax(xc))
    y0, y1, y2 = xc[i - 1], xc[i], xc[i + 1]
    itd = lags[i] + 0.5 * (y0 - y2) / (y0 - 2 * y1 + y2)
    return float(itd), float(10 * np.log10(np.sum(left**2) / np.sum(right**2)))


def test_ild_and_itd_at_90_degrees_match_the_head_model(free_field):
    audio = BinauralAudio(free_field, sound="telephone")
    head = SphericalHead()
    h = audio.rir(0, 0, 0.0)  # facing +x: the source (+y) is at 90 deg to the left
    itd, ild = _itd_ild(h)
    assert np.argmax(np.abs(h[0])) < np.argmax(np.abs(h[1]))  # left ear first...
    assert ild > 0  # ...and louder
    assert abs(itd - head.woodworth_itd(np.pi / 2) * FS) <= 1.0, itd
    # analytic ILD of the Brown-Duda filters for a flat-spectrum arrival (Parseval on the same grid)
    n = h.shape[1]
    f = np.fft.rfftfreq(n, 1 / FS)
    wts = np.full(len(f), 2.0)
    wts[[0, -1]] = 1.0
    hs = np.abs(head.shadow(np.array([0.0, np.pi]), f)) ** 2
    ild_ref = 10 * np.log10(np.sum(wts * hs[0]) / np.sum(wts * hs[1]))
    assert abs(ild - ild_ref) <= 2.0, (ild, ild_ref)
    # the source on the other side mirrors the cues
    itd2, ild2 = _itd_ild(audio.rir(1, 0, 0.0))
    assert abs(itd2 + itd) < 0.5 and abs(ild2 + ild) < 0.5


def _hf_ild(spec: np.ndarray) -> float:
    """Left/right level difference (dB) of a spectrogram's bins above 2 kHz, where the head shadows."""
    e = (np.expm1(spec[16:].astype(np.float64)) ** 2).sum((0, 1))
    return float(10 * np.log10(e[0] / e[1]))


def test_turning_in_place_changes_cues_continuously(room):
    audio = BinauralAudio(room, sound="fan", heading_bin_deg=1.0)  # broadband: no single-frequency interference
    pos = room.receivers[0, :2]
    src = room.sources[0, :2]
    azimuth = np.arctan2(*(src - pos)[::-1])
    rel = np.deg2rad(np.arange(70, -71, -10))  # the source from 70 deg left to 70 deg right, 10 deg turns
    ild = np.array([_hf_ild(audio.spectrogram(0, pos, azimuth - r)) for r in rel])
    assert np.all(np.diff(ild) < -0.1), ild  # every turn changes the cue, always the same way
    assert ild[0] > 2.0 and ild[-1] < -2.0, ild
    assert np.corrcoef(ild, np.sin(rel))[0, 1] > 0.95


def test_source_on_the_left_is_louder_in_the_left_ear(room):
    audio = BinauralAudio(room)
    pos = room.receivers[1, :2]
    to_src = room.sources[0, :2] - pos
    facing = np.arctan2(to_src[1], to_src[0]) - np.pi / 2  # source on the left
    s = audio.spectrogram(0, pos, facing)
    assert s[..., 0].sum() > s[..., 1].sum()
    s = audio.spectrogram(0, pos, facing + np.pi)
    assert s[..., 0].sum() < s[..., 1].sum()


def test_heading_bins_and_cache(room):
    audio = BinauralAudio(room, heading_bin_deg=2.0, cache_size=8)
    pos = room.receivers[0, :2] + 0.05  # snaps to the nearest receiver
    a = audio.spectrogram(0, pos, 0.30)
    assert audio.spectrogram(0, pos, 0.30 + np.deg2rad(0.5)) is a  # same 2 deg bin: the cached array
    assert not np.array_equal(audio.spectrogram(0, pos, 0.30 + np.deg2rad(4)), a)
    assert not a.flags.writeable
    t = []
    for _ in range(50):
        t0 = time.perf_counter()
        audio.spectrogram(0, pos, 0.30)
        t.append(time.perf_counter() - t0)
    assert np.median(t) < 1e-3
    w = audio.waveform(0, pos, 0.30)
    assert w.shape == (2, FS) and w.dtype == np.float32
    audio.set_sound("alarm")
    assert not np.allclose(audio.waveform(0, pos, 0.30), w)


def test_bad_sensor_inputs(room):
    audio = BinauralAudio(room)
    with pytest.raises(IndexError, match="source index 5"):
        audio.spectrogram(5, [1.0, 1.0], 0.0)
    with pytest.raises(ValueError, match="heading must be finite"):
        audio.spectrogram(0, [1.0, 1.0], float("nan"))
    with pytest.raises(ValueError, match="nearest_receiver"):
        audio.spectrogram(0, [1.0, np.inf], 0.0)
    with pytest.raises(ValueError, match="unknown head model"):
        BinauralAudio(room, head="cardioid")


def test_measured_kemar_hrtf(free_field):
    audio = BinauralAudio(free_field, head="kemar")
    assert "KEMAR" in audio.head.attribution and len(audio.head.directions) == 710
    itd, ild = _itd_ild(audio.rir(0, 0, 0.0))  # source 90 deg to the left
    assert ild > 5.0 and 9 <= itd <= 13  # KEMAR: ~0.7 ms
    h = audio.rir(0, 0, np.pi / 2)  # facing the source
    assert abs(np.argmax(np.abs(h[0])) - 2.0 / 343.0 * FS) <= 2
    ilds = [_itd_ild(audio.rir(0, 0, np.deg2rad(d)))[1] for d in range(0, 91, 10)]  # 90 deg left -> front
    assert ilds[-1] == pytest.approx(0.0, abs=0.5) and len(set(np.round(ilds, 2))) == len(ilds)


@pytest.mark.parametrize("head", ["spherical", "kemar", "none"])
def test_fast_path_equals_the_reference_renderer(room, free_field, head):
    """Observations come from the per-pair fast path; it must reproduce the reference RIR, waveform and spectrogram."""
    for bake_ in (room, free_field):
        audio = BinauralAudio(bake_, sound="speech", head=head, pair_cache=1)
        for s, r in itertools.product(range(bake_.num_sources), range(bake_.num_receivers)):
            for heading in np.deg2rad([0.0, 38.0, 180.0, 292.0]):
                ref = audio.rir(s, r, heading)
                fast = audio.pairs.rir(s, r, heading)
                assert fast.shape == ref.shape
                assert np.abs(fast - ref).max() <= 1e-5 * np.abs(ref).max()
                y_ref = audio.reference_waveform(s, r, heading)
                y = audio.pairs.signal(audio.sound_key, audio.sound, s, r, heading)
                assert y.dtype == np.float32 and np.abs(y - y_ref).max() <= 1e-5 * np.abs(y_ref).max()
                d = np.abs(spectrogram(y) - spectrogram(y_ref)).max()
                assert d < 1e-4, (s, r, heading, d)
        assert len(audio.pairs._pairs) == 1  # the pair cache is bounded


def test_delay_phasors_are_exact_exponentials():
    t = np.array([[0.0, 1.3e-3, 0.2137], [4.1e-5, 0.05, 0.9]])
    df = 16000 / 4096
    f = np.arange(2049) * df
    np.testing.assert_allclose(delay_phasors(t, df, 2049), np.exp(-2j * np.pi * t[..., None] * f), atol=2e-6)


def test_products_are_cut_into_single_thread_gemms():
    rng = np.random.default_rng(1)
    for m, k, n in ((2, 12, 16000), (3000, 50, 128), (7, 3, 5)):  # cut with a remainder, cut, not cut
        a, b = rng.normal(size=(2, m, k)).astype(np.float32), rng.normal(size=(2, k, n)).astype(np.float32)
        np.testing.assert_allclose(matmul_one_thread(a, b), a @ b, rtol=1e-5, atol=1e-4)
    assert 2 * 12 * 16000 > BLAS_ONE_THREAD_MNK  # the tail product is one that gets cut


def test_observations_are_deterministic_and_cached_per_pair(room):
    a, b = BinauralAudio(room, pair_cache=1), BinauralAudio(room, pair_cache=1)
    for i, r in enumerate((0, 1, 0)):
        for heading in (0.1 + i, 1.0 + i):  # new heading bins: each observation is rendered
            p = room.receivers[r, :2]
            assert np.array_equal(a.spectrogram(0, p, heading), b.spectrogram(0, p, heading))
    assert list(a.pairs._pairs) == [(0, 0)]  # LRU of one pair: the last one used
    assert a.pairs.pair(0, 0) is a.pairs.pair(0, 0)
    with pytest.raises(ValueError, match="max_pairs"):
        BinauralAudio(room, pair_cache=0)


def test_fast_length_is_the_smallest_allowed_5_smooth_length() -> None:
    from mjav.sensors.fft import MAX_TWOS, fast_length

    def allowed(m: int) -> bool:
        twos = (m & -m).bit_length() - 1
        m >>= twos
        for p in (3, 5):
            while m % p == 0:
                m //= p
        return m == 1 and twos <= MAX_TWOS

    for n in (1, 7, 1000, 16999, 24577, 31999):
        m = fast_length(n)
        assert m >= n and allowed(m) and not any(allowed(k) for k in range(n, m)), n
    assert fast_length(31999) == 32000 and fast_length(24576) != 24576  # 2^13 * 3: slow in MKL


@pytest.fixture(scope="module")
def two_room_pairs():
    """A source in one of two rooms; receivers in its room, through the doorway and behind the wall."""
    from mjav.acoustics.rooms import two_rooms

    src = np.array([[1.5, 3.5, 1.2], [1.0, 0.6, 1.0]])
    rec = np.array([[3.5, 1.2, 1.5], [6.5, 3.7, 1.3], [6.0, 0.8, 1.5], [3.2, 2.9, 1.5]])
    return bake(two_rooms(), src, rec, FAST, progress=False, num_workers=1, use_cache=False)


@pytest.mark.parametrize("head", ["spherical", "none"])
def test_nothing_arrives_before_the_direct_sound(two_room_pairs, head):
    """Before distance / c less the early kernel's half-width (and, with a head, the near ear's lead
    a / c), both renderers' RIRs hold < -60 dB of the free-field direct sound's energy 1 / d^2, for
    pairs in line of sight and behind the wall. With exact fractional delays it was -12 to -40 dB."""
    from mjav.acoustics.render import EARLY_HALF_WIDTH_S

    b = two_room_pairs
    audio = BinauralAudio(b, head=head)
    lead = audio.head.radius / audio.head.speed_of_sound if head == "spherical" else 0.0
    seen = set()
    for s, r in itertools.product(range(b.num_sources), range(b.num_receivers)):
        d = np.linalg.norm(b.sources[s] - b.receivers[r])
        k = int(np.floor((d / 343.0 - EARLY_HALF_WIDTH_S - lead) * FS))
        assert k > 0
        seen.add(b.direct_visible(s, r))
        for heading in (0.0, 2.0, 4.0):
            for h in (audio.rir(s, r, heading), audio.pairs.rir(s, r, heading)):
                pre = float((h[:, :k].astype(np.float64) ** 2).sum(1).max()) * d * d
                assert 10 * np.log10(pre + 1e-30) < -60.0, (s, r, heading, 10 * np.log10(pre))
    assert seen == {True, False}  # both kinds of pair were checked

