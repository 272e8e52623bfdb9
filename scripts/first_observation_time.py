"""How long a user waits for the first audio observation in a scene whose acoustics nobody baked.

    python scripts/first_observation_time.py                      # apartment_2, 3 repeats
    python scripts/first_observation_time.py --scene room_0 --repeats 5

Each repeat starts from an empty acoustics cache (the scene build and navigation grid stay cached, as
they do for a user who opened the scene before) and times, in a fresh process, ``suite.load`` of the
audio-only task and its first ``reset``: the sensor bakes the episode's one source when it first
hears it. The same repeat then times the whole-scene bake the sensor did before (every goal candidate
over 2 worker processes, ``scene_acoustics(..., ahead=None)``), so the ratio compares within one run.
Prints the median of each and their ratio (BENCHMARKS.md quotes it).
"""
from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

LAZY = """
import time
t0 = time.perf_counter()
from mjav import suite
env = suite.load("apartment", "audiopointgoal_blind", task_kwargs={"scene": SCENE, "split": SPLIT})
obs = env.reset().observation["spectrogram"]
assert obs.shape == (65, 26, 2) and obs.max() > 0
print(time.perf_counter() - t0)
"""

WARM = """
from mjav.suite.physics import scene_bundle
scene_bundle(SCENE)
print(0)
"""

FULL = """
import time
from mjav.acoustics.points import scene_acoustics
from mjav.suite.physics import scene_bundle
bundle = scene_bundle(SCENE)
t0 = time.perf_counter()
scene_acoustics(bundle, 0.5, progress=False, ahead=None)
print(time.perf_counter() - t0)
"""


def _timed(code: str, scene: str, cache: Path) -> float:
    env = dict(os.environ, MJAV_CACHE=str(cache))
    from mjav.scenes.catalog import load_scene

    split = load_scene(scene).split  # a random episode of the scene's own split (a test scene: fixed ones)
    code = code.replace("SCENE", repr(scene)).replace("SPLIT", repr(split))
    out = subprocess.run([sys.executable, "-c", code], env=env, check=True,
                         capture_output=True, text=True).stdout
    return float(out.split()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scene", default="apartment_2")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    lazy, full = [], []
    with tempfile.TemporaryDirectory() as tmp:
        cache = Path(tmp)
        _timed(WARM, args.scene, cache)  # the scene build and its navigation grid, cached before any timing
        for _ in range(args.repeats):
            shutil.rmtree(cache / "acoustics", ignore_errors=True)
            lazy.append(_timed(LAZY, args.scene, cache))
            shutil.rmtree(cache / "acoustics", ignore_errors=True)
            full.append(_timed(FULL, args.scene, cache))
            print(f"first observation {lazy[-1]:.1f} s, whole-scene bake {full[-1]:.1f} s", flush=True)
    a, b = statistics.median(lazy), statistics.median(full)
    print(f"{args.scene}: first audio observation {a:.1f} s (median of {args.repeats}); "
          f"whole-scene bake {b:.1f} s; ratio {b / a:.1f}x")


if __name__ == "__main__":
    main()
