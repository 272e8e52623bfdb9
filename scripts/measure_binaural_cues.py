"""Measure how furnished the catalog rooms sound: RT60 per room and the binaural cues of turning.

For each scene: one source per room (1.0 m up, near the room centre) and receivers (ears, 1.5 m up)
on the 0.5 m navigable lattice of the same room, baked with the default parameters. Then:

* RT60 per room: median over its (source, receiver) pairs of the T30 fit, per octave band; the
  figure quoted is the mean of the 500 Hz and 1 kHz bands.
* Turning in place: for each pair 1.5-4 m apart, 36 headings in 10 degree steps. The broadband ILD
  (left minus right RMS level of the telephone signal, dB) is correlated (Pearson, all pairs pooled)
  with the side of the source, sin(azimuth of the source relative to the heading) (+1 = left).
  A 10 degree turn "barely changes the spectrogram" when the mean absolute change of the log
  spectrogram is below 2% of its mean value.

Runs against whatever mjav is on the path, so the same script measures the old generator:
    PYTHONPATH=/tmp/v1 MJAV_CACHE=/tmp/old python scripts/measure_binaural_cues.py --scenes room_0
Prints one JSON line per scene.
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np


def room_points(scene, grid, spacing: float = 0.5):
    """Per room: a source near its centre and the lattice receivers inside it (rooms from the layout)."""
    rooms = scene.meta.get("layout", {}).get("rooms", [])
    lattice = grid.sample_points(spacing)
    out = []
    for room in rooms:
        x0, y0, x1, y1 = room["rect"]
        inside = lattice[(lattice[:, 0] > x0) & (lattice[:, 0] < x1) & (lattice[:, 1] > y0) & (lattice[:, 1] < y1)]
        if len(inside) < 3:
            continue
        centre = np.array([(x0 + x1) / 2, (y0 + y1) / 2])
        src = inside[np.argmin(np.linalg.norm(inside - centre, axis=1))]
        rec = inside[np.linalg.norm(inside - src, axis=1) > 0.9]
        if len(rec):
            out.append((room, src, rec))
    return out


def measure(name: str, workers: int, ild_pairs: int) -> dict:
    from mjav.acoustics.bake import AcousticParams, bake
    from mjav.scenes.catalog import load_scene
    from mjav.scenes.navgrid import NavGrid
    from mjav.sensors.audio import BinauralAudio

    scene = load_scene(name)
    grid = NavGrid.build(scene)
    params = AcousticParams()
    per_room = room_points(scene, grid)
    src = np.array([[*p[1], params.source_height] for p in per_room])
    rec_xy = np.concatenate([p[2] for p in per_room])
    owner = np.concatenate([np.full(len(p[2]), i) for i, p in enumerate(per_room)])
    rec = np.c_[rec_xy, np.full(len(rec_xy), params.ear_height)]
    t0 = time.perf_counter()
    result = bake(scene, src, rec, params, progress=False, num_workers=workers)
    bake_s = time.perf_counter() - t0
    bands = list(result.bands)
    i500, i1k = bands.index(500.0), bands.index(1000.0)
    rooms = []
    for s, (room, _, _) in enumerate(per_room):
        rts = np.array([result.rt60(s, r) for r in np.flatnonzero(owner == s)])
        med = np.nanmedian(rts, axis=0)
        rooms.append({"type": room["type"], "rt60_500_1k": round(float((med[i500] + med[i1k]) / 2), 3),
                      "rt60_bands": [round(float(v), 3) for v in med]})
    audio = BinauralAudio(result, "telephone", heading_bin_deg=2.0)
    rng = np.random.default_rng(0)
    ild, side, changes = [], [], []
    for s in range(len(per_room)):
        cand = np.flatnonzero((owner == s) & (np.linalg.norm(rec_xy - src[s, :2], axis=1) > 1.5)
                              & (np.linalg.norm(rec_xy - src[s, :2], axis=1) < 4.0))
        for r in rng.permutation(cand)[:ild_pairs]:
            az = np.arctan2(*(src[s, 1::-1] - rec_xy[r, 1::-1]))  # atan2(dy, dx)
            prev = None
            for h in np.deg2rad(np.arange(0, 361, 10)):
                left, right = audio.loudness(s, rec_xy[r], h)
                spec = np.asarray(audio.spectrogram(s, rec_xy[r], h))
                if h < 2 * np.pi - 1e-9:
                    ild.append(left - right)
                    side.append(np.sin(az - h))
                if prev is not None:
                    changes.append(float(np.mean(np.abs(spec - prev)) / np.mean(np.abs(prev))))
                prev = spec
    changes_arr = np.array(changes)
    rt = [r["rt60_500_1k"] for r in rooms]
    return {"scene": name, "triangles": int(len(scene.faces)), "sources": len(src), "receivers": len(rec),
            "bake_s": round(bake_s, 1), "rt60_500_1k_median": round(float(np.median(rt)), 3),
            "rt60_500_1k_range": [round(float(min(rt)), 3), round(float(max(rt)), 3)], "rooms": rooms,
            "ild_side_corr": round(float(np.corrcoef(ild, side)[0, 1]), 3), "ild_turns": len(ild),
            "spec_change_median": round(float(np.median(changes_arr)), 4),
            "small_turns_per_36": round(float(np.mean(changes_arr < 0.02) * 36), 2)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenes", nargs="+", default=["room_0"])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--ild-pairs", type=int, default=2, help="receivers per room source for the turning test")
    args = ap.parse_args()
    for name in args.scenes:
        print(json.dumps(measure(name, args.workers, args.ild_pairs)), flush=True)


if __name__ == "__main__":
    main()
