"""Recurrent PPO mini-batches without padding: the rollout storage of ``mjav.rl.ppo.SegmentPPO``.

rsl-rl's ``recurrent_mini_batch_generator`` cuts the rollout at every episode end and zero-pads each piece
to the rollout length T. With short episodes (an untrained agent that stops after a few steps) that is tens
of times more frames than the rollout holds: for 16 envs x 150 steps of 128x128 depth + spectrogram, several
GB copied once per update. ``SegmentRolloutStorage`` instead yields the rollout as it is, (T, N_mb), with
``masks`` a ``RolloutSegments`` (where trajectories start) and the stored hidden state of every step;
``mjav.rl.models`` resets the GRU to the stored state at each start, which reproduces the acting-time
outputs exactly (tested).

The algorithm using it is ``mjav.rl.ppo:SegmentPPO`` (its ``storage_class``).
"""
from __future__ import annotations

from collections.abc import Generator
from dataclasses import dataclass

import torch
from rsl_rl.storage import RolloutStorage


@dataclass(frozen=True)
class RolloutSegments:
    """Stands in for rsl-rl's trajectory masks: ``starts[t, n]`` is True where env n begins a trajectory."""

    starts: torch.Tensor  # (T, N) bool; row 0 is all True


class SegmentRolloutStorage(RolloutStorage):
    """RolloutStorage whose recurrent mini-batches are unpadded (T, N_mb) slices of the rollout."""

    @classmethod
    def like(cls, storage: RolloutStorage) -> RolloutStorage:
        """A fresh (empty) storage of this class with the shapes of ``storage`` (an rsl-rl RolloutStorage)."""
        template = storage.observations[0]  # (N, ...) of every observation key
        return cls(storage.training_type, storage.num_envs, storage.num_transitions_per_env, template,
                   storage.actions_shape, storage.device)

    def recurrent_mini_batch_generator(
        self, num_mini_batches: int, num_epochs: int = 8
    ) -> Generator[RolloutStorage.Batch, None, None]:
        """Yield env slices of the rollout with their trajectory starts and per-step hidden states."""
        if self.training_type != "rl":
            raise ValueError("This function is only available for reinforcement learning training.")
        mini = self.num_envs // num_mini_batches
        if mini == 0:
            raise ValueError(f"{self.num_envs} envs cannot fill {num_mini_batches} recurrent mini-batches")
        dones = self.dones.squeeze(-1).bool()
        starts = torch.zeros_like(dones)
        starts[0] = True
        starts[1:] = dones[:-1]
        for _ in range(num_epochs):
            for i in range(num_mini_batches):
                envs = slice(i * mini, (i + 1) * mini)
                yield RolloutStorage.Batch(
                    observations=self.observations[:, envs],  # type: ignore[arg-type]
                    actions=self.actions[:, envs],
                    values=self.values[:, envs],
                    advantages=self.advantages[:, envs],
                    returns=self.returns[:, envs],
                    old_actions_log_prob=self.actions_log_prob[:, envs],
                    old_distribution_params=tuple(p[:, envs] for p in self.distribution_params),  # type: ignore
                    hidden_states=(_states(self.saved_hidden_state_a, envs), _states(self.saved_hidden_state_c, envs)),
                    masks=RolloutSegments(starts[:, envs]),  # type: ignore[arg-type]
                )


def _states(saved: list[torch.Tensor] | None, envs: slice) -> torch.Tensor | tuple[torch.Tensor, ...] | None:
    """Stored states (T, L, N, H) of the envs in ``envs``: a tensor for a GRU, a pair for an LSTM."""
    if saved is None:
        return None
    states = tuple(s[:, :, envs] for s in saved)
    return states[0] if len(states) == 1 else states
