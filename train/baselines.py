"""The reference tables' bounds on the test episodes: the geodesic oracle (upper) and the random policy (floor).

Both run the same fixed episodes as the trained agents (the split's shipped episode set), on the
audio-visual task, and write a report in ``mjav-eval``'s schema.
"""
from __future__ import annotations

import time
from typing import Any

from mjav.rl.evaluation import evaluate, mean_metrics, sensor_modality


def evaluate_baseline(name: str, cfg: dict, episodes: int, split: str = "test") -> dict[str, Any]:
    """``oracle`` (``GreedyGeodesic``: reads the map, an upper bound) or ``random`` (uniform over all
    actions, through ``mjav-eval``'s loop) on ``cfg``'s task, as an eval report."""
    if name == "random":
        report = evaluate(cfg, None, episodes, split, num_envs=16, seed=0)
        report["agent"] = "random (uniform, all actions)"
        return report
    if name != "oracle":
        raise ValueError(f"baseline {name!r}: use 'oracle' or 'random'")
    from mjav import suite
    from mjav.policies import GreedyGeodesic, run_episodes

    e = cfg["env"]
    t0 = time.perf_counter()
    kwargs = {**(e["task_kwargs"] or {}), "split": split, "episode_sampling": "fixed", "num_episodes": episodes}
    if e.get("scenes"):  # the config's own scenes, as mjav-eval's envs hold them (else the split's)
        kwargs["scene"] = list(e["scenes"])
    env = suite.load(e["domain"], e["task"], kwargs)
    try:
        results = run_episodes(env, lambda s: GreedyGeodesic(seed=s), episodes)
        keys = list(env.observation_spec())
    finally:
        env.close()
    return {"task": e["task"], "agent": "geodesic oracle (privileged map)", "checkpoint": None, "split": split,
            "num_episodes": len(results), "deterministic": True, "sensor_modality": sensor_modality(keys),
            "seconds": round(time.perf_counter() - t0, 1), "mean": mean_metrics(results), "episodes": results}
