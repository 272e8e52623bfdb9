"""The depth-request penalty phased in over training (``depth_penalty_ramp: [start, end]`` in frames).

The task charges its full ``depth_penalty`` (the reference paper's -0.3) on every step whose action
requests depth; this wrapper gives the uncharged part back, so the agent pays nothing before ``start``
frames, a share growing linearly to the whole penalty at ``end``, and the task's reward from then on.
An agent that pays the full price from the first frame drops its requests before it has learned what
depth buys (docs/campaign.md, "A quarter of the steps with depth at the start does not keep it on");
the ramp lets it train as the always-on agent does first.

The frame count is the run's: training resumed at iteration ``k`` starts the count at ``k`` iterations'
frames (``mjav.rl.training.train``), so a run stopped and continued, on this machine or from committed
weights on another, follows the same ramp. Evaluation runs the task's reward, unwrapped.
"""
from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDict

from mjav.envs.vec import MjavVecEnv
from mjav.rl.wrappers import VecEnvWrapper
from mjav.suite.navigation import NUM_MOTIONS


def penalty_share(frames: int, start: int, end: int) -> float:
    """The share of the penalty charged after ``frames`` frames: 0 before ``start``, 1 from ``end`` on."""
    if frames >= end:
        return 1.0
    if frames < start:
        return 0.0
    return (frames - start) / (end - start)


class RequestPenaltyRamp(VecEnvWrapper):
    """Gives back ``(1 - penalty_share) * |depth_penalty|`` on each step whose action requests depth.

    Every request action is charged in the tasks the config check lets through (a depth-scheduling task
    with a penalty and no energy budget, whose gate grants every request), so the action tells the charge.
    """

    def __init__(self, env: MjavVecEnv, depth_penalty: float, start: int, end: int, frames_done: int = 0,
                 frames_per_step: int | None = None) -> None:
        """``frames_done``: the run's frames before this segment; ``frames_per_step``: frames one step adds
        (default ``env.num_envs``; times the ranks under torchrun)."""
        super().__init__(env)
        self.depth_penalty, self.start, self.end = float(depth_penalty), int(start), int(end)
        self.frames = int(frames_done)
        self.frames_per_step = int(frames_per_step or env.num_envs)

    @property
    def charged_penalty(self) -> float:
        """The penalty a request pays now."""
        return self.depth_penalty * penalty_share(self.frames, self.start, self.end)

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        """Step and give back the part of the penalty not yet charged."""
        requested = np.asarray(self.env.action_indices(actions)) >= NUM_MOTIONS
        refund = self.charged_penalty - self.depth_penalty  # >= 0: the task charged the whole penalty
        obs, rewards, dones, extras = self.env.step(actions)
        if refund:
            rewards = rewards + refund * torch.as_tensor(requested, dtype=rewards.dtype, device=rewards.device)
        extras["log"]["Reward/depth_penalty"] = torch.tensor([self.charged_penalty])
        self.frames += self.frames_per_step
        return obs, rewards, dones, extras
