"""Validation and benchmark numbers for docs/acoustics.md.

    python scripts/validate_acoustics.py            # shoebox vs theory and pyroomacoustics, head cues, audio cost
    python scripts/validate_acoustics.py --bake apartment_0 --spacing 0.36   # + a full bake, timed

Needs pyroomacoustics (a test dependency) for the reference room. A script, not part of ``mjav.acoustics``:
it also renders with the binaural sensor (``mjav.sensors``), a layer above the acoustics.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # run from a checkout without installing

from mjav.acoustics.bake import AcousticParams, bake  # noqa: E402
from mjav.acoustics.materials import DEFAULT_TABLE, MaterialTable, air_energy_coefficient  # noqa: E402
from mjav.acoustics.points import scene_points  # noqa: E402
from mjav.acoustics.rooms import shoebox  # noqa: E402

FS, C = 16000, 343.0


def eyring(dims, alpha: float) -> np.ndarray:
    """Eyring RT60 per band with the air term."""
    lx, ly, lz = dims
    v, s = lx * ly * lz, 2 * (lx * ly + lx * lz + ly * lz)
    return 24 * np.log(10) * v / (C * (-s * np.log(1 - alpha) + 4 * air_energy_coefficient() * v))


def shoebox_report(dims=(6.0, 4.0, 3.0), alpha: float = 0.2, scattering: float = 0.1) -> None:
    """Direct delay and RT60 of a shoebox against pyroomacoustics and Eyring."""
    import pyroomacoustics as pra

    src = np.array([1.5, 1.2, 1.2])
    rec = np.array([[4.2, 2.9, 1.6], [3.0, 2.3, 1.5], [5.0, 1.0, 1.4]])
    t0 = time.perf_counter()
    b = bake(shoebox(dims), src[None], rec, progress=False, num_workers=1, use_cache=False,
             materials=MaterialTable.uniform(DEFAULT_TABLE.names, alpha, scattering))
    print(f"shoebox {dims} alpha={alpha} s={scattering}: bake {time.perf_counter() - t0:.2f} s (default params)")
    ours = np.array([b.rt60(0, r) for r in range(len(rec))])
    ref = eyring(dims, alpha)
    pra_rt, pra_delay = [], []
    for r in rec:
        room = pra.ShoeBox(list(dims), fs=FS, materials=pra.Material(alpha), max_order=30, air_absorption=False)
        room.add_source(src)
        room.add_microphone(r)
        room.compute_rir()
        pra_rt.append(pra.experimental.measure_rt60(room.rir[0][0], fs=FS, decay_db=30))
        direct = pra.ShoeBox(list(dims), fs=FS, materials=pra.Material(alpha), max_order=0, air_absorption=False)
        direct.add_source(src)
        direct.add_microphone(r)
        direct.compute_rir()
        pra_delay.append(np.argmax(np.abs(direct.rir[0][0])) - pra.constants.get("frac_delay_length") // 2)
    for i in range(len(rec)):
        d = b.arrivals(0, i).delay[0] * FS
        print(f"  receiver {i}: direct delay ours {d:.2f} samples, pyroomacoustics {pra_delay[i]}, "
              f"exact {np.linalg.norm(src - rec[i]) / C * FS:.2f}")
    print("  RT60 (T30) per band 125..4k Hz:")
    print("    ours (mean of receivers):", np.round(ours.mean(0), 3))
    print("    Eyring (+ air):          ", np.round(ref, 3))
    print(f"    pyroomacoustics ISM order 30 (mean, broadband): {np.mean(pra_rt):.3f}")
    print("    error vs Eyring (%):      ", np.round(100 * (ours.mean(0) / ref - 1), 1))
    print(f"    error vs pyroomacoustics at 1 kHz: {100 * (ours.mean(0)[3] / np.mean(pra_rt) - 1):.1f} %")


def head_report() -> None:
    """ITD and ILD of a free-field source at 90 deg against the head model's reference values."""
    from mjav.sensors.audio import BinauralAudio
    from mjav.sensors.head import SphericalHead

    table = MaterialTable.uniform(DEFAULT_TABLE.names, 1.0, 0.0)
    b = bake(shoebox((6.0, 6.0, 3.0)), np.array([[3.0, 4.0, 1.5]]), np.array([[3.0, 2.0, 1.5]]),
             AcousticParams(search_rays=2000, tail_rays=500), progress=False, materials=table, num_workers=1,
             use_cache=False)
    h = BinauralAudio(b).rir(0, 0, 0.0)
    lags = np.arange(-30, 31)
    n = h.shape[1]
    xc = np.array([np.dot(h[0][max(0, -k):n - max(0, k)], h[1][max(0, k):n - max(0, -k)]) for k in lags])
    i = int(np.argmax(xc))
    itd = lags[i] + 0.5 * (xc[i - 1] - xc[i + 1]) / (xc[i - 1] - 2 * xc[i] + xc[i + 1])
    ild = 10 * np.log10(np.sum(h[0] ** 2) / np.sum(h[1] ** 2))
    head = SphericalHead()
    f = np.fft.rfftfreq(h.shape[1], 1 / FS)
    w = np.full(len(f), 2.0)
    w[[0, -1]] = 1
    hs = np.abs(head.shadow(np.array([0.0, np.pi]), f)) ** 2
    ild_ref = 10 * np.log10(np.sum(w * hs[0]) / np.sum(w * hs[1]))
    print(f"head at 90 deg: ITD {itd:.2f} samples (Woodworth {head.woodworth_itd(np.pi / 2) * FS:.2f}), "
          f"ILD {ild:.2f} dB (Brown-Duda analytic {ild_ref:.2f})")


def audio_cost_report(n: int = 200) -> None:
    """Median per-observation cost of the spectrogram sensor, cold (render) and warm (cache hit)."""
    from mjav.sensors.audio import BinauralAudio

    dims = (8.0, 6.0, 2.7)
    rec = np.stack(np.meshgrid(np.arange(0.5, 8, 0.5), np.arange(0.5, 6, 0.5), [1.5]), -1).reshape(-1, 3)
    b = bake(shoebox(dims), np.array([[2.0, 2.0, 1.0]]), rec, progress=False, num_workers=1, use_cache=False,
             materials=MaterialTable.uniform(DEFAULT_TABLE.names, 0.2, 0.2))
    audio = BinauralAudio(b, cache_size=4 * n)
    rng = np.random.default_rng(0)
    poses = [(rec[rng.integers(len(rec))][:2], rng.uniform(-np.pi, np.pi)) for _ in range(n)]
    cold, warm = [], []
    for xy, h in poses:
        t = time.perf_counter()
        audio.spectrogram(0, xy, h)
        cold.append(time.perf_counter() - t)
    for xy, h in poses:
        t = time.perf_counter()
        audio.spectrogram(0, xy, h)
        warm.append(time.perf_counter() - t)
    print(f"spectrogram cost over {n} poses: cold median {1e3 * np.median(cold):.2f} ms, "
          f"warm median {1e3 * np.median(warm):.3f} ms")


def bake_report(name: str, spacing: float, workers: int) -> None:
    """Time one full bake of a catalog scene (in a fresh cache folder) and report its size."""
    from mjav.scenes.catalog import load_scene

    scene = load_scene(name)
    src, rec = scene_points(scene, spacing)
    os.environ["MJAV_CACHE"] = tempfile.mkdtemp(prefix="mjav-bake-bench-")
    t0 = time.perf_counter()
    b = bake(scene, src, rec, num_workers=workers)
    wall = time.perf_counter() - t0
    size = sum(f.stat().st_size for f in b.path.glob("*.npz")) / 2**20  # one file per source
    per_source = [b.source_arrays(s) for s in range(b.num_sources)]
    arrivals = sum(int(a["offsets"][-1]) for a in per_source)
    visible = np.mean([a["direct_visible"].mean() for a in per_source])
    tau = np.concatenate([a["late_tau"] for a in per_source])  # (S * R, bands)
    lo, hi = scene.bounds
    print(f"bake {name} ({(hi[0] - lo[0]) * (hi[1] - lo[1]):.0f} m2 bounds, {len(scene.faces)} faces): "
          f"{len(src)} sources x {len(rec)} receivers in {wall:.1f} s wall with {workers} workers, "
          f"cache {size:.2f} MiB")
    print(f"  arrivals per pair {arrivals / (len(src) * len(rec)):.1f}, "
          f"direct visible {100 * visible:.0f}% of pairs, "
          f"median tail RT60 per band {np.round(np.median(tau, 0) * 6 * np.log(10), 2)}")


def main(argv: list[str] | None = None) -> None:
    """Print the validation numbers (and optionally a timed bake)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bake", help="also time a full bake of this catalog scene")
    ap.add_argument("--spacing", type=float, default=0.5)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args(argv)
    shoebox_report()
    head_report()
    audio_cost_report()
    if args.bake:
        bake_report(args.bake, args.spacing, args.workers)


if __name__ == "__main__":
    main()
