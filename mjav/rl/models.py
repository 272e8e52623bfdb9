"""The reference paper's audio-visual navigation policy as rsl-rl models (resolved by name, no library patch).

The trunk (encoders + GRU, ``mjav.rl.encoders.MultimodalTrunk``) feeds a linear actor head giving categorical
logits; a linear critic head gives the value.

rsl-rl 5.x keeps separate actor and critic models. ``SharedTrunkCritic`` is a value head on the actor's trunk,
as in the reference paper's shared actor-critic: it is handed the trunk through rsl-rl's ``share_cnn_encoders`` hook
(``actor.cnns``) but does not register it, so the optimiser sees each shared weight once; it reuses the
latent the actor just computed for the same observations instead of stepping the GRU a second time.
"""
from __future__ import annotations

import torch
import torch.nn as nn
from rsl_rl.modules import HiddenState
from rsl_rl.modules.distribution import Distribution
from rsl_rl.utils import resolve_class
from tensordict import TensorDict

from mjav.errors import ConfigError
from mjav.rl.encoders import MultimodalTrunk


class _RecurrentModel(nn.Module):
    """What rsl-rl's PPO expects of a model, shared by the policy and the shared-trunk critic."""

    is_recurrent: bool = True

    def update_normalization(self, obs: TensorDict) -> None:
        """No observation normalisation (depth is scaled to [0, 1] inside the trunk)."""

    @property
    def output_mean(self) -> torch.Tensor:
        """Mean of the current output distribution."""
        return self.distribution.mean

    @property
    def output_std(self) -> torch.Tensor:
        """Spread of the current output distribution (rsl-rl logs its mean)."""
        return self.distribution.std

    @property
    def output_entropy(self) -> torch.Tensor:
        """Entropy of the current output distribution."""
        return self.distribution.entropy

    @property
    def output_distribution_params(self) -> tuple[torch.Tensor, ...]:
        """Parameters of the current output distribution."""
        return self.distribution.params

    def get_output_log_prob(self, outputs: torch.Tensor) -> torch.Tensor:
        """Log-probability of ``outputs`` under the current distribution."""
        return self.distribution.log_prob(outputs)

    def get_kl_divergence(self, old_params: tuple[torch.Tensor, ...], new_params: tuple[torch.Tensor, ...]) -> torch.Tensor:
        """KL(old || new) between two parameterisations of the distribution."""
        return self.distribution.kl_divergence(old_params, new_params)

    def as_jit(self) -> nn.Module:
        """Not supported: the gated depth encoder does data-dependent indexing."""
        raise NotImplementedError(f"{type(self).__name__} has no TorchScript export; save its state_dict instead")

    def as_onnx(self, verbose: bool = False) -> nn.Module:
        """Not supported, see ``as_jit``."""
        raise NotImplementedError(f"{type(self).__name__} has no ONNX export; save its state_dict instead")


class MultimodalRecurrentPolicy(_RecurrentModel):
    """Encoders + GRU + linear head; the actor (with a distribution) or an unshared critic (without)."""

    def __init__(
        self,
        obs: TensorDict,
        obs_groups: dict[str, list[str]],
        obs_set: str,
        output_dim: int,
        encoder_dim: int = 512,
        rnn_type: str = "gru",
        rnn_hidden_dim: int = 512,
        rnn_num_layers: int = 1,
        depth_max: float = 10.0,
        encoder_precision: str = "fp32",
        pointgoal_encoding: str = "identity",
        distribution_cfg: dict | None = None,
        cnns: nn.Module | None = None,
        encoders: dict[str, dict] | None = None,
    ) -> None:
        """Build the model for the observation set ``obs_set`` of ``obs_groups`` with ``output_dim`` outputs;
        ``encoders``: the per-image-observation CNN configs (``mjav.rl.encoders.image_config``)."""
        super().__init__()
        if cnns is not None:
            raise ValueError(
                "MultimodalRecurrentPolicy cannot receive shared encoders (it would optimise them twice and step "
                "the GRU twice); use critic class 'mjav.rl.models:SharedTrunkCritic' with share_cnn_encoders=True"
            )
        self.obs_groups = list(obs_groups[obs_set])
        self.trunk = MultimodalTrunk(
            obs, self.obs_groups, encoder_dim, rnn_type, rnn_hidden_dim, rnn_num_layers, depth_max=depth_max,
            encoder_precision=encoder_precision, pointgoal_encoding=pointgoal_encoding, encoders=encoders,
        )
        if distribution_cfg is not None:
            dist_class, dist_cfg = resolve_class(distribution_cfg)
            try:
                self.distribution = dist_class(output_dim, **dist_cfg)
            except (TypeError, ValueError) as exc:  # an option the class does not take, or a bad value
                raise ConfigError(f"runner.actor.distribution_cfg ({distribution_cfg.get('class_name')}): {exc}") from None
            self.head = nn.Linear(rnn_hidden_dim, self.distribution.input_dim)
            self.distribution.init_mlp_weights(self.head)
        else:
            self.distribution = None
            self.head = nn.Linear(rnn_hidden_dim, output_dim)
            nn.init.orthogonal_(self.head.weight)
            nn.init.zeros_(self.head.bias)

    def encoder_flops(self) -> dict[str, int]:
        """FLOPs of one observation on the robot (batch 1), by ``mjav.energy.count_flops``: each image
        encoder by its observation key, and ``"core"``: one recurrent step and this model's head.

        These are the task kwarg ``encoder_flops`` the trainer and ``mjav-eval`` pass to the env.
        """
        from mjav.energy import CORE, count_flops

        trunk = self.trunk
        flops = {k: count_flops(trunk.encoders[k], torch.zeros(1, *trunk.image_shapes[k])) for k in trunk.image_keys}
        flops[CORE] = (count_flops(trunk.rnn.rnn, torch.zeros(1, 1, trunk.feature_dim))
                       + count_flops(self.head, torch.zeros(1, trunk.hidden_dim)))
        return flops

    @property
    def cnns(self) -> MultimodalTrunk:
        """The shareable part (encoders and GRU), under the name rsl-rl's ``share_cnn_encoders`` hook reads."""
        return self.trunk

    def forward(
        self,
        obs: TensorDict,
        masks: torch.Tensor | None = None,
        hidden_state: HiddenState = None,
        stochastic_output: bool = False,
    ) -> torch.Tensor:
        """Actions (one-hot, sampled if ``stochastic_output``) or values; (N, .) acting, (T, N, .) in updates."""
        out = self.head(self.trunk(obs, masks, hidden_state))
        if self.distribution is None:
            return out
        if stochastic_output:
            self.distribution.update(out)
            return self.distribution.sample()
        return self.distribution.deterministic_output(out)

    def reset(self, dones: torch.Tensor | None = None, hidden_state: HiddenState = None) -> None:
        """Zero the hidden state of finished environments (or set/clear all of it)."""
        self.trunk.rnn.reset(dones, hidden_state)

    def get_hidden_state(self) -> HiddenState:
        """The rollout hidden state (None before the first step)."""
        return self.trunk.rnn.hidden_state

    def detach_hidden_state(self, dones: torch.Tensor | None = None) -> None:
        """Detach the hidden state from the autograd graph."""
        self.trunk.rnn.detach_hidden_state(dones)


class SharedTrunkCritic(_RecurrentModel):
    """Value head on the actor's trunk (handed over by rsl-rl as ``cnns`` when share_cnn_encoders=True)."""

    def __init__(
        self,
        obs: TensorDict,
        obs_groups: dict[str, list[str]],
        obs_set: str,
        output_dim: int,
        cnns: nn.Module | None = None,
    ) -> None:
        """Attach a linear value head to the trunk ``cnns``; its observation set must be the actor's."""
        super().__init__()
        if not isinstance(cnns, MultimodalTrunk):
            raise ValueError(
                "SharedTrunkCritic needs the actor's trunk: set algorithm.share_cnn_encoders=True and use "
                "'mjav.rl.models:MultimodalRecurrentPolicy' as the actor"
            )
        if list(obs_groups[obs_set]) != cnns.groups:
            raise ValueError(
                f"SharedTrunkCritic observes the actor's groups {cnns.groups}, but obs_groups['{obs_set}'] "
                f"is {list(obs_groups[obs_set])}"
            )
        self.distribution: Distribution | None = None
        self._trunk = [cnns]  # a list keeps it out of parameters()/state_dict(): the actor owns and saves it
        self.head = nn.Linear(cnns.hidden_dim, output_dim)
        nn.init.orthogonal_(self.head.weight)
        nn.init.zeros_(self.head.bias)

    def forward(self, obs: TensorDict, masks: torch.Tensor | None = None, hidden_state: HiddenState = None, **_: object) -> torch.Tensor:
        """Values (N, 1) or (T, N, 1) from the actor's latent for the same observations."""
        return self.head(self._trunk[0].latent_for(obs, masks))

    def reset(self, dones: torch.Tensor | None = None, hidden_state: HiddenState = None) -> None:
        """No-op: the hidden state belongs to the actor's trunk."""

    def get_hidden_state(self) -> HiddenState:
        """None: storage keeps only the actor's hidden state."""
        return None

    def detach_hidden_state(self, dones: torch.Tensor | None = None) -> None:
        """No-op (see ``reset``)."""
