"""The PPO algorithms the trainer runs: rsl-rl's PPO plus the reference paper's Adam settings and thread counts.

``SegmentPPO`` (the default, ``runner.algorithm.class_name: mjav.rl.ppo:SegmentPPO``) trains on unpadded
recurrent mini-batches (``mjav.rl.storage.SegmentRolloutStorage``); ``PaddedPPO`` keeps rsl-rl's padded
ones (what a config naming plain ``PPO`` gets). Both take, besides rsl-rl's PPO arguments:

* ``optimizer_betas`` / ``optimizer_eps``: Adam's betas and eps (rsl-rl's PPO only exposes the learning
  rate); ``mjav.rl.runner.MjavRunner`` passes the config's ``optimizer`` section;
* ``threads``: ``{"act": n, "update": m}``, torch CPU threads while acting and while updating (the env
  workers are idle during the update, so the trainer may use more there). None = torch's default.

With a categorical policy (``mjav.rl.distributions.CategoricalDistribution``, whose stored parameters
are log-probabilities) ``update`` also returns each action's mean probability over the rollout it
trained on, as ``action_probability/<index>``; ``mjav.rl.runner`` logs them as
``Policy/action_probability/<name>``. An action whose probability falls to ~0 shows there at once (on
2026-12-22 ``sparse_t2``'s stop did, for ~20 iterations, and only a curve point's val success told).
"""
from __future__ import annotations

from collections.abc import Sequence

import torch
from rsl_rl.algorithms import PPO
from rsl_rl.storage import RolloutStorage

from mjav.rl.distributions import CategoricalDistribution
from mjav.rl.storage import SegmentRolloutStorage

#: prefix of the rollout's mean action probabilities in ``update``'s result (not losses: the runner logs them apart)
ACTION_PROBABILITY = "action_probability/"


class PaddedPPO(PPO):
    """rsl-rl's PPO (padded recurrent mini-batches) with Adam's betas/eps and act/update thread counts.

    Subclass hook: ``storage_class``, the rollout storage the algorithm trains on. rsl-rl's
    ``construct_algorithm`` always builds a plain ``RolloutStorage``; when ``storage_class`` is set,
    ``__init__`` replaces it with an empty one of that class and the same shapes (``storage_class.like``).
    """

    #: the rollout storage class (None: rsl-rl's RolloutStorage as given)
    storage_class: type[RolloutStorage] | None = None

    def __init__(self, actor: torch.nn.Module, critic: torch.nn.Module, storage: RolloutStorage, *,
                 optimizer_betas: Sequence[float] | None = None, optimizer_eps: float | None = None,
                 threads: dict | None = None, **kwargs: object) -> None:
        """As rsl-rl's PPO, then Adam's betas/eps set on every parameter group and the acting thread count."""
        if self.storage_class is not None and not isinstance(storage, self.storage_class):
            storage = self.storage_class.like(storage)  # type: ignore[attr-defined]
        super().__init__(actor, critic, storage, **kwargs)  # type: ignore[arg-type]
        for group in self.optimizer.param_groups:
            if optimizer_betas is not None:
                group["betas"] = tuple(optimizer_betas)
            if optimizer_eps is not None:
                group["eps"] = float(optimizer_eps)
        threads = threads or {}
        default = torch.get_num_threads()
        self.act_threads = int(threads.get("act") or default)
        self.update_threads = int(threads.get("update") or default)
        torch.set_num_threads(self.act_threads)

    def update(self) -> dict[str, float]:
        """rsl-rl's update with ``update_threads`` torch threads, back to ``act_threads`` afterwards."""
        torch.set_num_threads(self.update_threads)
        try:
            probs = self._rollout_action_probabilities()  # before the update clears the storage
            return {**super().update(), **probs}
        finally:
            torch.set_num_threads(self.act_threads)

    def _rollout_action_probabilities(self) -> dict[str, float]:
        """Mean probability of each action over the stored rollout (categorical policies only; else {})."""
        params = self.storage.distribution_params
        if not isinstance(getattr(self.actor, "distribution", None), CategoricalDistribution) or not params:
            return {}
        with torch.no_grad():
            mean = params[0].float().exp().reshape(-1, params[0].shape[-1]).mean(0)
        return {f"{ACTION_PROBABILITY}{i}": float(v) for i, v in enumerate(mean)}


class SegmentPPO(PaddedPPO):
    """PaddedPPO on ``SegmentRolloutStorage``: recurrent mini-batches without padding (everything else unchanged)."""

    storage_class = SegmentRolloutStorage
