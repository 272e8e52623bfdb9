"""CategoricalDistribution: the same numbers as torch.distributions.Categorical, carried as one-hot rows."""
from __future__ import annotations

import pytest
import torch
import torch.nn.functional as F
from torch.distributions import Categorical, kl_divergence

from mjav.rl.distributions import CategoricalDistribution


@pytest.fixture()
def logits() -> torch.Tensor:
    g = torch.Generator().manual_seed(0)
    out = torch.randn(5, 7, 4, generator=g) * 3
    out[0, 0] = torch.tensor([0.0, -float("inf"), 2.0, -float("inf")])  # masked actions
    return out


def test_log_prob_entropy_and_kl_match_torch(logits: torch.Tensor) -> None:
    dist = CategoricalDistribution(4)
    dist.update(logits)
    ref = Categorical(logits=logits)
    actions = ref.sample()
    assert torch.allclose(dist.log_prob(F.one_hot(actions, 4).float()), ref.log_prob(actions), atol=1e-6)
    assert torch.allclose(dist.entropy, ref.entropy(), atol=1e-6)
    assert torch.isfinite(dist.entropy).all()
    other = torch.randn_like(logits)
    assert torch.allclose(dist.kl_divergence((logits,), (other,)), kl_divergence(ref, Categorical(logits=other)),
                          atol=1e-5)
    assert torch.allclose(dist.mean, ref.probs, atol=1e-6)
    assert torch.allclose(dist.std.square(), ref.probs * (1 - ref.probs), atol=1e-6)


def test_samples_are_one_hot_with_the_right_frequencies() -> None:
    torch.manual_seed(0)
    probs = torch.tensor([0.1, 0.2, 0.3, 0.4])
    dist = CategoricalDistribution(4)
    dist.update(probs.log().expand(20000, 4))
    sample = dist.sample()
    assert sample.shape == (20000, 4) and sample.dtype == torch.float32
    assert torch.all(sample.sum(dim=1) == 1)
    assert torch.allclose(sample.mean(dim=0), probs, atol=0.015)
    assert torch.equal(dist.deterministic_output(probs.log().expand(3, 4)), F.one_hot(torch.tensor([3, 3, 3]), 4).float())


def test_masked_action_is_never_sampled(logits: torch.Tensor) -> None:
    dist = CategoricalDistribution(4)
    dist.update(logits[0, 0].expand(1000, 4))
    assert dist.sample()[:, [1, 3]].sum() == 0


def test_bad_shapes_and_use_before_update_raise() -> None:
    dist = CategoricalDistribution(4)
    with pytest.raises(RuntimeError, match="before update"):
        _ = dist.entropy
    with pytest.raises(ValueError, match="last dimension 4"):
        dist.update(torch.zeros(2, 3))
    dist.update(torch.zeros(2, 4))
    with pytest.raises(ValueError, match="one-hot rows of width 4"):
        dist.log_prob(torch.zeros(2, 1))
    with pytest.raises(ValueError, match="at least 2"):
        CategoricalDistribution(1)


def test_init_gives_near_uniform_policy() -> None:
    head = torch.nn.Linear(32, 8)
    CategoricalDistribution(8).init_mlp_weights(head)
    dist = CategoricalDistribution(8)
    dist.update(head(torch.randn(64, 32)))
    assert torch.allclose(dist.entropy, torch.full((64,), torch.log(torch.tensor(8.0)).item()), atol=0.01)


def test_initial_probs_set_the_untrained_policy() -> None:
    torch.manual_seed(0)
    prior = [0.02, 0.6, 0.19, 0.19]
    head = torch.nn.Linear(32, 4)
    CategoricalDistribution(4, initial_probs=[2, 60, 19, 19]).init_mlp_weights(head)  # weights, normalised
    dist = CategoricalDistribution(4)
    dist.update(head(torch.randn(256, 32)))
    assert torch.allclose(dist.mean.mean(0), torch.tensor(prior), atol=0.01)
    for bad in ([0.5, 0.5], [1, 0, 1, 1], [1, float("nan"), 1, 1]):
        with pytest.raises(ValueError, match="initial_probs must be 4 positive"):
            CategoricalDistribution(4, initial_probs=bad)


def test_the_depth_requesting_agents_start_from_the_request_prior() -> None:
    """The scheduled and constrained presets' untrained policies move uniformly, as every agent's do, and
    request depth on 10% of steps (a uniform start requests it on half and learned to stop at once)."""
    from mjav.rl.config import build_config
    from mjav.rl.presets import AGENTS, schedules_depth

    torch.manual_seed(0)
    for agent in AGENTS:
        probs = build_config(agent, "full", [])["runner"]["actor"]["distribution_cfg"]["initial_probs"]
        if not schedules_depth(agent):
            assert probs is None, agent  # four actions, uniform
            continue
        head = torch.nn.Linear(32, 8)
        CategoricalDistribution(8, initial_probs=probs).init_mlp_weights(head)
        dist = CategoricalDistribution(8)
        dist.update(head(torch.randn(512, 32)))
        p = dist.mean.mean(0)
        motion = p[:4] + p[4:]
        assert torch.allclose(motion, torch.full((4,), 0.25), atol=0.01), (agent, motion)
        assert p[4:].sum().item() == pytest.approx(0.1, abs=0.01), (agent, p)
