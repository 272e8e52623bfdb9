"""Evaluating a checkpoint (or a random policy) on a split's fixed episodes, and the tables' rows.

The split's fixed episode set (val and test: the shipped files, ``mjav.scenes.episode_sets``) is
shared between the N parallel envs: env i visits episodes i, i + N, ... and counts exactly its share,
so every episode runs once, whatever N and the timing; the report names each episode's id and scene.
``mjav-eval`` (``mjav.rl.cli``) runs ``evaluate`` and writes its JSON and markdown table.
"""
from __future__ import annotations

import math
from typing import Any

import torch

from mjav.results import pooled_rates, rates_cell
from mjav.rl.checkpoints import CheckpointError, load_checkpoint
from mjav.rl.config import train_cfg
from mjav.rl.training import make_env, seed_everything

TABLE_HEADER = ("| Task | Agent | Sensor Modality | Success | SPL | depth on-rate | depth requests per action "
                "(paper's turn-on rate) | energy J |\n|---|---|---|---|---|---|---|---|\n")


def sensor_modality(obs_keys: list[str]) -> str:
    """The reference paper's tables' 'Sensor Modality' column from the observation keys: each registered
    sensor's label in observation order (``(gated)`` when its ``<name>_on`` flag is there), then GPS."""
    import mjav.suite  # noqa: F401  (registers the suite's sensors)
    from mjav.sensors.registry import SENSORS

    parts = [SENSORS[k].label + (" (gated)" if f"{k}_on" in obs_keys else "") for k in obs_keys if k in SENSORS]
    if "pointgoal" in obs_keys:
        parts.append("GPS")
    return " + ".join(parts) or "none"


def build_policy(cfg: dict, obs: Any, num_actions: int, state: dict | None, device: str) -> torch.nn.Module:
    """The actor of ``cfg`` for these observations, with ``state`` (an actor state dict) loaded."""
    from rsl_rl.utils import resolve_class

    runner_cfg = train_cfg(cfg, list(obs.keys()))
    actor_class, actor_cfg = resolve_class(runner_cfg["actor"])
    actor = actor_class(obs, runner_cfg["obs_groups"], "actor", num_actions, **actor_cfg).to(device)
    if state is not None:
        try:
            actor.load_state_dict(state)
        except RuntimeError as exc:
            raise CheckpointError(f"the checkpoint's actor does not fit the config's model: {exc}") from None
    return actor.eval()


def evaluate(cfg: dict, checkpoint: str | None, episodes: int, split: str, num_envs: int, seed: int = 0,
             deterministic: bool = False, device: str = "cpu") -> dict[str, Any]:
    """Run ``episodes`` fixed episodes of ``split``; ``checkpoint=None`` evaluates a uniform random policy."""
    seed_everything(seed)
    num_envs = max(1, min(num_envs, episodes))
    cfg = {**cfg, "env": {**cfg["env"], "task_kwargs": {**(cfg["env"]["task_kwargs"] or {}), "num_episodes": episodes}}}
    quota = [len(range(i, episodes, num_envs)) for i in range(num_envs)]  # env i's share of the fixed set
    env = make_env(cfg, split=split, num_envs=num_envs, base_seed=seed, episode_stride=num_envs, device=device)
    results: list[dict[str, Any]] = []
    try:
        obs = env.get_observations()
        state = load_checkpoint(checkpoint, device)["actor_state_dict"] if checkpoint else None
        policy = build_policy(cfg, obs, env.num_actions, state, device) if checkpoint else None
        generator = torch.Generator().manual_seed(seed)
        done_count = [0] * num_envs
        with torch.inference_mode():
            while sum(done_count) < episodes:
                if policy is None:
                    actions = torch.randint(env.num_actions, (num_envs,), generator=generator)
                else:
                    actions = policy(obs, stochastic_output=not deterministic)
                # an env that has played its share waits, not stepped; its actions are still drawn, so the
                # others sample what they sampled when it played on (exactly so for ungated encoders: a gated
                # CNN's batch then holds its stale frame instead of a new episode's)
                obs, _, dones, extras = env.step(actions, torch.tensor([d < q for d, q in zip(done_count, quota)]))
                for ep in extras["finished"]:
                    i = ep["env"]
                    if done_count[i] < quota[i]:  # a vec env that ignores holding wraps around: not counted
                        results.append({"episode": i + num_envs * done_count[i], **ep})
                        done_count[i] += 1
                if policy is not None:
                    policy.reset(dones)
        keys = list(obs.keys())
    finally:
        env.close()
    results.sort(key=lambda r: r["episode"])
    _check_once(results, episodes)
    return {
        "task": cfg["env"]["task"], "agent": "random" if checkpoint is None else (cfg.get("preset") or "agent"),
        "checkpoint": checkpoint, "split": split, "num_episodes": len(results), "deterministic": deterministic,
        # what encoder_precision="auto" resolved to on this machine: another precision samples other actions
        # on a few steps, so reproducing this report's episodes needs the same one
        "encoder_precision": getattr(getattr(policy, "trunk", None), "encoder_precision", None),
        "sensor_modality": sensor_modality(keys), "scenes": scene_counts(results), "mean": mean_metrics(results),
        # rates from the counts summed over all episodes (the means above average per-episode ratios)
        "pooled": pooled_rates(results), "episodes": results,
    }


def _check_once(results: list[dict[str, Any]], episodes: int) -> None:
    """Raise RuntimeError unless the results hold each of the ``episodes`` fixed episodes exactly once."""
    ids = [r.get("episode_id", r["episode"]) for r in results]
    if len(results) != episodes or len(set(ids)) != episodes:
        repeated = sorted({i for i in ids if ids.count(i) > 1})[:5]
        raise RuntimeError(f"evaluation ran {len(results)} results for {episodes} episodes with "
                           f"{len(set(ids))} distinct ids (repeated: {repeated}): the envs do not share one set")


def scene_counts(results: list[dict[str, Any]]) -> dict[str, int]:
    """How many evaluated episodes each scene had (the fixed sets are balanced over scenes)."""
    counts: dict[str, int] = {}
    for r in results:
        if "scene" in r:
            counts[r["scene"]] = counts.get(r["scene"], 0) + 1
    return counts


def mean_metrics(results: list[dict[str, Any]]) -> dict[str, float]:
    """Mean of every numeric per-episode metric."""
    keys = dict.fromkeys(k for r in results for k, v in r.items() if isinstance(v, (int, float)) and k not in ("env", "episode"))
    return {k: sum(float(r[k]) for r in results if k in r) / max(sum(k in r for r in results), 1) for k in keys}


def table_row(report: dict[str, Any]) -> str:
    """One markdown row in the reference paper's Table 1/2 format; the rates as "per-episode mean / pooled"."""
    m, pooled = report["mean"], report.get("pooled") or pooled_rates(report["episodes"])

    def fmt(key: str, scale: float = 1.0, digits: int = 1) -> str:
        value = m.get(key)
        return "n/a" if value is None or math.isnan(value) else f"{value * scale:.{digits}f}"

    return (f"| {report['task']} | {report['agent']} | {report['sensor_modality']} | {fmt('success', 100)}% | "
            f"{fmt('spl', 100)}% | {rates_cell(m.get('depth_on_rate'), pooled.get('depth_on_rate'))} | "
            f"{rates_cell(m.get('depth_request_rate'), pooled.get('depth_request_rate'))} | "
            f"{fmt('energy_joules')} |\n")
