"""Regenerate the shipped val and test episode sets (assets/episodes/<split>.json.gz) from the catalog.

    python scripts/make_episode_sets.py            # both splits, 1000 episodes each (a few seconds)
    python scripts/make_episode_sets.py --check    # only verify the shipped files against the scenes

Run it after any change to the scene generator, the navigation grid or the episode sampler (the
loader then calls the files stale). Deterministic: the same code writes byte-identical files. Each
file holds 1000 episodes balanced over the split's 3 scenes (334 / 333 / 333, interleaved, so any
first k are balanced too), sampled exactly as a fixed set was sampled before it was shipped.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # run from a checkout without installing

from mjav.scenes.catalog import scene_names  # noqa: E402
from mjav.scenes.episode_sets import (SHIPPED_EPISODES, SHIPPED_SPLITS, check_episode_set,  # noqa: E402
                                      episode_set_header, read_episode_set, sample_fixed_set, shipped_set_path,
                                      split_seed, write_episode_set)
from mjav.scenes.generator import GENERATOR_VERSION  # noqa: E402
from mjav.suite.physics import scene_bundle  # noqa: E402


def make_split(split: str, num_episodes: int = SHIPPED_EPISODES, out: Path | None = None) -> Path:
    """Sample and write the shipped set of ``split``; returns the file written."""
    names = scene_names(split)
    bundles = [scene_bundle(n) for n in names]
    seed = split_seed(split)
    episodes = sample_fixed_set(names, [b.sampler for b in bundles], num_episodes, seed)
    path = out or shipped_set_path(split)
    write_episode_set(path, episode_set_header(split, bundles, seed, GENERATOR_VERSION), episodes)
    header, read = read_episode_set(path)  # what every machine will read, checked as it will be
    check_episode_set(path, header, read, scene_bundle, GENERATOR_VERSION)
    return path


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--splits", nargs="+", default=list(SHIPPED_SPLITS), choices=SHIPPED_SPLITS)
    p.add_argument("--episodes", type=int, default=SHIPPED_EPISODES, help="episodes per split (default 1000)")
    p.add_argument("--check", action="store_true", help="only check the shipped files against the scenes")
    args = p.parse_args(argv)
    for split in args.splits:
        t0 = time.perf_counter()
        if args.check:
            path = shipped_set_path(split)
            header, episodes = read_episode_set(path)
            check_episode_set(path, header, episodes, scene_bundle, GENERATOR_VERSION)
            print(f"{path}: {len(episodes)} episodes fit the scenes ({time.perf_counter() - t0:.1f} s)")
        else:
            path = make_split(split, args.episodes)
            print(f"wrote {path} ({path.stat().st_size / 1024:.0f} KiB, {time.perf_counter() - t0:.1f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
