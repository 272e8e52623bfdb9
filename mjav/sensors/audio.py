"""The binaural audio sensor: a source sound heard through the baked room at the robot's pose.

The observation follows SoundSpaces: the 1 s mono source sound (16 kHz) is convolved with the
binaural RIR (cut to the first second), and per ear the magnitude STFT (n_fft 512, hop 160, Hann
window 400 centred in the frame, frames centred on multiples of the hop with reflect padding, as
librosa.stft with center=True) is mean-pooled over 4 x 4 blocks (zero-padded at the end, as
skimage.measure.block_reduce does) and passed through log1p: a (65, 26, 2) float32 array, channel 0
the left ear. The RIR is that of the bake's receiver nearest to the robot, for the heading rounded
to ``heading_bin_deg``; observations are LRU-cached per (source, receiver, heading bin), since the
robot revisits them, or read from a baked table of all of them (:mod:`mjav.sensors.spectrogram_table`).
They are rendered by :class:`mjav.sensors.audio_cache.PairRenderer` (per-pair
terms cached, float32); :meth:`BinauralAudio.rir` and :meth:`BinauralAudio.reference_waveform` give
the reference renderer's result, which a test holds the observations to.
"""
from __future__ import annotations

from collections import OrderedDict
from functools import lru_cache

import numpy as np
from scipy import fft as sfft
from scipy.io import wavfile
from scipy.signal import get_window

from mjav.acoustics.render import BinauralRenderer
from mjav.acoustics.response import AcousticBake
from mjav.cache import content_hash
from mjav.paths import ASSETS_DIR, asset
from mjav.sensors import fft as fast_fft
from mjav.sensors.audio_cache import PairRenderer
from mjav.sensors.head import MeasuredHead, NoHead, SphericalHead, make_head

SAMPLE_RATE = 16000
N_FFT, HOP, WIN = 512, 160, 400
SPECTROGRAM_SHAPE = (65, 26, 2)


def sound_names() -> list[str]:
    """Names of the shipped source sounds (``assets/sounds/*.wav``)."""
    return sorted(p.stem for p in (ASSETS_DIR / "sounds").glob("*.wav"))


@lru_cache(maxsize=32)
def load_sound(name: str) -> np.ndarray:
    """A shipped sound as float32 mono at 16 kHz, exactly 1 s (16000 samples)."""
    if name not in sound_names():
        raise ValueError(f"unknown sound {name!r}; shipped sounds: {', '.join(sound_names()) or '(none)'}")
    fs, data = wavfile.read(asset("sounds", f"{name}.wav"))
    if fs != SAMPLE_RATE or data.ndim != 1:
        raise ValueError(f"sound {name!r}: expected mono {SAMPLE_RATE} Hz, got {fs} Hz with shape {data.shape}")
    x = data.astype(np.float32) / (32768.0 if data.dtype == np.int16 else 1.0)
    out = np.zeros(SAMPLE_RATE, np.float32)
    out[: min(len(x), SAMPLE_RATE)] = x[:SAMPLE_RATE]
    out.flags.writeable = False
    return out


@lru_cache(maxsize=1)
def _window() -> np.ndarray:
    win = get_window("hann", WIN).astype(np.float32)  # periodic Hann, as librosa
    win.flags.writeable = False
    return win


def spectrogram(binaural: np.ndarray) -> np.ndarray:
    """SoundSpaces spectrogram (65, 26, 2) float32 of a (2, 16000) waveform; (..., 2, 16000) gives (..., 65, 26, 2)."""
    x = np.asarray(binaural)
    if x.shape[-2:] != (2, SAMPLE_RATE):
        raise ValueError(f"spectrogram: expected a (2, {SAMPLE_RATE}) binaural waveform, got {x.shape}")
    lead = x.shape[:-2]
    # torch.stft (MKL) is librosa.stft(center=True): frames centred on multiples of the hop, reflection
    # padding by n_fft / 2, the 400-sample window centred in the 512-sample frame; float32 throughout
    # (relative error ~1e-6; a test checks the definition). The magnitude and pooling stay in numpy,
    # faster than torch's elementwise ops on arrays this small.
    flat = np.ascontiguousarray(x, np.float32).reshape(-1, SAMPLE_RATE)
    mag = np.abs(fast_fft.stft(flat, N_FFT, HOP, _window()))  # (2 n, 257, 101)
    # 4 x 4 mean pooling, zero-padded at the ends (skimage block_reduce), as adds of strided slices
    # (several times faster than .mean(axis=(2, 4)) here)
    c, f, t = mag.shape
    q = np.zeros((c, -(-f // 4) * 4, -(-t // 4) * 4), np.float32)
    q[:, :f, :t] = mag
    q = q.reshape(c, -1, 4, q.shape[2])
    q = q[:, :, 0] + q[:, :, 1] + q[:, :, 2] + q[:, :, 3]  # (2 n, 65, 104)
    q = q.reshape(c, q.shape[1], -1, 4)
    q = q[..., 0] + q[..., 1] + q[..., 2] + q[..., 3]  # (2 n, 65, 26)
    q *= np.float32(1 / 16)
    q = np.log1p(q, out=q).reshape(*lead, 2, *q.shape[1:])
    return np.moveaxis(q, -3, -1).copy()


class BinauralAudio:
    """Binaural observations of a baked scene: spectrogram or waveform for (source, position, heading)."""

    def __init__(self, bake: AcousticBake, sound: str | np.ndarray = "telephone",
                 head: str | SphericalHead | MeasuredHead | NoHead = "spherical", heading_bin_deg: float = 2.0,
                 cache_size: int = 2048, seed: int = 0, pair_cache: int = 16) -> None:
        if not heading_bin_deg > 0:
            raise ValueError(f"BinauralAudio: heading_bin_deg must be > 0, got {heading_bin_deg}")
        self.bake = bake
        self.head = make_head(head)
        self.seed = int(seed)
        self.sound, self.sound_key = self._sound(sound)
        #: a baked table of this sound's observations (:mod:`mjav.sensors.spectrogram_table`), or None
        self.table = None
        self.heading_bin = np.deg2rad(heading_bin_deg)
        self.n_bins = max(1, int(round(360.0 / heading_bin_deg)))
        self.renderer = BinauralRenderer(bake.bands, SAMPLE_RATE, self.head, max_length=SAMPLE_RATE, seed=seed,
                                         sectors=int(bake.params["sectors"]))
        self.pairs = PairRenderer(self.renderer, bake, max_pairs=pair_cache, signal_length=SAMPLE_RATE)
        self.cache_size = int(cache_size)
        self._spec: OrderedDict = OrderedDict()
        self._wave: OrderedDict = OrderedDict()
        # a brute-force nearest receiver beats a k-d tree query for one point on small lattices
        self._receivers_xy = np.ascontiguousarray(bake.receivers[:, :2], np.float64)

    @staticmethod
    def _sound(sound) -> tuple[np.ndarray, str]:
        if isinstance(sound, str):
            return load_sound(sound), sound
        x = np.asarray(sound, np.float32)
        if x.ndim != 1 or not np.isfinite(x).all():
            raise ValueError(f"BinauralAudio: a sound array must be finite and 1-D, got shape {x.shape}")
        out = np.zeros(SAMPLE_RATE, np.float32)
        out[: min(len(x), SAMPLE_RATE)] = x[:SAMPLE_RATE]
        return out, "array:" + content_hash(out)

    def set_sound(self, sound: str | np.ndarray) -> None:
        """Switch the source sound; cached observations of other sounds stay (keys include the sound).
        A table in use is dropped (it holds one sound): set ``table`` again for the new one."""
        self.sound, self.sound_key = self._sound(sound)
        self.table = None

    # ------------------------------------------------------------------ keys and rendering
    def key(self, source_index: int, position_xy, heading_rad: float) -> tuple[str, int, int, int]:
        """Cache key (sound, source, nearest receiver, heading bin) of an observation."""
        if not (0 <= source_index < self.bake.num_sources):
            raise IndexError(f"source index {source_index} outside the bake's {self.bake.num_sources} sources")
        if not np.isfinite(heading_rad):
            raise ValueError(f"heading must be finite, got {heading_rad}")
        return self.sound_key, int(source_index), self._nearest(position_xy), \
            int(round(heading_rad / self.heading_bin)) % self.n_bins

    def _nearest(self, position_xy) -> int:
        rec = self._receivers_xy
        if len(rec) > 4096:
            return int(self.bake.nearest_receiver(position_xy))
        try:
            x, y = (float(v) for v in position_xy)
        except (TypeError, ValueError):
            x = y = np.nan
        if not (np.isfinite(x) and np.isfinite(y)):  # the bake's message for bad input
            return int(self.bake.nearest_receiver(position_xy))
        return int(((rec[:, 0] - x) ** 2 + (rec[:, 1] - y) ** 2).argmin())

    def rir(self, source_index: int, receiver_index: int, heading_rad: float) -> np.ndarray:
        """(2, L) float64 binaural RIR of a bake pair at an exact (unbinned) heading, from the reference renderer."""
        return self.renderer.render(self.bake.arrivals(source_index, receiver_index),
                                    self.bake.late(source_index, receiver_index), heading_rad)

    def reference_waveform(self, source_index: int, receiver_index: int, heading_rad: float) -> np.ndarray:
        """(2, 16000) float64 signal from the reference RIR (float64 FFT convolution); observations use the
        per-pair fast path (:mod:`mjav.sensors.audio_cache`), which a test holds to this."""
        h = self.rir(source_index, receiver_index, heading_rad)
        n = sfft.next_fast_len(SAMPLE_RATE + h.shape[1] - 1, real=True)
        return sfft.irfft(sfft.rfft(h, n) * sfft.rfft(self.sound.astype(np.float64), n), n)[:, :SAMPLE_RATE]

    def _render_wave(self, key: tuple[str, int, int, int]) -> np.ndarray:
        _, s, r, b = key
        return self.pairs.signal(self.sound_key, self.sound, s, r, b * self.heading_bin)

    @staticmethod
    def _get(cache: OrderedDict, key, make, size: int):
        if key in cache:
            cache.move_to_end(key)
            return cache[key]
        val = make()
        val.flags.writeable = False
        cache[key] = val
        if len(cache) > size:
            cache.popitem(last=False)
        return val

    def waveform(self, source_index: int, position_xy, heading_rad: float) -> np.ndarray:
        """(2, 16000) float32 binaural signal (read-only; copy to modify)."""
        key = self.key(source_index, position_xy, heading_rad)
        return self._get(self._wave, key, lambda: self._render_wave(key), max(16, self.cache_size // 8))

    def spectrogram(self, source_index: int, position_xy, heading_rad: float) -> np.ndarray:
        """(65, 26, 2) float32 SoundSpaces spectrogram (read-only; copy to modify)."""
        key = self.key(source_index, position_xy, heading_rad)
        if self.table is not None:
            obs = self.table.get(*key[1:])
            if obs is not None:  # None: that source's block of the table is corrupt
                return obs
        return self._get(self._spec, key, lambda: spectrogram(self._render_wave(key)), self.cache_size)

    def loudness(self, source_index: int, position_xy, heading_rad: float) -> np.ndarray:
        """(2,) RMS level of each ear's signal in dB (re full scale 1.0), for plots and checks."""
        w = self.waveform(source_index, position_xy, heading_rad).astype(np.float64)
        return 10.0 * np.log10(np.mean(w**2, axis=1) + 1e-20)
