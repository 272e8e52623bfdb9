"""Energy-constrained training: a Lagrange multiplier on energy per episode, adapted by dual ascent.

The wrapper turns the constrained problem  max E[return]  s.t.  E[episode energy] <= budget  into the
Lagrangian reward ``r - lambda * step_energy``. After every ``update_every`` steps (one PPO rollout),
``lambda <- clip(lambda + lambda_lr * (mean finished-episode energy - budget) / budget, 0, lambda_max)``,
the episode energy being the suite's own metric of each finished episode:
the price of energy rises while episodes overspend and decays towards 0 when they come in under budget.

Step energy is the per-step increase of an ``env.metrics()`` entry (``energy_metric``, default
``energy_depth``: the depth camera's sensing plus its encoder's compute), reported by ``MjavVecEnv``
when built with ``track_energy=energy_metric``.
"""
from __future__ import annotations

import torch
from tensordict import TensorDict

from mjav.envs.vec import MjavVecEnv
from mjav.rl.wrappers import VecEnvWrapper


class LagrangianEnergy(VecEnvWrapper):
    """A VecEnv wrapper charging ``lambda`` per joule and adapting ``lambda`` towards an episode budget."""

    def __init__(
        self,
        env: MjavVecEnv,
        budget_joules: float,
        update_every: int,
        energy_metric: str = "energy_depth",
        lambda_init: float = 0.0,
        lambda_lr: float = 0.05,
        lambda_max: float = 10.0,
    ) -> None:
        """Wrap ``env`` (built with ``track_energy=energy_metric``); ``update_every`` is the rollout length."""
        if env.track_energy != energy_metric:
            raise ValueError(
                f"LagrangianEnergy needs the env built with track_energy={energy_metric!r}, got {env.track_energy!r}"
            )
        super().__init__(env)
        self.cfg["constraint_budget_joules"] = budget_joules
        self.budget, self.update_every = float(budget_joules), int(update_every)
        self.lambda_lr, self.lambda_max = float(lambda_lr), float(lambda_max)
        self.multiplier = float(lambda_init)
        self.energy_metric = energy_metric
        self._finished: list[float] = []
        self._steps = 0

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        """Step, charge ``lambda * step_energy``, and update ``lambda`` once per ``update_every`` steps."""
        obs, rewards, dones, extras = self.env.step(actions)
        energy = extras["step_energy"].to(self.device)
        rewards = rewards - self.multiplier * energy
        # The dual step uses the suite's own per-episode figure (it includes the first observation's energy).
        self._finished.extend(float(ep[self.energy_metric]) for ep in extras.get("finished", []) if self.energy_metric in ep)
        self._steps += 1
        if self._steps % self.update_every == 0 and self._finished:
            mean = sum(self._finished) / len(self._finished)
            self.multiplier = min(max(self.multiplier + self.lambda_lr * (mean - self.budget) / self.budget, 0.0),
                                  self.lambda_max)
            extras["log"]["Constraint/episode_energy"] = torch.tensor([mean])
            self._finished.clear()
        extras["log"]["Constraint/lambda"] = torch.tensor([self.multiplier])
        return obs, rewards, dones, extras

    def state_dict(self) -> dict[str, float]:
        """What a checkpoint keeps (the multiplier)."""
        return {"lambda": self.multiplier}

    def load_state_dict(self, state: dict[str, float]) -> None:
        """Restore the multiplier from a checkpoint."""
        self.multiplier = float(state["lambda"])
