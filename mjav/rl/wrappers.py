"""What every reward wrapper of ``MjavVecEnv`` passes through unchanged: rsl-rl's ``VecEnv`` interface.

A wrapper overrides ``step`` (and, if it has state a checkpoint must keep, ``state_dict`` /
``load_state_dict``: ``MjavRunner`` saves them as ``env_state``).
"""
from __future__ import annotations

import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict


class VecEnvWrapper(VecEnv):
    """Passes ``env``'s sizes, config, episode lengths, observations and ``close`` through."""

    def __init__(self, env: VecEnv) -> None:
        self.env = env
        self.num_envs, self.num_actions = env.num_envs, env.num_actions
        self.max_episode_length, self.device = env.max_episode_length, env.device
        self.cfg = dict(env.cfg)

    @property
    def episode_length_buf(self) -> torch.Tensor:  # type: ignore[override]
        return self.env.episode_length_buf

    @episode_length_buf.setter
    def episode_length_buf(self, value: torch.Tensor) -> None:
        self.env.episode_length_buf = value

    def get_observations(self) -> TensorDict:
        """The wrapped env's observations."""
        return self.env.get_observations()

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        """The wrapped env's step."""
        return self.env.step(actions)

    def close(self) -> None:
        """Close the wrapped env."""
        self.env.close()
