"""The reference tables' bounds on the test episodes: the geodesic oracle (upper) and the random policy (floor).

Both run the same fixed episodes as the trained agents (the split's shipped episode set), on the
audio-visual task, and write a report in ``mjav-eval``'s schema.
"""
from __future__ import annotations

import time
from typing import Any

from mjav.rl.evaluation import evaluate, mean_metrics, scene_counts, sensor_modality


def evaluate_baseline(name: str, cfg: dict, episodes: int, split: str = "test") -> dict[str, Any]:
    """``oracle`` (``GreedyGeodesic``: reads the map, an upper bound) or ``random`` (uniform over all
    actions, through ``mjav-eval``'s loop) on ``cfg``'s task, scenes and episodes, as an eval report."""
    if name == "random":
        report = evaluate(cfg, None, episodes, split, num_envs=16, seed=0)
        report["agent"] = "random (uniform, all actions)"
        return report
    if name != "oracle":
        raise ValueError(f"baseline {name!r}: use 'oracle' or 'random'")
    from mjav.policies import GreedyGeodesic, run_episodes
    from mjav.rl.config import env_factory
    from mjav.rl.training import prepared_env_config

    t0 = time.perf_counter()
    # the env evaluate() builds for its env 0 of 1: the config's scenes, environment options, fixed episodes
    # and the agent's encoder FLOPs (so the energy column compares), not the suite's default test scenes
    cfg = {**cfg, "env": {**cfg["env"], "task_kwargs": {**(cfg["env"]["task_kwargs"] or {}), "num_episodes": episodes}}}
    cfg = prepared_env_config(cfg, split, fixed=True)
    e = cfg["env"]
    env = env_factory(cfg, split, episode_stride=1)(0, 0)
    try:
        results = run_episodes(env, lambda s: GreedyGeodesic(seed=s), episodes)
        keys = list(env.observation_spec())
    finally:
        env.close()
    for r in results:  # as evaluate() names them: the scene is the episode id's first field
        r.setdefault("scene", str(r["episode_id"]).split(":")[0])
    return {"task": e["task"], "agent": "geodesic oracle (privileged map)", "checkpoint": None, "split": split,
            "num_episodes": len(results), "deterministic": True, "sensor_modality": sensor_modality(keys),
            "seconds": round(time.perf_counter() - t0, 1), "scenes": scene_counts(results),
            "mean": mean_metrics(results), "episodes": results}
