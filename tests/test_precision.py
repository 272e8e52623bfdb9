"""encoder_precision="auto": bf16 only where it times faster on this machine."""
from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict

from mjav.rl import precision
from mjav.rl.encoders import MultimodalTrunk


def _obs() -> TensorDict:
    return TensorDict({"depth": torch.rand(2, 1, 40, 40), "pointgoal": torch.rand(2, 2)}, batch_size=[2])


@pytest.mark.parametrize("fp32_s, bf16_s, expected", [(1.5, 1.0, "bf16"), (1.1, 1.0, "fp32"), (1.0, 2.0, "fp32")])
def test_auto_picks_bf16_only_when_it_is_measured_faster(monkeypatch, fp32_s, bf16_s, expected):
    monkeypatch.setattr(precision, "_CHOICES", {})
    monkeypatch.setattr(precision, "_step_seconds", lambda enc, shapes, bf16, batch, reps: bf16_s if bf16 else fp32_s)
    trunk = MultimodalTrunk(_obs(), ["depth", "pointgoal"], encoder_dim=32, rnn_hidden_dim=16,
                            encoder_precision="auto")
    assert trunk.encoder_precision == expected and trunk.bf16 == (expected == "bf16")
    assert list(precision.measured_choices().values())[0][0] == expected


def test_auto_times_once_per_layout_and_explicit_choices_are_kept(monkeypatch):
    monkeypatch.setattr(precision, "_CHOICES", {})
    calls = []
    real = precision._step_seconds
    monkeypatch.setattr(precision, "_step_seconds", lambda *a: calls.append(a[2]) or real(*a[:3], 4, 1))
    for _ in range(2):
        trunk = MultimodalTrunk(_obs(), ["depth", "pointgoal"], encoder_dim=32, rnn_hidden_dim=16,
                                encoder_precision="auto")
        assert trunk.encoder_precision in ("fp32", "bf16")
    assert sorted(calls) == [False] * 3 + [True] * 3  # 3 alternating rounds, once, not once per model
    for explicit in ("fp32", "bf16"):
        assert MultimodalTrunk(_obs(), ["depth"], encoder_dim=32, rnn_hidden_dim=16,
                               encoder_precision=explicit).encoder_precision == explicit
    with pytest.raises(ValueError, match="encoder_precision must be one of 'fp32', 'bf16', 'auto', got 'fp16'"):
        MultimodalTrunk(_obs(), ["depth"], encoder_dim=32, rnn_hidden_dim=16, encoder_precision="fp16")


def test_timing_leaves_the_global_rng_alone(monkeypatch):
    """A fresh process times the layout and a warm one does not: the weights and the actions sampled after
    must not depend on which (mjav-eval reproduces the campaign's curve points only then)."""
    monkeypatch.setattr(precision, "_CHOICES", {})
    encoders = {"depth": torch.nn.Sequential(torch.nn.Conv2d(1, 4, 5, 4), torch.nn.Flatten())}
    torch.manual_seed(7)
    state = torch.random.get_rng_state()
    precision.resolve_encoder_precision("auto", encoders, {"depth": (1, 40, 40)}, batch=4, reps=1)
    assert precision.measured_choices(), "the layout was not timed"
    assert torch.equal(torch.random.get_rng_state(), state)

