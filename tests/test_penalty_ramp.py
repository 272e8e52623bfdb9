"""The depth-request penalty phased in over training: what a request pays at each frame, that only a
request is given anything back, that a resumed run continues the ramp where it stopped, and the config
check naming the key."""
from __future__ import annotations

import pytest
import torch

from mjav.envs.vec import MjavVecEnv
from mjav.errors import ConfigError
from mjav.rl.config import build_config, penalty_ramp
from mjav.rl.penalty_ramp import RequestPenaltyRamp, penalty_share
from mjav.rl.training import env_factory

#: the cheapest depth-scheduling task (no audio): 8 actions, -0.3 per request
SCHEDULED_TOY = ["env.task=pointgoal_scheduled", "env.num_envs=1"]


def test_the_share_charged_grows_from_start_to_end():
    assert [penalty_share(f, 100, 300) for f in (0, 99, 100, 200, 299, 300, 10_000)] == [0, 0, 0, 0.5, 0.995, 1, 1]
    assert penalty_share(5, 10, 10) == 0 and penalty_share(10, 10, 10) == 1  # a step, not a ramp


def test_a_request_pays_the_ramps_share_of_the_penalty_and_nothing_else_changes():
    cfg = build_config("pointgoal", "test", SCHEDULED_TOY)
    plain = MjavVecEnv(env_factory(cfg), num_envs=1, num_workers=1, base_seed=3)
    ramped = RequestPenaltyRamp(MjavVecEnv(env_factory(cfg), num_envs=1, num_workers=1, base_seed=3),
                                -0.3, start=2, end=6, frames_done=0, frames_per_step=1)
    try:
        given_back, charged = [], []
        for action in (5, 5, 5, 1, 6, 5, 5, 7, 2):  # 5/6/7: forward/left/right with a request; 1, 2: without
            a = torch.tensor([action])
            _, r0, d0, _ = plain.step(a)
            _, r1, d1, extras = ramped.step(a)
            assert torch.equal(d0, d1)  # the same episode: the wrapper changes the reward only
            given_back.append(round(float(r1 - r0), 5))
            charged.append(round(extras["log"]["Reward/depth_penalty"].item(), 5))
    finally:
        plain.close()
        ramped.close()
    # frames 0, 1: free; 2 -> 6: 0, 0.25, 0.5, 0.75 of -0.3 charged; from 6 on the task's full -0.3
    assert charged == [0, 0, 0, -0.075, -0.15, -0.225, -0.3, -0.3, -0.3]
    assert given_back == [0.3, 0.3, 0.3, 0, 0.15, 0.075, 0, 0, 0]  # frame 3 (action 1) requested nothing


def test_a_resumed_run_continues_the_ramp_where_it_stopped(tmp_path, monkeypatch):
    import mjav.rl.training as training

    started = []

    class Recording(RequestPenaltyRamp):
        def __init__(self, env, *args, **kwargs):
            super().__init__(env, *args, **kwargs)
            started.append((self.frames, self.frames_per_step, self.start, self.end))

    monkeypatch.setattr(training, "RequestPenaltyRamp", Recording)
    overrides = SCHEDULED_TOY[:1] + ["env.num_envs=2", "runner.num_steps_per_env=4", "depth_penalty_ramp=[8, 1k]"]
    cfg = build_config("pointgoal", "test", overrides + ["runner.max_iterations=1"])
    training.train(cfg, tmp_path / "run")
    training.train(build_config("pointgoal", "test", overrides + ["runner.max_iterations=3"]), tmp_path / "run",
                   resume=tmp_path / "run")
    assert started == [(0, 2, 8, 1000), (8, 2, 8, 1000)]  # 1 iteration of 2 envs x 4 steps done: 8 frames
    assert build_config("pointgoal", "test", overrides)["depth_penalty_ramp"] == [8, "1k"]  # as written, read when training starts


def test_the_config_check_names_the_key_and_what_to_change():
    assert penalty_ramp(build_config("scheduled", "test", ["depth_penalty_ramp=[500k, 1M]"])) == (-0.3, 500_000,
                                                                                                  1_000_000)
    assert penalty_ramp(build_config("scheduled", "test", ["depth_penalty_ramp=[0, 1M]"]))[1] == 0
    assert penalty_ramp(build_config("scheduled", "test")) is None
    for agent, ramp, message in (
            ("audiopointgoal", "[500k, 1M]", "task 'audiopointgoal' does not request depth"),
            ("scheduled", "[1M, 500k]", r"start \(1,000,000 frames\) is after end \(500,000\)"),
            ("scheduled", "500k", r"write \[start, end\] in frames"),
            ("scheduled", "[500k, soon]", "is not a frame count"),
            ("constrained", "[500k, 1M]", "with a constraint: the energy budget prices depth already")):
        with pytest.raises(ConfigError, match=message):
            build_config(agent, "test", [f"depth_penalty_ramp={ramp}"])
    with pytest.raises(ConfigError, match="depth_penalty is 0 for 'audiopointgoal_scheduled': nothing to phase in"):
        build_config("scheduled", "test", ["depth_penalty_ramp=[500k, 1M]", "env.task_kwargs.depth_penalty=0"])
