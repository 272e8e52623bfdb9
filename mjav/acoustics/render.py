"""Binaural room impulse responses from baked arrivals and tails, for a continuous heading.

Early arrivals are summed in the frequency domain: each contributes its band amplitudes
(interpolated over frequency by a complementary crossover filterbank), the head model's shadow
filter for each ear, and a fractional delay (path delay + the ear's delay). The delay is a
compact, causal kernel, not the exact (sinc) one: an exact fractional delay's sinc sidelobes, and the
zero-phase crossover filters' long low-frequency ringing, spread an arrival over the whole FFT
frame (wrapping round it), which put -10 to -40 dB of the direct sound's energy before distance / c.
Each arrival is instead a Kaiser-windowed sinc (:data:`KERNEL_HALF_WIDTH_S`) convolved with the
crossover filters' impulse responses cut to :data:`BAND_HALF_WIDTH_S` by a Hann window: in total
nothing reaches more than :data:`EARLY_HALF_WIDTH_S` before an arrival's delay (to -80 dB), and
the frame is long enough that nothing wraps round. Both are folded into the crossover weights of
the early part (:meth:`BinauralRenderer.early_weights`), so the per-heading work is unchanged. The late tail is
band-limited noise whose per-band envelope follows the baked exponential decay; each ear's band
gain is the head-shadow response averaged over the late energy's azimuth sectors, and the two ears'
noises are partially correlated like a diffuse field (coherence sin(kd)/(kd), d = head diameter).

Amplitudes are scaled so a direct sound at 1 m has unit peak: amplitude = sqrt(4 pi fluence).
"""
from __future__ import annotations

import numpy as np
from scipy import fft as sfft
from scipy.ndimage import uniform_filter1d

from mjav.acoustics.response import Arrivals, LateTail, late_rate

#: Bumped whenever the rendered RIR changes for the same bake (part of the spectrogram tables' key).
#: 2: causal compact early kernels (1 had exact fractional delays, with energy before distance / c).
RENDER_VERSION = 2

#: Half-width (s) of the fractional-delay kernel: a sinc with cutoff KERNEL_CUTOFF x fs, Kaiser window
#: (beta KERNEL_BETA). At 16 kHz: 24 samples; flat (< 0.05 dB) to 6.5 kHz, -2.6 dB at 7 kHz; its spectrum
#: above fs / 2, which the frame cannot hold and which would leak before the arrival, is -88 dB.
KERNEL_HALF_WIDTH_S = 1.5e-3
KERNEL_CUTOFF = 0.45
KERNEL_BETA = 8.0
#: Half-width (s) of the Hann window on the crossover filters' zero-phase impulse responses. Their sum
#: stays a unit impulse (a band-flat arrival, as the direct sound, is the kernel alone). Measured on all
#: first- and second-order reflections off the default table's materials: band levels within 1.0 dB
#: of the uncut filters at 125 Hz, 0.6 dB at 250 Hz - 1 kHz, 0.2 dB above (4 ms: 0.6 / 0.25 / 0.07);
#: without the cut, their ringing alone leaves -66 dB before distance / c - 4 ms.
BAND_HALF_WIDTH_S = 2.5e-3
#: Nothing of an early arrival precedes its delay by more than this.
EARLY_HALF_WIDTH_S = KERNEL_HALF_WIDTH_S + BAND_HALF_WIDTH_S


def band_weights(bands: np.ndarray, freqs: np.ndarray) -> np.ndarray:
    """(B, F) crossover weights: raised cosines on a log-frequency axis between band centres, summing to 1."""
    bands = np.asarray(bands, np.float64)
    x = np.interp(np.log2(np.maximum(freqs, 1e-3)), np.log2(bands), np.arange(len(bands)))  # fractional band index
    w = np.zeros((len(bands), len(freqs)))
    lo = np.floor(x).astype(int)
    frac = x - lo
    hi = np.minimum(lo + 1, len(bands) - 1)
    np.add.at(w, (lo, np.arange(len(freqs))), np.cos(np.pi / 2 * frac) ** 2)
    np.add.at(w, (hi, np.arange(len(freqs))), np.sin(np.pi / 2 * frac) ** 2)
    return w


def kernel_spectrum(n: int, fs: int, oversample: int = 64) -> np.ndarray:
    """(n // 2 + 1,) real spectrum, on the rfft grid of ``n`` samples, of the fractional-delay kernel.

    The kernel is the continuous g(t) = 2 fc sinc(2 fc t) kaiser(t / T), |t| <= T (T the half-width,
    fc = KERNEL_CUTOFF fs); its Fourier transform is taken from g sampled ``oversample`` times per
    sample. An arrival at delay tau is then G(f) exp(-2 pi i f tau): the samples g(m / fs - tau), zero
    wherever |m / fs - tau| > T.
    """
    from scipy.special import i0

    half = KERNEL_HALF_WIDTH_S * fs
    x = np.arange(-int(np.ceil(half * oversample)), int(np.ceil(half * oversample)) + 1) / oversample  # samples
    fc = KERNEL_CUTOFF
    g = 2 * fc * np.sinc(2 * fc * x) * i0(KERNEL_BETA * np.sqrt(np.clip(1 - (x / half) ** 2, 0, 1))) / i0(KERNEL_BETA)
    g[np.abs(x) > half] = 0.0
    m = n * oversample  # a frame of n samples at the fine rate: its first n // 2 + 1 bins are the rfft grid
    fine = np.zeros(m)
    fine[np.round(x * oversample).astype(int) % m] = g / oversample
    return sfft.rfft(fine)[: n // 2 + 1].real  # g is even: the spectrum is real


def _orthogonalise(noise: np.ndarray, fs: int, window_s: float = 0.02) -> np.ndarray:
    """Make the second noise locally uncorrelated with the first, band by band.

    The ears' tail noises are c1 n0 +- c2 n1; any chance correlation of n0 and n1 under the decay
    envelope would make one ear systematically louder, so n1 loses its projection on n0 over
    short windows.
    """
    n0, n1 = noise
    k = max(1, int(window_s * fs))
    proj = uniform_filter1d(n0 * n1, k, axis=-1) / np.maximum(uniform_filter1d(n0 * n0, k, axis=-1), 1e-12)
    n1 = n1 - proj * n0
    n1 *= np.sqrt(np.sum(n0**2, -1, keepdims=True) / np.sum(n1**2, -1, keepdims=True))
    return np.stack([n0, n1])


class BinauralRenderer:
    """Renders (2, L) binaural RIRs at ``fs`` with a head model (see :mod:`mjav.sensors.head`)."""

    def __init__(self, bands, fs: int, head, max_length: int = 16000, seed: int = 0, sectors: int = 12) -> None:
        self.bands = np.asarray(bands, np.float64)
        self.fs = int(fs)
        self.head = head
        self.max_length = int(max_length)
        self._weights: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._early_weights: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        # two independent white noises split into bands; their band parts sum back to the noise
        rng = np.random.default_rng(seed)
        n = self.max_length
        freqs, w = self.band_grid(n)
        noise = rng.standard_normal((2, n))
        self.noise = _orthogonalise(sfft.irfft(sfft.rfft(noise)[:, None, :] * w[None], n), fs)  # (2, B, n)
        radius = getattr(head, "radius", 0.0875)
        kd = 2 * np.pi * self.bands / getattr(head, "speed_of_sound", 343.0) * 2 * radius
        rho = np.clip(np.sinc(kd / np.pi), 0.0, 1.0)  # np.sinc(x) = sin(pi x) / (pi x)
        self.mix = np.sqrt((1 + rho) / 2), np.sqrt((1 - rho) / 2)
        az = (np.arange(sectors) + 0.5) * 2 * np.pi / sectors
        self.sector_dirs = np.c_[np.cos(az), np.sin(az), np.zeros(sectors)]

    def band_grid(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """The rfft frequencies (F,) of an ``n``-sample signal and the crossover weights (B, F) on them."""
        if n not in self._weights:
            f = sfft.rfftfreq(n, 1.0 / self.fs)
            self._weights[n] = (f, band_weights(self.bands, f))
        return self._weights[n]

    def early_weights(self, nf: int) -> tuple[np.ndarray, np.ndarray]:
        """The rfft frequencies (F,) of ``nf`` samples and the early part's band weights (B, F) on them.

        The crossover weights with their zero-phase impulse responses cut to BAND_HALF_WIDTH_S (a
        Hann window, 1 at lag 0, so the weights still sum to one), times the fractional-delay
        kernel's spectrum: an arrival sum_b a_b W_b(f) exp(-2 pi i f tau) is compact around tau.
        """
        if nf not in self._early_weights:
            f, w = self.band_grid(nf)
            half = BAND_HALF_WIDTH_S * self.fs
            lag = np.minimum(np.arange(nf), nf - np.arange(nf))  # circular distance from lag 0
            win = np.where(lag < half, 0.5 + 0.5 * np.cos(np.pi * lag / half), 0.0)
            cut = sfft.rfft(sfft.irfft(w, nf) * win, nf).real  # symmetric: stays real
            self._early_weights[nf] = (f, cut * kernel_spectrum(nf, self.fs))
        return self._early_weights[nf]

    @property
    def early_guard(self) -> int:
        """Samples, at least EARLY_HALF_WIDTH_S, that the early frame keeps free at its end: the
        kernels of arrivals within a half-width of time 0 reach before 0, which the frame would wrap
        round to its end; those samples are dropped instead."""
        return int(np.ceil(EARLY_HALF_WIDTH_S * self.fs))

    def early_span(self, n: int, nf: int) -> int:
        """Samples of an ``nf``-sample early frame that go into an ``n``-sample RIR."""
        return min(n, nf - self.early_guard)

    def length_for(self, arrivals: Arrivals, late: LateTail) -> int:
        """Samples needed to hold the early part and the tail down to -60 dB (at most ``max_length``)."""
        t_early = float(arrivals.delay.max()) + 0.02 if len(arrivals.delay) else 0.0
        has_tail = late.energy > 0
        t_tail = float(np.max((late.onset + 6.9 * late.tau)[has_tail])) if has_tail.any() else 0.0
        n = int(np.ceil(max(t_early, t_tail, 0.05) * self.fs / 1024.0)) * 1024
        return min(n, self.max_length)

    def early_grid(self, arrivals: Arrivals, n: int) -> tuple[np.ndarray, int]:
        """Which arrivals fit in ``n`` samples (K,) bool, and the FFT size their spectrum is built on (0: none)."""
        keep = arrivals.delay * self.fs < n - 64
        if not keep.any():
            return keep, 0
        return keep, int(2 ** np.ceil(np.log2(arrivals.delay[keep].max() * self.fs + 1024)))

    def early_amplitude(self, energy: np.ndarray, nf: int) -> np.ndarray:
        """(K, F) amplitude spectra of arrivals with band energies (K, B) over the rfft grid of ``nf``.

        The band amplitudes sqrt(4 pi E_b) times the early weights: amplitude = band_amplitude @ weights.
        """
        return self.band_amplitude(energy) @ self.early_weights(nf)[1]

    @staticmethod
    def band_amplitude(energy: np.ndarray) -> np.ndarray:
        """(K, B) amplitudes sqrt(4 pi E_b) of arrivals with band energies (K, B) (unit at 1 m for a direct sound)."""
        return np.sqrt(4 * np.pi * np.maximum(energy, 0.0))

    def early(self, arrivals: Arrivals, heading: float, n: int) -> np.ndarray:
        """(2, n) early part: direct sound and specular reflections through the head model."""
        out = np.zeros((2, n))
        keep, nf = self.early_grid(arrivals, n)
        if not nf:
            return out
        freqs = self.early_weights(nf)[0]
        amp = self.early_amplitude(arrivals.energy[keep], nf)  # (K, F)
        shadow, ear_delay = self.head.transfer(arrivals.direction[keep], heading, freqs)
        tau = arrivals.delay[keep][None] + ear_delay  # (2, K)
        phase = np.exp(-2j * np.pi * tau[..., None] * freqs)  # (2, K, F)
        spec = np.einsum("kf,ekf->ef", amp, shadow * phase)
        m = self.early_span(n, nf)
        out[:, :m] = sfft.irfft(spec, nf)[:, :m]
        return out

    @property
    def hold(self) -> int:
        """Samples per step of the tail envelope (1 ms)."""
        return self.fs // 1000

    def tail_envelope_steps(self, late: LateTail, n: int) -> np.ndarray:
        """(B, ceil(n / hold)) envelope values, one per millisecond step."""
        # the envelope is smooth: evaluate it every millisecond and hold (0.06 dB steps at RT60 1 s)
        t = (np.arange(-(-n // self.hold)) + 0.5) * self.hold / self.fs
        return np.sqrt(4 * np.pi * late_rate(late, t) / self.fs).T

    def tail_envelope(self, late: LateTail, n: int) -> np.ndarray:
        """(B, n) per-sample amplitude envelope of the tail's band noises."""
        return np.repeat(self.tail_envelope_steps(late, n), self.hold, axis=1)[:, :n]

    def tail_gain(self, late: LateTail, heading: float, sector_power: np.ndarray | None = None) -> np.ndarray:
        """(2, B) amplitude gain of each ear per band: head response power averaged over the late sectors.

        ``sector_power`` (2, S, B) is the head's band power from each sector at this heading, if
        already known (it depends on the heading only).
        """
        if sector_power is None:
            sector_power = self.head.band_power(self.sector_dirs, heading, self.bands)
        return np.sqrt(np.einsum("s,esb->eb", late.sectors / max(late.sectors.sum(), 1e-12), sector_power))

    def tail(self, late: LateTail, heading: float, n: int) -> np.ndarray:
        """(2, n) late part: decaying band noise with sector-averaged head shadow per ear."""
        if not np.any(late.energy > 0):
            return np.zeros((2, n))
        env = self.tail_envelope(late, n)
        gain = self.tail_gain(late, heading)
        c1, c2 = self.mix
        x, y = env * self.noise[0, :, :n], env * self.noise[1, :, :n]
        left = (gain[0] * c1) @ x + (gain[0] * c2) @ y
        right = (gain[1] * c1) @ x - (gain[1] * c2) @ y
        return np.stack([left, right])

    def render(self, arrivals: Arrivals, late: LateTail, heading: float, length: int | None = None) -> np.ndarray:
        """(2, L) float64 binaural RIR (channel 0 left, 1 right) for a listener facing ``heading`` (rad)."""
        n = length or self.length_for(arrivals, late)
        return self.early(arrivals, heading, n) + self.tail(late, heading, n)
