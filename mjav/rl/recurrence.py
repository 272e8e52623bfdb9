"""A GRU over a rollout whose trajectories start anywhere: one input projection, then a step loop.

``nn.GRU`` cannot reset some batch entries mid-sequence, so a rollout with episode ends has to be
cut wherever any env starts a trajectory and each piece run as its own call. With short episodes
(an untrained agent stops within a few steps) that is one call per time step, each projecting its
own inputs and accumulating every weight's gradient separately: measured as the largest share of the
PPO update on CPU. Here the input projection of every layer is one matrix product over the whole
(T, N) rollout and only the hidden-to-hidden product runs per step, with the stored state written
in where a trajectory starts. Same weights, gate order (r, z, n) and results as ``nn.GRU`` (a test
holds them to 1e-5).
"""
from __future__ import annotations

from collections.abc import Callable

import torch
import torch.nn as nn


def gru_with_starts(gru: nn.GRU, x: torch.Tensor, starts: torch.Tensor,
                    start_state: Callable[[int, torch.Tensor], torch.Tensor]) -> torch.Tensor:
    """Outputs (T, N, H) of ``gru`` (a unidirectional, sequence-first ``nn.GRU`` with biases) on ``x`` (T, N, F).

    Where ``starts[t, n]`` is True the state of env n is replaced, before step t, by
    ``start_state(t, envs)`` (L, len(envs), H) for the envs starting there; ``starts[0]`` must be all True.
    """
    if gru.bidirectional or gru.batch_first or not gru.bias:
        raise ValueError("gru_with_starts needs a unidirectional, sequence-first nn.GRU with biases")
    steps, envs = starts.shape
    if not bool(starts[0].all()):
        raise ValueError("every env must start a trajectory at the first step of the rollout")
    hidden = gru.hidden_size
    # per step: which envs (re)start there, and their stored states for every layer
    restarts = {0: (None, start_state(0, torch.arange(envs, device=x.device)))}
    for t in starts[1:].any(dim=1).nonzero().squeeze(1).add(1).tolist():
        idx = starts[t].nonzero().squeeze(1)
        restarts[t] = (idx, start_state(t, idx))
    layer_in = x
    for layer in range(gru.num_layers):
        w_ih, w_hh = getattr(gru, f"weight_ih_l{layer}"), getattr(gru, f"weight_hh_l{layer}")
        b_ih, b_hh = getattr(gru, f"bias_ih_l{layer}"), getattr(gru, f"bias_hh_l{layer}")
        gi = torch.addmm(b_ih, layer_in.reshape(steps * envs, -1), w_ih.t()).view(steps, envs, 3 * hidden)
        # unbind, not gi[t]: the backward of T separate selections would build T zero-filled copies of gi
        gi_steps = gi.unbind(0)
        w_hh_t = w_hh.t()
        h = restarts[0][1][layer]
        outputs = []
        for t in range(steps):
            if t in restarts and t > 0:
                idx, state = restarts[t]
                h = h.index_copy(0, idx, state[layer])
            gh = torch.addmm(b_hh, h, w_hh_t)
            g = gi_steps[t]
            rz = torch.sigmoid(g[:, :2 * hidden] + gh[:, :2 * hidden])
            n = torch.tanh(torch.addcmul(g[:, 2 * hidden:], rz[:, :hidden], gh[:, 2 * hidden:]))
            h = torch.lerp(n, h, rz[:, hidden:])  # (1 - z) n + z h
            outputs.append(h)
        layer_in = torch.stack(outputs)
    return layer_in
