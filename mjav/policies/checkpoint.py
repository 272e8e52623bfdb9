"""A trained actor as a policy: ``CheckpointPolicy`` (torch and ``mjav.rl`` are imported on use only)."""
from __future__ import annotations

from pathlib import Path

import dm_env

from mjav.policies.base import PolicyError


class CheckpointPolicy:
    """A trained actor from a ``mjav-train`` checkpoint (file or run folder with ``config.yaml`` beside it).

    torch and ``mjav.rl`` are imported here only; the file is read with ``torch.load(weights_only=True)``
    (``mjav.rl.checkpoints``; a folder: its newest ``model_<k>.pt``). The actor is built on the first observation, since its
    encoders are sized from the observations; ``task`` and ``task_kwargs`` tell which task it was
    trained on, so callers can build a matching environment.
    """

    def __init__(self, path: str | Path, deterministic: bool = False, device: str = "cpu",
                 allow_any_class: bool = False) -> None:
        """Read the checkpoint (a folder: its highest ``model_<k>.pt``) and its run's config.

        ``allow_any_class``: let the config name classes outside mjav, train and rsl_rl (a run folder is code).
        """
        from mjav.rl.checkpoints import latest_checkpoint, load_checkpoint
        from mjav.rl.config import load_config

        ckpt = latest_checkpoint(path)
        self.cfg = load_config(ckpt.parent / "config.yaml", device=device, allow_any_class=allow_any_class)
        state = load_checkpoint(ckpt, device)
        if "actor_state_dict" not in state:
            raise PolicyError(f"checkpoint {ckpt}: no 'actor_state_dict' (keys: {sorted(state)})")
        self._state, self.path, self.device, self.deterministic = state["actor_state_dict"], ckpt, device, deterministic
        self.name = str(self.cfg.get("preset") or ckpt.stem)
        self._actor = None

    @property
    def task(self) -> str:
        """The suite task the checkpoint was trained on."""
        return str(self.cfg["env"]["task"])

    @property
    def task_kwargs(self) -> dict:
        """Its task options (e.g. ``depth_size``, ``depth_period``)."""
        return dict(self.cfg["env"].get("task_kwargs") or {})

    def _obs(self, observation):
        import torch
        from tensordict import TensorDict

        from mjav.envs.worker import as_chw  # the layout the trainer's vectorized env feeds the actor

        return TensorDict({k: torch.from_numpy(as_chw(v)).unsqueeze(0).to(self.device) for k, v in observation.items()},
                          batch_size=[1], device=self.device)

    def reset(self, env) -> None:
        self._num_actions = int(env.action_spec().num_values)
        if self._actor is not None:
            self._actor.reset()  # a new episode: clear the GRU state

    def act(self, time_step: dm_env.TimeStep, env) -> int:
        import torch

        obs = self._obs(time_step.observation)
        if self._actor is None:
            from mjav.rl.evaluation import build_policy

            self._actor = build_policy(self.cfg, obs, self._num_actions, self._state, self.device)
        with torch.inference_mode():
            out = self._actor(obs, stochastic_output=not self.deterministic)
        out = out.reshape(-1)
        return int(out.argmax()) if out.numel() == self._num_actions and out.numel() > 1 else int(out[0])
