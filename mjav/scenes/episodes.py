"""Navigation episodes: a scene, a start pose and a goal, sampled reproducibly.

Goals are drawn from a fixed per-scene set of candidate positions on the acoustic receiver lattice,
so the sound sources the audio bake needs are known in advance. Starts are continuous navigable
positions with a random heading. As in habitat, an episode is rejected when its geodesic distance
is out of range, and (with high probability) when the path is nearly a straight line.
"""
from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from mjav.cache import atomic_write_bytes, content_hash
from mjav.errors import EpisodeError
from mjav.scenes.navgrid import NavGrid

EPISODES_VERSION = 1


@dataclass(frozen=True)
class EpisodeParams:
    """Sampling rules (habitat's PointNav defaults where they apply)."""

    min_geodesic: float = 1.0
    max_geodesic: float = 12.0
    min_geodesic_ratio: float = 1.1  # geodesic / euclidean below this is "too straight"
    straight_keep_prob: float = 0.02  # ...and such an episode is kept with this probability
    num_goals: int = 48  # candidate goal (sound source) positions per scene
    goal_spacing: float = 0.5  # lattice of candidate goals (= acoustic receiver lattice)
    max_tries: int = 5000


@dataclass(frozen=True)
class Episode:
    """One navigation episode."""

    episode_id: str
    scene: str
    start_position: tuple[float, float]
    start_yaw: float
    goal_position: tuple[float, float]
    goal_index: int  # index into the scene's goal candidates (= acoustic source index)
    geodesic_distance: float
    euclidean_distance: float
    sound: str = "telephone"  # the sampler's sound, recorded; what plays is the audio sensor's `sound` option

    @classmethod
    def from_dict(cls, d: dict) -> "Episode":
        d = dict(d)
        d["start_position"] = tuple(d["start_position"])
        d["goal_position"] = tuple(d["goal_position"])
        return cls(**d)


def goal_candidates(navgrid: NavGrid, params: EpisodeParams | None = None, seed: int = 0) -> np.ndarray:
    """(G, 2) world xy of a scene's candidate goals: a seeded subset of the receiver lattice."""
    params = params or EpisodeParams()
    points = navgrid.sample_points(params.goal_spacing)
    if len(points) == 0:
        raise EpisodeError("no navigable lattice point to place a goal on")
    rng = np.random.default_rng(seed)
    idx = np.sort(rng.permutation(len(points))[: params.num_goals])
    return points[idx]


class EpisodeSampler:
    """Samples episodes in one scene from a numpy Generator (deterministic given its seed)."""

    def __init__(self, scene: str, navgrid: NavGrid, goals: np.ndarray, params: EpisodeParams | None = None,
                 sounds: Sequence[str] = ("telephone",)) -> None:
        self.scene = scene
        self.navgrid = navgrid
        self.goals = np.asarray(goals, np.float64)
        self.params = params or EpisodeParams()
        self.sounds = tuple(sounds)
        self._cells = np.argwhere(navgrid.navigable)

    def sample(self, rng: np.random.Generator, episode_id: str = "0") -> Episode:
        """One valid episode; EpisodeError if none is found within ``max_tries``."""
        p, grid = self.params, self.navgrid
        for _ in range(p.max_tries):
            g = int(rng.integers(len(self.goals)))
            rc = self._cells[int(rng.integers(len(self._cells)))]
            start = grid.to_world(rc) + rng.uniform(-0.5, 0.5, 2) * grid.cell
            yaw = float(rng.uniform(-np.pi, np.pi))
            if not grid.is_navigable(start):
                continue
            geo = grid.geodesic_distance(start, self.goals[g])
            euc = grid.euclidean_distance(start, self.goals[g])
            if not (np.isfinite(geo) and p.min_geodesic <= geo <= p.max_geodesic):
                continue
            if euc > 0 and geo / euc < p.min_geodesic_ratio and rng.random() > p.straight_keep_prob:
                continue
            sound = self.sounds[int(rng.integers(len(self.sounds)))]
            return Episode(episode_id, self.scene, (float(start[0]), float(start[1])), yaw,
                           (float(self.goals[g][0]), float(self.goals[g][1])), g, float(geo), float(euc), sound)
        raise EpisodeError(f"scene {self.scene!r}: no episode with geodesic distance in "
                           f"[{p.min_geodesic}, {p.max_geodesic}] m after {p.max_tries} tries")

    def sample_many(self, n: int, seed: int) -> list[Episode]:
        """``n`` episodes from a fresh Generator seeded with ``seed``."""
        rng = np.random.default_rng(seed)
        return [self.sample(rng, f"{self.scene}:{seed}:{i}") for i in range(n)]


def save_episodes(path: str | Path, episodes: Sequence[Episode]) -> None:
    """Write episodes as JSON (atomically), with a checksum of their content."""
    rows = [asdict(e) for e in episodes]
    data = {"version": EPISODES_VERSION, "checksum": content_hash(rows), "episodes": rows}
    atomic_write_bytes(Path(path), json.dumps(data, indent=1).encode())


def load_episodes(path: str | Path, verify: bool = False) -> list[Episode]:
    """Read an episodes JSON; EpisodeError naming the file if it is malformed, or with ``verify``
    (as the episode cache reads) if its content does not match its checksum (a flipped digit
    parses as a different episode)."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
        episodes = [Episode.from_dict(e) for e in data["episodes"]]
    except FileNotFoundError:
        raise
    except Exception as exc:  # JSON, Unicode, key and type errors of a damaged or foreign file
        raise EpisodeError(f"{path}: not a valid episodes file ({exc.__class__.__name__}: {exc})") from exc
    if verify and data.get("checksum") != content_hash(data["episodes"]):
        raise EpisodeError(f"{path}: episodes do not match their checksum (the file is damaged or was edited)")
    return episodes
