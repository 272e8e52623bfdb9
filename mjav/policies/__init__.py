"""Scripted policies for demos, videos and baselines: random, forward, a geodesic oracle, a GPS-only walker and a
depth scheduler.

A policy has ``reset(env)`` (called after ``env.reset()``) and ``act(time_step, env) -> int``. The
oracle and the scheduler read privileged state (the map, the goal, the robot's pose) from ``env.physics`` and
``env.episode``: they are oracles and demos, not agents that perceive; the GPS walker reads only its GPS
observation. Action numbers follow the suite: 0 stop, 1 forward, 2 left, 3 right; in the scheduled task
``a + 4`` also turns depth on for the next observation.

    policy = make_policy("greedy", seed=0)
"""
from __future__ import annotations

from pathlib import Path
from typing import Callable

from mjav.policies.base import Policy, PolicyError
from mjav.policies.checkpoint import CheckpointPolicy
from mjav.policies.scripted import (ForwardPolicy, GpsWalker, GreedyGeodesic, RandomPolicy, StallDepthScheduler,
                                   landing_motion)

__all__ = ["CheckpointPolicy", "ForwardPolicy", "GpsWalker", "GreedyGeodesic", "Policy", "PolicyError",
           "RandomPolicy", "SCRIPTED", "SCRIPTED_POLICIES", "StallDepthScheduler", "landing_motion", "make_policy",
           "run_episodes"]


#: The scripted policies by name: name -> factory(seed) (``make_policy``, the video and eval CLIs).
SCRIPTED_POLICIES: dict[str, Callable[[int], Policy]] = {
    "random": RandomPolicy,
    "forward": lambda seed: ForwardPolicy(),
    "greedy": lambda seed: GreedyGeodesic(seed=seed),
    "gps_walker": lambda seed: GpsWalker(seed=seed),
    "scheduler": lambda seed: StallDepthScheduler(seed=seed),
}
#: Names ``make_policy`` accepts besides a checkpoint path.
SCRIPTED = tuple(SCRIPTED_POLICIES)


def make_policy(spec: str, seed: int = 0) -> Policy:
    """A policy by name (one of ``SCRIPTED``) or a checkpoint path.

    A checkpoint is a ``model_<k>.pt`` file or a run folder (its latest checkpoint).
    """
    if spec in SCRIPTED_POLICIES:
        return SCRIPTED_POLICIES[spec](seed)
    if not Path(spec).exists():
        raise PolicyError(f"policy {spec!r}: not one of {', '.join(SCRIPTED)} and not a checkpoint file or folder")
    return CheckpointPolicy(spec)


def run_episodes(env, make_policy, episodes: int, seed: int = 0) -> list[dict]:
    """Drive ``env`` (a suite environment) for ``episodes`` episodes with scripted policies.

    ``make_policy(seed + i)`` gives episode ``i``'s policy (seeded per episode, so an episode is
    reproducible alone). Returns ``env.metrics()`` of each episode with its index and episode id.
    """
    results = []
    for i in range(episodes):
        ts = env.reset()
        policy = make_policy(seed + i)
        policy.reset(env)
        while not ts.last():
            ts = env.step(policy.act(ts, env))
        results.append({"episode": i, "env": 0, "episode_id": env.episode.episode_id, **env.metrics()})
    return results
