"""The policy's own encoder FLOPs, passed to the env as the task kwarg ``encoder_flops``.

The energy model charges each observation the FLOPs of the encoders that ran and of the core. They
depend on the model (layers, widths, observation shapes), so the trainer and ``mjav-eval`` build
the config's actor once on one probe env's observation shapes and pass its counts
(``MultimodalRecurrentPolicy.encoder_flops``) in ``env.task_kwargs.encoder_flops``
(``mjav.rl.training.make_env``; a config that sets them explicitly keeps its own).
"""
from __future__ import annotations

import copy

import torch
from tensordict import TensorDict

from mjav.envs.worker import observation_specs  # the shapes MjavVecEnv hands the policy: one definition


def model_encoder_flops(cfg: dict, split: str | None = None) -> dict[str, int]:
    """Per-observation FLOPs of the config's actor (``{"depth": ..., "spectrogram": ..., "core": ...}``).

    Builds env 0 of the config in this process to read the observation shapes, closes it, and builds
    the actor on zeros of those shapes (a model without ``encoder_flops`` raises a clear TypeError).
    """
    from rsl_rl.utils import resolve_class

    from mjav.rl.config import env_factory, train_cfg

    # the shapes do not depend on the episodes: skip building a fixed episode set for the probe
    probe = {**cfg, "env": {**cfg["env"], "task_kwargs": {**(cfg["env"]["task_kwargs"] or {}), "episode_sampling": "random"}}}
    env = env_factory(probe, split)(0, cfg["seed"])
    try:
        spec = observation_specs(env)
    finally:
        env.close()
    obs = TensorDict({k: torch.zeros(1, *shape) for k, shape in spec["obs"].items()}, batch_size=[1])
    runner_cfg = train_cfg(cfg, list(obs.keys()))
    actor_class, actor_cfg = resolve_class(runner_cfg["actor"])
    actor = actor_class(obs, runner_cfg["obs_groups"], "actor", spec["num_actions"], **actor_cfg)
    if not hasattr(actor, "encoder_flops"):
        raise TypeError(f"actor class {actor_class.__name__} has no encoder_flops() method: the energy model "
                        "cannot charge its compute; add one or set env.task_kwargs.encoder_flops yourself")
    return {k: int(v) for k, v in actor.encoder_flops().items()}


def with_model_flops(cfg: dict, split: str | None = None) -> dict:
    """A copy of ``cfg`` whose ``env.task_kwargs.encoder_flops`` are the config's actor's own counts."""
    out = copy.deepcopy(cfg)
    out["env"]["task_kwargs"] = {**(out["env"]["task_kwargs"] or {}), "encoder_flops": model_encoder_flops(cfg, split)}
    return out
