"""Where an environment's episodes come from: sampled on the fly, or a fixed, saved set."""
from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence

import numpy as np

from mjav.cache import content_hash, read_cache
from mjav.paths import cache_dir
from mjav.scenes.episodes import EPISODES_VERSION, Episode, load_episodes, save_episodes


class RandomEpisodes:
    """Endless episodes: a scene drawn uniformly, then an episode sampled in it (seeded)."""

    def __init__(self, scenes: Sequence[str], bundle_for, seed: int) -> None:
        self.scenes = list(scenes)
        self._bundle_for = bundle_for
        self._rng = np.random.default_rng(seed)
        self._seed = seed
        self._count = 0

    def __call__(self) -> Episode:
        scene = self.scenes[int(self._rng.integers(len(self.scenes)))] if len(self.scenes) > 1 else self.scenes[0]
        episode = self._bundle_for(scene).sampler.sample(self._rng, f"{scene}:{self._seed}:{self._count}")
        self._count += 1
        return episode


class FixedEpisodes:
    """A fixed, reproducible episode list (saved as JSON in the cache), visited in order.

    Environment ``offset`` of ``stride`` environments visits episodes offset, offset + stride, ...
    so N evaluation workers cover the set exactly once between them.
    """

    def __init__(self, episodes: Sequence[Episode], offset: int = 0, stride: int = 1) -> None:
        if not episodes:
            raise ValueError("an empty episode set")
        self.episodes = list(episodes)
        self._index = offset
        self._stride = stride

    def __call__(self) -> Episode:
        episode = self.episodes[self._index % len(self.episodes)]
        self._index += self._stride
        return episode


def fixed_episode_set(scenes: Sequence[str], bundle_for, num_episodes: int, seed: int,
                      path: str | Path | None = None) -> list[Episode]:
    """``num_episodes`` episodes spread evenly over ``scenes``, interleaved, cached as JSON."""
    if path is not None and Path(path).exists():
        return load_episodes(path)[:num_episodes]
    bundles = [bundle_for(s) for s in scenes]
    key = content_hash([b.scene.digest for b in bundles], num_episodes, seed, EPISODES_VERSION,
                       [vars(b.sampler.params) for b in bundles])
    cached = Path(path) if path is not None else cache_dir("episodes") / f"{key}.json"
    episodes = read_cache(cached, lambda p: load_episodes(p, verify=True), what="episode cache")
    if episodes is not None:
        return episodes
    per_scene = math.ceil(num_episodes / len(scenes))
    lists = [b.sampler.sample_many(per_scene, seed * 1000 + i) for i, b in enumerate(bundles)]
    interleaved = [ep for group in zip(*lists) for ep in group][:num_episodes]
    save_episodes(cached, interleaved)
    return interleaved
