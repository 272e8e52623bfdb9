"""The shipped val and test episode sets: made once from the catalog, read on every machine.

Sampling episodes depends on the navigation grid, which depends on how trimesh rasterises the
scene and on numpy's random streams; two machines with other library versions could draw other
episodes. So the evaluation splits' fixed sets are files in the package, Habitat-style gzipped JSON
(``assets/episodes/<split>.json.gz``): for each episode the scene, start pose, goal, geodesic
distance and id, and in the header the scene generator version and each scene's content digest.

``python scripts/make_episode_sets.py`` writes them (one command, deterministic, a few seconds).
Reading one checks it against the scenes this machine builds: a file made by another generator
version is *stale* (the message names the file and the command that regenerates it); every goal
must lie on a navigable cell at its candidate position and every stored geodesic distance must match
the one computed here within ``GEODESIC_TOLERANCE``; otherwise the message names the file and the
episode at fault.
"""
from __future__ import annotations

import gzip
import json
import math
import warnings
from dataclasses import asdict
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from mjav.errors import EpisodeError
from mjav.paths import ASSETS_DIR
from mjav.scenes.episodes import Episode

#: format tag and version of a shipped episode-set file
SET_FORMAT = "mjav-episode-set"
SET_VERSION = 1
#: the splits whose fixed episodes are shipped, and how many episodes each file holds
SHIPPED_SPLITS = ("val", "test")
SHIPPED_EPISODES = 1000
#: a stored geodesic distance may differ from this machine's by at most this much (m)
GEODESIC_TOLERANCE = 0.01
#: the command that regenerates the shipped files (run in the repository root)
REGENERATE = "python scripts/make_episode_sets.py"
#: seed of a split's fixed set (scene i of the split samples with seed * 1000 + i)
SPLIT_SEEDS = {"train": 1, "val": 2, "test": 3}


def split_seed(split: str) -> int:
    """The episode seed of a split (any other name gets 4)."""
    return SPLIT_SEEDS.get(split, 4)


def shipped_set_path(split: str) -> Path:
    """Where the shipped fixed set of ``split`` lives (``assets/episodes/<split>.json.gz``)."""
    return ASSETS_DIR / "episodes" / f"{split}.json.gz"


def sample_fixed_set(scenes: Sequence[str], samplers: Sequence[Any], num_episodes: int, seed: int) -> list[Episode]:
    """``num_episodes`` episodes balanced over ``scenes`` and interleaved (scene 0, 1, 2, 0, ...).

    Scene i's episodes come from ``samplers[i].sample_many(ceil(n / len(scenes)), seed * 1000 + i)``, so
    the first k episodes of the list are balanced too (their counts differ by at most one).
    """
    per_scene = math.ceil(num_episodes / len(scenes))
    lists = [s.sample_many(per_scene, seed * 1000 + i) for i, s in enumerate(samplers)]
    return [ep for group in zip(*lists) for ep in group][:num_episodes]


def episode_set_header(split: str, bundles: Sequence[Any], seed: int, generator_version: int) -> dict[str, Any]:
    """The header of a set file: what the episodes were made from, to detect a stale file."""
    return {
        "format": SET_FORMAT, "version": SET_VERSION, "split": split, "seed": seed,
        "generator_version": generator_version,
        "scenes": {b.scene.name: b.scene.digest for b in bundles},
        "episode_params": asdict(bundles[0].sampler.params),
        "navgrid_params": asdict(bundles[0].navgrid.params),
        "regenerate": REGENERATE,
    }


def write_episode_set(path: str | Path, header: dict[str, Any], episodes: Sequence[Episode]) -> None:
    """Write a set file: gzipped JSON, byte-identical for identical content (no timestamp inside)."""
    data = {**header, "num_episodes": len(episodes), "episodes": [asdict(e) for e in episodes]}
    text = json.dumps(data, indent=0, sort_keys=False).encode()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(gzip.compress(text, compresslevel=9, mtime=0))
    tmp.replace(path)


def read_episode_set(path: str | Path) -> tuple[dict[str, Any], list[Episode]]:
    """(header, episodes) of a set file; EpisodeError naming the file when it cannot be read."""
    path = Path(path)
    try:
        data = json.loads(gzip.decompress(path.read_bytes()))
        if data.get("format") != SET_FORMAT:
            raise KeyError(f"format is {data.get('format')!r}, not {SET_FORMAT!r}")
        episodes = [Episode.from_dict(e) for e in data.pop("episodes")]
    except FileNotFoundError:
        raise EpisodeError(f"the shipped episode set {path} is missing; regenerate it with: {REGENERATE}") from None
    except (OSError, EOFError, json.JSONDecodeError, KeyError, TypeError, AttributeError) as exc:
        raise EpisodeError(f"{path}: not a valid episode-set file ({type(exc).__name__}: {exc}); "
                           f"regenerate it with: {REGENERATE}") from None
    return data, episodes


def check_episode_set(path: str | Path, header: dict[str, Any], episodes: Sequence[Episode],
                      bundle_for: Callable[[str], Any], generator_version: int,
                      tolerance: float = GEODESIC_TOLERANCE) -> None:
    """Raise EpisodeError when the set does not fit the scenes this machine builds.

    A file made by another generator version is stale; each episode's scene must be in the header,
    its start and goal on navigable cells, its goal at its candidate ``goal_index`` and its geodesic
    distance within ``tolerance`` of this machine's. A scene whose content digest differs from the
    header's (same generator version: another library version built it) only warns; the
    per-episode checks then decide.
    """
    if header.get("generator_version") != generator_version:
        raise EpisodeError(f"{path} is stale: made for scene generator version {header.get('generator_version')}, "
                           f"this mjav builds version {generator_version}; regenerate it with: {REGENERATE}")
    digests = header["scenes"]
    for name, digest in digests.items():
        here = bundle_for(name).scene.digest
        if here != digest:
            warnings.warn(f"{path}: scene {name!r} built here has digest {here}, the file was made for {digest}; "
                          f"checking its episodes against this build", stacklevel=3)
    for ep in episodes:
        where = f"{path}: episode {ep.episode_id!r} (scene {ep.scene!r})"
        if ep.scene not in digests:
            raise EpisodeError(f"{where}: the scene is not among the file's scenes {sorted(digests)}")
        bundle = bundle_for(ep.scene)
        grid, goals = bundle.navgrid, bundle.goals
        goal, start = np.asarray(ep.goal_position), np.asarray(ep.start_position)
        if not grid.is_navigable(goal):
            raise EpisodeError(f"{where}: the goal {tuple(ep.goal_position)} is not on a navigable cell; "
                               f"regenerate the file with: {REGENERATE}")
        if not grid.is_navigable(start):
            raise EpisodeError(f"{where}: the start {tuple(ep.start_position)} is not on a navigable cell; "
                               f"regenerate the file with: {REGENERATE}")
        if not (0 <= ep.goal_index < len(goals)) or np.linalg.norm(goals[ep.goal_index] - goal) > tolerance:
            raise EpisodeError(f"{where}: the goal {tuple(ep.goal_position)} is not goal candidate "
                               f"{ep.goal_index} of the scene; regenerate the file with: {REGENERATE}")
        geo = grid.geodesic_distance(start, goal)
        if not abs(geo - ep.geodesic_distance) <= tolerance:
            raise EpisodeError(f"{where}: stored geodesic distance {ep.geodesic_distance:.3f} m, computed here "
                               f"{geo:.3f} m (tolerance {tolerance} m); regenerate the file with: {REGENERATE}")
