"""What a checkpoint's policy would do: its action probabilities along its own val episodes.

    python scripts/probe_actions.py RUN_FOLDER [--envs 4] [--steps 400]

Loads the newest readable checkpoint of a run folder (or a checkpoint file with config.yaml beside
it, or a campaign results folder's shipped ``policy.pt``), plays ``--steps`` steps in ``--envs`` val envs with its stochastic policy, and prints the mean
probability of each action, the stop probability's quantiles, and the stop probability by distance
to the goal (from the ``pointgoal`` observation). For an 8-action agent (it schedules depth) the stop
probability is that of both actions that end the episode: stop, and stop with a depth request.
docs/campaign.md used it to tell whether an agent that stops early does so everywhere (a flat,
entropy-held stop probability) or in chosen states, and how long an episode far from the goal lasts
on the stop probability alone.

With the critic beside the actor (a run's checkpoint, or a results folder's ``critic.pt``) it also
prints the critic's value of the observations by stop probability: a stop ends the episode with the
slack (-0.01) and nothing after it, so where an agent's own value of going on is about that low,
stopping costs it nothing it expects to get.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import NamedTuple

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # run from a checkout without installing

from mjav.rl.checkpoints import CheckpointError, checkpoint_files, latest_checkpoint, newest_readable  # noqa: E402
from mjav.rl.config import ConfigError, load_config  # noqa: E402
from mjav.rl.evaluation import build_policy  # noqa: E402
from mjav.rl.models import SharedTrunkCritic  # noqa: E402
from mjav.rl.training import make_env  # noqa: E402
from mjav.suite.navigation import stop_actions  # noqa: E402


class Probe(NamedTuple):
    """Per observation of the probe: what the policy would do, how far the goal was, what the critic expects."""

    probs: np.ndarray  # (N, actions) action probabilities
    dist: np.ndarray  # (N,) distance to the goal from the pointgoal observation (NaN without one)
    values: np.ndarray  # (N,) the critic's value (NaN without the critic's weights)


def _critic_head(source: Path, state: dict) -> dict | None:
    """The value head's weights: from a run's checkpoint, or a results folder's ``critic.pt`` beside ``policy.pt``."""
    if "critic_state_dict" in state:
        return state["critic_state_dict"]
    critic = Path(source).parent / "critic.pt" if Path(source).is_file() else Path(source) / "critic.pt"
    return torch.load(critic, map_location="cpu", weights_only=True)["critic_state_dict"] if critic.exists() else None


def probe(run: Path, envs: int, steps: int) -> Probe:
    """Probabilities, goal distances and values over ``steps`` steps of ``envs`` val envs."""
    folder = run if run.is_dir() else run.parent
    try:
        cfg = load_config(folder / "config.yaml")
        # a results folder (no model_<k>.pt): its shipped policy.pt, as mjav-eval reads it
        source = run if not run.is_dir() or checkpoint_files(run) else latest_checkpoint(run)
    except (CheckpointError, ConfigError) as exc:
        raise SystemExit(f"probe_actions: {exc}") from None
    found, state, _ = newest_readable(source)
    if state is None:
        raise SystemExit(f"probe_actions: no readable checkpoint in {run}")
    print(f"checkpoint {found}")
    head = _critic_head(found, state)  # SharedTrunkCritic: a linear value head on the actor's latent
    if head is not None and set(head) != {"head.weight", "head.bias"}:
        head = None  # another critic than the shared trunk's: its values are not read here
    cfg = {**cfg, "env": {**cfg["env"], "task_kwargs": {**(cfg["env"]["task_kwargs"] or {}), "num_episodes": 10 * envs}}}
    env = make_env(cfg, split="val", num_envs=envs, base_seed=0, episode_stride=envs)
    torch.manual_seed(0)
    probs, dist, values = [], [], []
    try:
        obs = env.get_observations()
        policy = build_policy(cfg, obs, env.num_actions, state["actor_state_dict"], "cpu")
        critic = None
        if head is not None:  # the value head on the actor's own trunk, as in training
            critic = SharedTrunkCritic(obs, {"critic": policy.trunk.groups}, "critic", 1, cnns=policy.trunk)
            critic.load_state_dict({k: v.float() for k, v in head.items()})
        with torch.inference_mode():
            for _ in range(steps):
                actions = policy(obs, stochastic_output=True)
                probs.append(policy.distribution.params[0].softmax(-1).numpy().copy())
                if critic is not None:  # right after the actor on the same observations: its latent, no extra step
                    values.append(critic(obs)[:, 0].float().numpy())
                if "pointgoal" in obs.keys():
                    dist.append(obs["pointgoal"].norm(dim=-1).numpy().copy())
                obs, _, dones, _ = env.step(actions)
                policy.reset(dones)
    finally:
        env.close()
    n = len(probs) * envs
    return Probe(np.concatenate(probs), np.concatenate(dist) if dist else np.full(n, np.nan),
                 np.concatenate(values) if values else np.full(n, np.nan))


def stop_probability(probs: np.ndarray) -> np.ndarray:
    """Per observation, the probability of ending the episode: the sum over ``stop_actions`` (stop, and
    for an agent that schedules depth also stop with a depth request)."""
    return probs[:, list(stop_actions(probs.shape[1]))].sum(1)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("run", type=Path)
    p.add_argument("--envs", type=int, default=4)
    p.add_argument("--steps", type=int, default=400)
    args = p.parse_args(argv)
    probs, dist, values = probe(args.run, args.envs, args.steps)
    means = ", ".join(f"{v:.3f}" for v in probs.mean(0))
    print(f"{len(probs)} observations; mean probability per action: {means}")
    stop = stop_probability(probs)
    stops = stop_actions(probs.shape[1])
    what = (f"actions {' and '.join(map(str, stops))}: stop with or without a depth request" if len(stops) > 1
            else f"action {stops[0]}")
    q = ", ".join(f"{v:.3f}" for v in np.quantile(stop, [0.1, 0.5, 0.9]))
    print(f"stop probability ({what}): mean {stop.mean():.3f}, quantiles 10/50/90% {q}")
    # 0.2 m: the protocol's success distance (a stop inside it succeeds); 0.5 m: one forward step;
    # 0.2-0.3 m: the near misses (a stop there fails, and no single forward step lands inside 0.2 m)
    for lo, hi in ((0.0, 0.1), (0.1, 0.2), (0.2, 0.25), (0.25, 0.3), (0.3, 0.5), (0.5, 1.0), (1.0, 3.0),
                   (3.0, np.inf)):
        near = (dist >= lo) & (dist < hi)
        if near.any():
            print(f"  goal {lo:g}-{hi:g} m away: stop probability {stop[near].mean():.3f} ({near.sum()} observations)")
    far = dist >= 1.0
    if far.any():  # what the stop probability alone does to an episode that is still far from the goal
        p = stop[far].mean()
        print(f"  beyond 1 m, at that mean stop probability an episode goes on for 50 more steps with probability "
              f"{(1 - p) ** 50:.2f} (100: {(1 - p) ** 100:.2f})")
    if np.isfinite(values).any():  # where the agent stops, what does it expect from going on?
        print(f"critic's value: median {np.median(values):.2f}, quantiles 10/90% "
              f"{', '.join(f'{v:.2f}' for v in np.quantile(values, [0.1, 0.9]))}")
        for lo, hi in ((0.0, 0.01), (0.01, 0.05), (0.05, 0.2), (0.2, 1.01)):
            sel = far & (stop >= lo) & (stop < hi) if far.any() else (stop >= lo) & (stop < hi)
            if sel.any():
                print(f"  {'beyond 1 m, ' if far.any() else ''}stop probability {lo:g}-{min(hi, 1):g}: value median "
                      f"{np.median(values[sel]):.2f}, {(values[sel] < 0).mean():.0%} below 0 ({sel.sum()} observations)")


if __name__ == "__main__":
    main()
