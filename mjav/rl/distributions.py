"""A categorical action distribution that plugs into rsl-rl's model interface.

rsl-rl 5.x only ships continuous distributions (Gaussian, Beta). Its models call a distribution through
``update(mlp_output)``, ``sample()``, ``log_prob(outputs)``, ``entropy``, ``params`` and ``kl_divergence``;
rollout storage keeps actions as float rows of width ``env.num_actions``. So a discrete action is carried
as a one-hot row of width ``num_actions``: storage, the PPO ratio and the KL schedule all work unchanged,
and the vectorized environment turns a row back into an index with ``argmax``.

Resolved by rsl-rl's config as ``{"class_name": "mjav.rl.distributions:CategoricalDistribution"}``.
"""
from __future__ import annotations

import torch
import torch.nn as nn
import torch.nn.functional as F
from rsl_rl.modules.distribution import Distribution


def _safe_log_probs(logits: torch.Tensor) -> torch.Tensor:
    """Normalised log-probabilities with -inf replaced by the most negative finite value.

    torch.distributions.Categorical does the same clamp so that ``0 * log 0`` in the entropy is 0, not NaN.
    """
    log_p = logits - logits.logsumexp(dim=-1, keepdim=True)
    return log_p.clamp(min=torch.finfo(log_p.dtype).min)


class CategoricalDistribution(Distribution):
    """Categorical distribution over ``output_dim`` actions, sampled as one-hot float rows.

    ``log_prob`` and ``entropy`` equal those of ``torch.distributions.Categorical(logits=...)`` (tests check this).
    """

    def __init__(self, output_dim: int, init_gain: float = 0.01, initial_probs: list[float] | None = None) -> None:
        """Create the distribution; ``init_gain`` is the orthogonal gain of the logits layer (seed: 0.01).

        ``initial_probs`` (one positive weight per action, normalised) sets the logits' biases to their
        logs, so the untrained policy acts with about these probabilities instead of uniformly (e.g. the
        training benchmark's agent stops rarely and turns depth on a quarter of the time).
        """
        if output_dim < 2:
            raise ValueError(f"CategoricalDistribution needs at least 2 actions, got output_dim={output_dim}")
        if initial_probs is not None:
            p = torch.as_tensor(initial_probs, dtype=torch.float32)
            if p.shape != (output_dim,) or not bool(torch.isfinite(p).all() and (p > 0).all()):
                raise ValueError(f"initial_probs must be {output_dim} positive numbers, got {list(initial_probs)}")
            initial_probs = (p / p.sum()).tolist()
        super().__init__(output_dim)
        self.init_gain = init_gain
        self.initial_probs = initial_probs
        self._log_probs: torch.Tensor | None = None

    def _require(self) -> torch.Tensor:
        if self._log_probs is None:
            raise RuntimeError("CategoricalDistribution used before update(logits) was called")
        return self._log_probs

    def update(self, mlp_output: torch.Tensor) -> None:
        """Set the distribution from raw logits of shape (..., output_dim)."""
        if mlp_output.shape[-1] != self.output_dim:
            raise ValueError(f"expected logits with last dimension {self.output_dim}, got shape {tuple(mlp_output.shape)}")
        self._log_probs = _safe_log_probs(mlp_output)

    def sample(self) -> torch.Tensor:
        """Sample one action per row, returned one-hot as float (same dtype as the logits)."""
        log_p = self._require()
        flat = log_p.reshape(-1, self.output_dim).exp()
        index = torch.multinomial(flat, 1).reshape(log_p.shape[:-1])
        return F.one_hot(index, self.output_dim).to(log_p.dtype)

    def deterministic_output(self, mlp_output: torch.Tensor) -> torch.Tensor:
        """The most likely action (argmax of the logits), one-hot."""
        return F.one_hot(mlp_output.argmax(dim=-1), self.output_dim).to(mlp_output.dtype)

    def as_deterministic_output_module(self) -> nn.Module:
        """Export-friendly module mapping logits to a one-hot argmax."""
        return _ArgmaxOneHot(self.output_dim)

    @property
    def input_dim(self) -> int:
        """Number of logits the head must produce."""
        return self.output_dim

    @property
    def mean(self) -> torch.Tensor:
        """Mean of the one-hot sample, i.e. the action probabilities."""
        return self._require().exp()

    @property
    def std(self) -> torch.Tensor:
        """Standard deviation of each one-hot component, sqrt(p (1 - p)); rsl-rl logs its mean."""
        p = self.mean
        return (p * (1.0 - p)).sqrt()

    @property
    def entropy(self) -> torch.Tensor:
        """Entropy per row, -sum p log p."""
        log_p = self._require()
        return -(log_p.exp() * log_p).sum(dim=-1)

    @property
    def params(self) -> tuple[torch.Tensor, ...]:
        """The normalised log-probabilities (what storage keeps for the KL schedule)."""
        return (self._require(),)

    def log_prob(self, outputs: torch.Tensor) -> torch.Tensor:
        """Log-probability of actions given as one-hot rows (..., output_dim); the argmax is the action."""
        log_p = self._require()
        if outputs.shape[-1] != self.output_dim:
            raise ValueError(
                f"actions must be one-hot rows of width {self.output_dim}, got shape {tuple(outputs.shape)}"
            )
        index = outputs.argmax(dim=-1, keepdim=True)
        return log_p.gather(-1, index).squeeze(-1)

    def kl_divergence(self, old_params: tuple[torch.Tensor, ...], new_params: tuple[torch.Tensor, ...]) -> torch.Tensor:
        """KL(old || new) per row from two sets of (unnormalised or normalised) logits."""
        old = _safe_log_probs(old_params[0])
        new = _safe_log_probs(new_params[0])
        return (old.exp() * (old - new)).sum(dim=-1)

    def init_mlp_weights(self, mlp: nn.Module) -> None:
        """Orthogonal init with a small gain on the last linear layer: near-uniform initial policy (SoundSpaces' CategoricalNet)."""
        last = [m for m in mlp.modules() if isinstance(m, nn.Linear)][-1]
        nn.init.orthogonal_(last.weight, gain=self.init_gain)
        nn.init.zeros_(last.bias)
        if self.initial_probs is not None:
            with torch.no_grad():
                last.bias.copy_(torch.log(torch.tensor(self.initial_probs)))


class _ArgmaxOneHot(nn.Module):
    """Logits -> one-hot argmax, for TorchScript/ONNX export."""

    def __init__(self, num_actions: int) -> None:
        super().__init__()
        self.num_actions = num_actions

    def forward(self, logits: torch.Tensor) -> torch.Tensor:
        return F.one_hot(logits.argmax(dim=-1), self.num_actions).to(logits.dtype)
