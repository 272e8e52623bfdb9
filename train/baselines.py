"""The reference tables' scripted policies on the test episodes: the geodesic oracle (an upper bound), the GPS
walker (what GPS + compass achieve without learning) and the random policy (a floor).

Each runs the same fixed episodes as the trained agents (the split's shipped episode set) on the campaign
config of the agent it compares with, and writes a report in ``mjav-eval``'s schema.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Baseline:
    """One scripted policy of the tables."""

    label: str          # the report's ``agent``
    runs_on: str        # the campaign agent whose config (task, sensors, energy, episodes) it runs on
    policy: str | None  # a ``mjav.policies.SCRIPTED_POLICIES`` name; None: ``mjav-eval``'s uniform random loop
    deterministic: bool  # the report's ``deterministic``: no seeded random draws (random: evaluate() says)


#: The baselines by name (``baselines/<name>.json``): an upper bound, a GPS-only reference, a floor.
BASELINES: dict[str, Baseline] = {
    "oracle": Baseline("geodesic oracle (privileged map)", "audiopointgoal", "greedy", True),
    # on the blind agent's task (audio + GPS): the walker reads GPS only, the agent it shows up is the blind one
    "gps_walker": Baseline("GPS walker (scripted: bearing, random escape)", "audiopointgoal_blind", "gps_walker",
                           False),
    "random": Baseline("random (uniform, all actions)", "audiopointgoal", None, False),
}


def evaluate_baseline(name: str, cfg: dict, episodes: int, split: str = "test") -> dict[str, Any]:
    """Baseline ``name`` (one of ``BASELINES``) on ``cfg``'s task, scenes and episodes, as an eval report.

    A scripted policy is seeded per episode (``run_episodes``); ``random`` goes through ``mjav-eval``'s loop.
    """
    if name not in BASELINES:
        raise ValueError(f"baseline {name!r}: use one of {', '.join(BASELINES)}")
    from mjav.rl.evaluation import evaluate

    baseline = BASELINES[name]
    if baseline.policy is None:
        report = evaluate(cfg, None, episodes, split, num_envs=16, seed=0)
        report["agent"] = baseline.label
        return report
    from mjav.policies import SCRIPTED_POLICIES, run_episodes
    from mjav.rl.evaluation import mean_metrics, scene_counts, sensor_modality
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
        results = run_episodes(env, SCRIPTED_POLICIES[baseline.policy], episodes)
        keys = list(env.observation_spec())
    finally:
        env.close()
    for r in results:  # as evaluate() names them: the scene is the episode id's first field
        r.setdefault("scene", str(r["episode_id"]).split(":")[0])
    return {"task": e["task"], "agent": baseline.label, "checkpoint": None, "split": split,
            "num_episodes": len(results), "deterministic": baseline.deterministic,
            "sensor_modality": sensor_modality(keys), "seconds": round(time.perf_counter() - t0, 1),
            "scenes": scene_counts(results), "mean": mean_metrics(results), "episodes": results}
