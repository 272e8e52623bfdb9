"""Fast binaural observations: heading-independent terms cached per (source, receiver) pair.

:class:`~mjav.acoustics.render.BinauralRenderer` is the reference; :class:`PairRenderer` computes the
same RIR and the same 1 s signal in float32 (tests hold the RIR to 1e-5 and the spectrogram to
1e-4 of the reference) with less work per heading:

* per pair, once (LRU, ``max_pairs``): the kept arrivals' delays, directions and band amplitudes,
  and the tail's band noises under their decay envelopes times the diffuse-field mixing weights,
  a (2B, n) float32 matrix;
* per heading, early part: with f = (64 m1 + m0) df each arrival's phase exp(-2 pi i f t) (path +
  ear delay) is hi(m1) lo(m0), two short tables instead of one complex exponential per frequency,
  arrival and ear; for a head with a separable transfer (spherical: 1 and G(f); none) and the
  crossover weights w_b(f), spec(f) = sum_jb basis_j(f) w_b(f) sum_k c_kjb hi_k(m1) lo_k(m0), and
  the sum over arrivals is a small matrix product per (j, b); measured heads take (2, K, F) responses;
* per heading, tail: the (2, 2B) band gains times the cached matrix (sector powers cached per heading);
* the RIR is convolved with the sound in float32, both ears as one complex signal (one FFT each
  way, torch's MKL FFT: :mod:`mjav.sensors.fft`), the sound's spectrum cached.

What remains per heading is mostly FFT work (the 1 s x 1 s convolution and the STFT). Caching the
tail already convolved with the sound would remove the convolution's tail share, but costs 2B = 12
long convolutions per pair against one per heading; on measured trajectories a pair gets 2.4
(random actions) or 5.4 (forward-biased) new heading bins, so it costs about as much as it saves.
"""
from __future__ import annotations

from collections import OrderedDict
from typing import NamedTuple

import numpy as np
from scipy import fft as sfft

from mjav.acoustics.render import BinauralRenderer
from mjav.acoustics.response import AcousticBake, LateTail
from mjav.sensors import fft as fast_fft
from mjav.sensors.fft import fast_length


class PairTerms(NamedTuple):
    """What a (source, receiver) pair's RIR needs that does not depend on heading."""

    n: int  # RIR length, samples
    nf: int  # FFT size of the early part (0: no early arrival fits)
    delay: np.ndarray  # (K,) path delays of the kept arrivals, s
    direction: np.ndarray  # (K, 3) world directions of arrival
    band_amp: np.ndarray  # (K, B) band amplitudes sqrt(4 pi E_b)
    tail: np.ndarray | None  # (2B, n) float32: c1 env noise0 per band, then c2 env noise1; None: no tail
    late: LateTail  # its sector histogram gives the ears' band gains


PHASE_BLOCK = 64  # f = (PHASE_BLOCK m1 + m0) df: phases factorise into (M1,) x (PHASE_BLOCK,) tables


def _cis(cycles: np.ndarray) -> np.ndarray:
    """exp(-2 pi i cycles) as complex64; whole cycles are removed in float64 first, so the float32
    cosine and sine (much faster than float64 ones) only see angles in [0, 2 pi): error ~1e-7."""
    angle = (2 * np.pi * (cycles - np.floor(cycles))).astype(np.float32)
    out = np.empty(cycles.shape, np.complex64)
    out.real = np.cos(angle)
    out.imag = -np.sin(angle)
    return out


def phase_tables(t: np.ndarray, df: float, num: int) -> tuple[np.ndarray, np.ndarray]:
    """Factors of exp(-2 pi i t f) at f = m df, m < ``num``, for delays ``t`` (...).

    With m = PHASE_BLOCK m1 + m0 the phase is hi[..., m1] * lo[..., m0]: hi (..., M1) and
    lo (..., PHASE_BLOCK) complex64, M1 PHASE_BLOCK >= num.
    """
    cycles = np.asarray(t, np.float64)[..., None] * df
    return (_cis(cycles * (PHASE_BLOCK * np.arange(-(-num // PHASE_BLOCK)))),
            _cis(cycles * np.arange(PHASE_BLOCK)))


def delay_phasors(t: np.ndarray, df: float, num: int) -> np.ndarray:
    """exp(-2 pi i t f) at f = m df, m < ``num``, for delays ``t`` (...): (..., num) complex64."""
    hi, lo = phase_tables(t, df, num)
    return (hi[..., :, None] * lo[..., None, :]).reshape(*hi.shape[:-1], -1)[..., :num]


# OpenBLAS runs a product on one thread up to M N K = 4 x 65536 and splits bigger ones over all
# cores; with one environment worker per core that oversubscribes, and one such product was
# measured at 10-20 ms instead of 0.1 ms. Products here are cut into gemms below the limit.
BLAS_ONE_THREAD_MNK = 4 * 65536


def matmul_one_thread(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a @ b for stacks (E, M, K) x (E, K, N), as gemms small enough to stay on one BLAS thread."""
    e, m, k = a.shape
    n = b.shape[-1]
    rows = max(1, BLAS_ONE_THREAD_MNK // (k * n))
    if rows >= m:
        return a @ b  # numpy runs a stack as one gemm per matrix
    whole = m // rows * rows
    out = np.empty((e, m, n), np.result_type(a, b))
    out[:, :whole] = (a[:, :whole].reshape(e, -1, rows, k) @ b[:, None]).reshape(e, whole, n)
    out[:, whole:] = a[:, whole:] @ b
    return out


class PairRenderer:
    """Binaural RIRs and 1 s signals of a bake's pairs, reference physics, per-pair terms LRU-cached."""

    def __init__(self, renderer: BinauralRenderer, bake: AcousticBake, max_pairs: int = 16,
                 signal_length: int = 16000) -> None:
        if max_pairs < 1:
            raise ValueError(f"PairRenderer: max_pairs must be >= 1, got {max_pairs}")
        self.renderer = renderer
        self.bake = bake
        self.max_pairs = int(max_pairs)
        self.signal_length = int(signal_length)
        self._pairs: OrderedDict[tuple[int, int], PairTerms] = OrderedDict()
        self._sound_fft: OrderedDict[tuple[str, int], np.ndarray] = OrderedDict()  # a few sounds x RIR lengths
        self._separable = hasattr(renderer.head, "transfer_coefficients")
        self._early_basis: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # nf -> head basis, crossover weights
        # the band noises as float32 (2B, steps, hold), zero-padded to whole envelope steps
        noise = renderer.noise.reshape(-1, renderer.noise.shape[-1])
        hold = renderer.hold
        padded = np.zeros((len(noise), -(-noise.shape[1] // hold) * hold), np.float32)
        padded[:, :noise.shape[1]] = noise
        self._noise = padded.reshape(len(noise), -1, hold)
        self._sector_power: OrderedDict[float, np.ndarray] = OrderedDict()  # per heading (bins repeat)

    # ------------------------------------------------------------------ per pair
    def pair(self, source: int, receiver: int) -> PairTerms:
        """The heading-independent terms of a pair (computed on first use, LRU-cached)."""
        key = (int(source), int(receiver))
        terms = self._pairs.get(key)
        if terms is None:
            terms = self._prepare(*key)
            self._pairs[key] = terms
            if len(self._pairs) > self.max_pairs:
                self._pairs.popitem(last=False)
        else:
            self._pairs.move_to_end(key)
        return terms

    def _prepare(self, source: int, receiver: int) -> PairTerms:
        rend = self.renderer
        arrivals, late = self.bake.arrivals(source, receiver), self.bake.late(source, receiver)
        n = rend.length_for(arrivals, late)
        keep, nf = rend.early_grid(arrivals, n)
        tail = None
        if np.any(late.energy > 0):
            # rows: c1 env noise0 per band, then c2 env noise1; the envelope is held per step, so
            # it multiplies the noise viewed as (2B, steps, hold) without being repeated
            steps = rend.tail_envelope_steps(late, n)  # (B, steps)
            env = np.concatenate([rend.mix[0][:, None] * steps, rend.mix[1][:, None] * steps]).astype(np.float32)
            tail = (env[:, :, None] * self._noise[:, :steps.shape[1]]).reshape(len(env), -1)[:, :n]
        return PairTerms(n, nf, arrivals.delay[keep], arrivals.direction[keep],
                         rend.band_amplitude(arrivals.energy[keep]), tail, late)

    # ------------------------------------------------------------------ per heading
    def _early(self, p: PairTerms, heading: float) -> np.ndarray:
        """(2, early_span(n, nf)) float32 early part, as BinauralRenderer.early computes it."""
        rend, head = self.renderer, self.renderer.head
        freqs, weights = rend.early_weights(p.nf)
        m = rend.early_span(p.n, p.nf)
        f = len(freqs)
        if not self._separable:  # e.g. measured HRTFs: (2, K, F) responses
            shadow, ear_delay = head.transfer(p.direction, heading, freqs)
            amp = matmul_one_thread(p.band_amp[None], weights[None])[0].astype(np.float32)
            phase = delay_phasors(p.delay[None] + ear_delay, freqs[1], f) * amp
            spec = np.einsum("ekf,ekf->ef", shadow.astype(np.complex64), phase)
            return sfft.irfft(spec, p.nf)[:, :m]
        # spec[e](f) = sum_jb basis_j(f) w_b(f) sum_k coef[e,k,j] A[k,b] hi[e,k](m1) lo[e,k](m0), f = 64 m1 + m0:
        # for each (j, b) the sum over arrivals is a (M1, K) x (K, 64) complex matrix product, done as a
        # real float32 one ([re, im] x [[re, im], [-im, re]]) with the output columns interleaved so
        # that its result already is the complex64 array
        coef, ear_delay = head.transfer_coefficients(p.direction, heading)  # (2, K, J), (2, K)
        hi, lo = phase_tables(p.delay[None] + ear_delay, freqs[1], f)  # (2, K, M1), (2, K, 64)
        k, m1 = hi.shape[1:]
        c = (coef[..., :, None] * p.band_amp[None, :, None, :]).reshape(2, k, -1).transpose(0, 2, 1)  # (2, JB, K)
        q = c.shape[1]
        lhs = np.empty((2, q, m1, 2 * k), np.float32)
        np.multiply(c[:, :, None], hi.real.transpose(0, 2, 1)[:, None], out=lhs[..., :k])
        np.multiply(c[:, :, None], hi.imag.transpose(0, 2, 1)[:, None], out=lhs[..., k:])
        rhs = np.empty((2, 2 * k, PHASE_BLOCK, 2), np.float32)
        rhs[:, :k, :, 0], rhs[:, :k, :, 1], rhs[:, k:, :, 0], rhs[:, k:, :, 1] = lo.real, lo.imag, -lo.imag, lo.real
        terms = matmul_one_thread(lhs.reshape(2, q * m1, 2 * k), rhs.reshape(2, 2 * k, -1))
        terms = terms.reshape(2, q, -1)[..., :2 * f]
        basis, weights2 = self._basis(p.nf, freqs, weights)
        nb = weights2.shape[0]
        banded = np.einsum("bf,ejbf->ejf", weights2, terms.reshape(2, -1, nb, 2 * f))  # sum over bands, real weights
        spec = np.einsum("jf,ejf->ef", basis, np.ascontiguousarray(banded).view(np.complex64))
        return sfft.irfft(spec, p.nf)[:, :m]

    def _basis(self, nf: int, freqs: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The head's transfer basis (J, F) complex64 and the crossover weights interleaved (B, 2F) float32."""
        out = self._early_basis.get(nf)
        if out is None:
            out = (self.renderer.head.transfer_basis(freqs).astype(np.complex64),
                   np.repeat(weights, 2, axis=-1).astype(np.float32))
            self._early_basis[nf] = out
        return out

    def _sector_powers(self, heading: float) -> np.ndarray:
        power = self._sector_power.get(heading)
        if power is None:
            rend = self.renderer
            power = rend.head.band_power(rend.sector_dirs, heading, rend.bands)
            self._sector_power[heading] = power
            if len(self._sector_power) > 1024:
                self._sector_power.popitem(last=False)
        return power

    def rir(self, source: int, receiver: int, heading: float) -> np.ndarray:
        """(2, n) float32 binaural RIR for a listener facing ``heading`` (rad)."""
        p = self.pair(source, receiver)
        if p.tail is not None:
            g = self.renderer.tail_gain(p.late, heading, self._sector_powers(heading))  # (2, B)
            mix = np.concatenate([g, g * np.array([[1.0], [-1.0]])], 1).astype(np.float32)  # (2, 2B)
            h = matmul_one_thread(mix[None], p.tail[None])[0]
        else:
            h = np.zeros((2, p.n), np.float32)
        if p.nf:
            e = self._early(p, heading)
            h[:, :e.shape[1]] += e
        return h

    def signal(self, sound_key: str, sound: np.ndarray, source: int, receiver: int, heading: float) -> np.ndarray:
        """(2, signal_length) float32: ``sound`` convolved with the pair's RIR, the first signal_length samples."""
        h = self.rir(source, receiver, heading)
        # the two ears as the real and imaginary part of one complex signal: one complex FFT each
        # way (the sound's spectrum is real-signal Hermitian, so the parts stay separate), faster
        # than two real FFTs of this length
        n = fast_length(self.signal_length + h.shape[1] - 1)
        z = np.zeros(n, np.complex64)
        z.real[:h.shape[1]] = h[0]
        z.imag[:h.shape[1]] = h[1]
        spec = fast_fft.fft(z)
        spec *= self._sound_spectrum(sound_key, sound, n)
        y = fast_fft.ifft(spec)[:self.signal_length]
        return np.stack([y.real, y.imag])

    def _sound_spectrum(self, sound_key: str, sound: np.ndarray, n: int) -> np.ndarray:
        key = (sound_key, n)
        spec = self._sound_fft.get(key)
        if spec is None:
            spec = sfft.fft(np.asarray(sound, np.float64), n).astype(np.complex64)
            self._sound_fft[key] = spec
            if len(self._sound_fft) > 64:  # many array sounds: keep the memory bounded
                self._sound_fft.popitem(last=False)
        return spec
