"""Where an environment's episodes come from: sampled on the fly, or a fixed, saved set."""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from mjav.cache import content_hash, read_cache
from mjav.errors import EpisodeError
from mjav.paths import cache_dir
from mjav.scenes.episode_sets import (SHIPPED_SPLITS, check_episode_set, read_episode_set, sample_fixed_set,
                                      shipped_set_path)
from mjav.scenes.episodes import EPISODES_VERSION, Episode, EpisodeParams, load_episodes, save_episodes
from mjav.scenes.navgrid import NavGridParams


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
                      path: str | Path | None = None, split: str | None = None) -> list[Episode]:
    """``num_episodes`` episodes spread evenly over ``scenes``, interleaved.

    ``path`` (a user's set) is read as it is. The val and test splits, on their catalog scenes with
    the default sampling parameters, read the shipped set (``mjav.scenes.episode_sets``), checked
    against this machine's scenes; anything else is sampled here and cached as JSON.
    """
    if path is not None and Path(path).exists():
        return load_episodes(path)[:num_episodes]
    bundles = [bundle_for(s) for s in scenes]
    if path is None and _uses_shipped_set(split, scenes, bundles):
        return shipped_episode_set(split, bundle_for, num_episodes)
    key = content_hash([b.scene.digest for b in bundles], num_episodes, seed, EPISODES_VERSION,
                       [vars(b.sampler.params) for b in bundles])
    cached = Path(path) if path is not None else cache_dir("episodes") / f"{key}.json"
    episodes = read_cache(cached, lambda p: load_episodes(p, verify=True), what="episode cache")
    if episodes is not None:
        return episodes
    episodes = sample_fixed_set(scenes, [b.sampler for b in bundles], num_episodes, seed)
    save_episodes(cached, episodes)
    return episodes


def _uses_shipped_set(split: str | None, scenes: Sequence[str], bundles: Sequence) -> bool:
    """Whether the shipped set of ``split`` is the one asked for: its scenes, default parameters."""
    if split not in SHIPPED_SPLITS:
        return False
    from mjav.scenes.catalog import scene_names  # local: the catalog imports the generator

    return (sorted(scenes) == sorted(scene_names(split))
            and all(b.sampler.params == EpisodeParams() and b.navgrid.params == NavGridParams() for b in bundles))


_CHECKED: dict[tuple, list[Episode]] = {}  # (file, size, mtime, digests) -> its checked episodes


def shipped_episode_set(split: str, bundle_for, num_episodes: int) -> list[Episode]:
    """The first ``num_episodes`` of the shipped set of ``split``, checked against the scenes (once per process)."""
    from mjav.scenes.generator import GENERATOR_VERSION  # local: the generator is heavy to import

    path = shipped_set_path(split)
    stat = path.stat() if path.exists() else None
    key = (str(path), stat and stat.st_size, stat and stat.st_mtime_ns)
    if key not in _CHECKED:
        header, episodes = read_episode_set(path)
        check_episode_set(path, header, episodes, bundle_for, GENERATOR_VERSION)
        _CHECKED[key] = episodes
    episodes = _CHECKED[key]
    if num_episodes > len(episodes):
        raise EpisodeError(f"num_episodes={num_episodes} but the shipped {split} set {path} holds {len(episodes)}; "
                           f"ask for at most {len(episodes)} or pass your own set as episodes_path")
    return episodes[:num_episodes]
