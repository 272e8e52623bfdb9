"""FFTs of the audio hot path, numpy in and out, computed by torch.fft.

torch's CPU FFT (Intel MKL in the x86 wheels, pocketfft elsewhere) was measured 3-4x faster than
scipy's pocketfft on this 2-core machine for the two transforms an audio observation needs: a
32000-point complex FFT 0.16 ms against 0.67 ms, and the STFT's (2, 104, 512) real FFT 0.11 ms
against 0.37 ms (``torch.stft`` frames, windows and transforms in one call). Arrays cross by
``torch.from_numpy`` / ``.numpy()`` without copies; elementwise work stays in numpy, which is
faster than torch's for these small arrays.

MKL is slow on lengths with a large power of two on one thread (32768 points: 1.2 ms, 25600:
0.9 ms, 32000: 0.17 ms), so :func:`fast_length` picks 5-smooth lengths with at most 2^9.

torch's FFTs use its intra-op threads. In a child process (an env worker of ``MjavVecEnv``, of
``mjav.bench`` or of any other vectorizer: one per core) torch is set to one thread before the first
transform: two workers with two OpenMP threads each made the spectrogram 23 ms instead of 1 ms.
"""
from __future__ import annotations

import multiprocessing as mp
from functools import lru_cache

import numpy as np
import torch

MAX_TWOS = 9  # 2-adic exponent limit of fast_length (2^10 and up measured 5-8x slower)


@lru_cache(maxsize=256)
def fast_length(n: int) -> int:
    """The smallest 5-smooth length >= ``n`` whose power of two is at most 2^MAX_TWOS."""
    if n < 1:
        raise ValueError(f"fast_length: n must be >= 1, got {n}")
    best = None
    p5 = 1
    while best is None or p5 < best:
        p35 = p5
        while best is None or p35 < best:
            m, twos = p35, 0
            while m < n and twos < MAX_TWOS:
                m, twos = 2 * m, twos + 1
            if m >= n and (best is None or m < best):
                best = m
            p35 *= 3
        p5 *= 5
    return best


_threads_checked = False


def _single_threaded_in_workers() -> None:
    global _threads_checked
    if not _threads_checked:
        if mp.parent_process() is not None and torch.get_num_threads() > 1:
            torch.set_num_threads(1)
        _threads_checked = True


def fft(x: np.ndarray) -> np.ndarray:
    """Complex FFT over the last axis (complex64 in, complex64 out)."""
    _single_threaded_in_workers()
    return torch.fft.fft(torch.from_numpy(np.ascontiguousarray(x))).numpy()


def ifft(x: np.ndarray) -> np.ndarray:
    """Inverse complex FFT over the last axis (complex64 in, complex64 out)."""
    _single_threaded_in_workers()
    return torch.fft.ifft(torch.from_numpy(np.ascontiguousarray(x))).numpy()


@lru_cache(maxsize=8)
def _window_tensor(key: bytes) -> torch.Tensor:
    return torch.from_numpy(np.frombuffer(key, np.float32).copy())


def stft(x: np.ndarray, n_fft: int, hop: int, window: np.ndarray) -> np.ndarray:
    """Complex STFT (..., n_fft // 2 + 1, frames) of float32 signals (..., n), as librosa.stft(center=True):
    reflection padding by n_fft / 2, ``window`` (length <= n_fft) centred in each frame."""
    _single_threaded_in_workers()
    win = _window_tensor(np.asarray(window, np.float32).tobytes())
    return torch.stft(torch.from_numpy(x), n_fft, hop, len(window), win, center=True, pad_mode="reflect",
                      return_complex=True).numpy()
