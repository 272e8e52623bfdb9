"""The multimodal recurrent policy: depth skipping, exact recurrent updates, shared trunk, config guards."""
from __future__ import annotations

import pytest
import torch
from rsl_rl.algorithms import PPO
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from mjav.rl.config import ConfigError, build_config
from mjav.rl.encoders import MultimodalTrunk
from mjav.rl.models import MultimodalRecurrentPolicy, SharedTrunkCritic
from mjav.rl.config import train_cfg

KEYS = ["depth", "spectrogram", "pointgoal", "depth_on"]


def make_obs(n: int, on: list[float] | None = None, hw: int = 40, seed: int = 0) -> TensorDict:
    g = torch.Generator().manual_seed(seed)
    on_t = torch.tensor(on if on is not None else [1.0] * n).view(n, 1)
    return TensorDict({
        "depth": torch.rand(n, 1, hw, hw, generator=g) * 10 * on_t.view(n, 1, 1, 1),
        "spectrogram": torch.rand(n, 2, 65, 26, generator=g),
        "pointgoal": torch.randn(n, 2, generator=g),
        "depth_on": on_t,
    }, batch_size=[n])


class FakeEnv(VecEnv):
    """Random observations with depth on every other step and frequent, uneven episode ends."""

    def __init__(self, n: int = 4, num_actions: int = 4) -> None:
        self.num_envs, self.num_actions, self.max_episode_length, self.device, self.cfg = n, num_actions, 50, "cpu", {}
        self.episode_length_buf = torch.zeros(n, dtype=torch.long)
        self.t = 0
        self.g = torch.Generator().manual_seed(1)

    def get_observations(self) -> TensorDict:
        on = [float((self.t + i) % 2 == 0) for i in range(self.num_envs)]
        return make_obs(self.num_envs, on, seed=self.t)

    def step(self, actions: torch.Tensor):
        self.t += 1
        dones = (torch.rand(self.num_envs, generator=self.g) < 0.3).long()
        return self.get_observations(), torch.rand(self.num_envs, generator=self.g), dones, {"time_outs": torch.zeros(self.num_envs)}


def small_cfg(critic: str = "mjav.rl.models:SharedTrunkCritic", **algorithm) -> dict:
    cfg = build_config("audiopointgoal", "test", ["env.num_envs=4"])
    cfg["runner"]["algorithm"].update(algorithm)
    if critic != "mjav.rl.models:SharedTrunkCritic":
        cfg["runner"]["critic"] = {**cfg["runner"]["actor"], "class_name": critic, "distribution_cfg": None}
    return train_cfg(cfg, KEYS) | {"multi_gpu": None, "num_steps_per_env": 12}


def make_alg(**kwargs) -> tuple[PPO, FakeEnv]:
    torch.manual_seed(0)
    env = FakeEnv()
    cfg = small_cfg(**kwargs)
    return PPO.construct_algorithm(env.get_observations(), env, cfg, "cpu"), env


def record_batches(module: torch.nn.Module) -> list[int]:
    sizes: list[int] = []
    module.register_forward_hook(lambda m, inp, out: sizes.append(inp[0].shape[0]))
    return sizes


def rollout(alg: PPO, env: FakeEnv, steps: int = 12) -> list[torch.Tensor]:
    obs, logits = env.get_observations(), []
    with torch.inference_mode():
        for _ in range(steps):
            alg.act(obs)
            logits.append(alg.actor.output_distribution_params[0].clone())
            obs, rew, dones, extras = env.step(alg.transition.actions)
            alg.process_env_step(obs, rew, dones, extras)
        alg.compute_returns(obs)
    return logits


def test_acting_runs_the_depth_cnn_on_on_frames_only() -> None:
    obs = make_obs(4, [1, 0, 1, 0])
    policy = MultimodalRecurrentPolicy(obs, {"actor": KEYS}, "actor", 4, encoder_dim=16, rnn_hidden_dim=16,
                                       distribution_cfg={"class_name": "mjav.rl.distributions:CategoricalDistribution"})
    sizes = record_batches(policy.trunk.encoders["depth"])
    actions = policy(obs, stochastic_output=True)
    assert actions.shape == (4, 4) and torch.all(actions.sum(1) == 1)
    assert sizes == [2]
    policy.reset()
    policy(make_obs(4, [0, 0, 0, 0]))
    assert sizes == [2], "no depth CNN call when every frame is off"
    # An off frame's depth content cannot matter: it is never read.
    policy.reset()
    a = policy.trunk(make_obs(4, [1, 0, 1, 0], seed=3))
    noisy = make_obs(4, [1, 0, 1, 0], seed=3)
    noisy["depth"][1] = 7.0
    policy.reset()
    assert torch.equal(a, policy.trunk(noisy))


@pytest.mark.parametrize("algorithm", ["mjav.rl.ppo:SegmentPPO", "PPO"])
def test_update_recomputes_the_rollout_exactly_and_skips_padding_and_off_frames(algorithm: str) -> None:
    alg, env = make_alg(class_name=algorithm)
    logits = torch.stack(rollout(alg, env))  # (T, N, A) as seen while acting
    sizes = record_batches(alg.actor.trunk.encoders["depth"])
    audio = record_batches(alg.actor.trunk.encoders["spectrogram"])
    batch = next(alg.storage.recurrent_mini_batch_generator(2, 1))  # first mini-batch: envs 0-1
    alg.actor(batch.observations, masks=batch.masks, hidden_state=batch.hidden_states[0], stochastic_output=True)
    assert torch.allclose(alg.actor.output_distribution_params[0], logits[:, :2], atol=1e-5)
    on_frames = int(alg.storage.observations["depth_on"][:, :2].sum())
    assert sizes == [on_frames] and audio == [12 * 2], "only valid frames encoded, depth only when on"
    if algorithm == "PPO":
        assert batch.masks.numel() > 12 * 2, "the fixture must produce padding"
    else:
        assert batch.observations.batch_size == torch.Size([12, 2]), "no padding at all"
    values = alg.critic(batch.observations, masks=batch.masks, hidden_state=batch.hidden_states[1])
    assert values.shape == (12, 2, 1) and audio == [12 * 2], "the shared critic reuses the actor's latent"


def test_ppo_update_learns_and_shared_weights_are_optimised_once() -> None:
    alg, env = make_alg()
    params = [p for g in alg.optimizer.param_groups for p in g["params"]]
    assert len(params) == len({id(p) for p in params})
    assert all(k.startswith("head.") for k in alg.critic.state_dict())
    before = alg.actor.trunk.encoders["depth"][0].weight.clone()
    rollout(alg, env)
    losses = alg.update()
    assert set(losses) >= {"value", "surrogate", "entropy"} and all(torch.isfinite(torch.tensor(v)) for v in losses.values())
    assert not torch.equal(before, alg.actor.trunk.encoders["depth"][0].weight)


def test_shared_critic_does_not_step_the_gru_twice() -> None:
    alg, env = make_alg()
    obs = env.get_observations()
    with torch.inference_mode():
        alg.act(obs)
        h_shared = alg.actor.get_hidden_state().clone()
        alg.actor.reset()
        alg.actor(obs)
    assert torch.equal(h_shared, alg.actor.get_hidden_state())


def test_unshared_critic_works_too() -> None:
    alg, env = make_alg(critic="mjav.rl.models:MultimodalRecurrentPolicy", share_cnn_encoders=False)
    assert isinstance(alg.critic, MultimodalRecurrentPolicy) and alg.critic.trunk is not alg.actor.trunk
    rollout(alg, env)
    assert all(torch.isfinite(torch.tensor(v)) for v in alg.update().values())


def test_scheduled_task_gets_eight_logits_and_blind_task_has_no_depth_cnn() -> None:
    obs = make_obs(2)
    policy = MultimodalRecurrentPolicy(obs, {"actor": KEYS}, "actor", 8, encoder_dim=8, rnn_hidden_dim=8,
                                       distribution_cfg={"class_name": "mjav.rl.distributions:CategoricalDistribution"})
    assert policy(obs, stochastic_output=True).shape == (2, 8)
    blind = MultimodalTrunk(obs, ["spectrogram", "pointgoal"], encoder_dim=8, rnn_hidden_dim=8)
    assert list(blind.encoders) == ["spectrogram"] and not blind.gated and blind.feature_dim == 8 + 2


def test_guards_raise_clear_errors() -> None:
    obs = make_obs(2)
    with pytest.raises(ValueError, match="too small"):
        MultimodalTrunk(make_obs(2, hw=20), ["depth"])
    # an image no registered sensor describes, without an encoders config, is refused naming both ways out
    with pytest.raises(ValueError, match="no sensor named 'thermal' is registered.*encoders.thermal"):
        MultimodalTrunk(TensorDict({"thermal": torch.zeros(2, 3, 64, 64)}, batch_size=[2]), ["thermal"])
    with pytest.raises(ValueError, match="unknown keys"):
        MultimodalTrunk(obs, KEYS, encoders={"depth": {"stride": 2}})
    with pytest.raises(ValueError, match="share_cnn_encoders=True"):
        SharedTrunkCritic(obs, {"critic": KEYS}, "critic", 1)
    trunk = MultimodalTrunk(obs, KEYS, encoder_dim=8, rnn_hidden_dim=8)
    with pytest.raises(ValueError, match="stepped|optimise them twice"):
        MultimodalRecurrentPolicy(obs, {"actor": KEYS}, "actor", 4, cnns=trunk)
    with pytest.raises(ValueError, match="observes the actor's groups"):
        SharedTrunkCritic(obs, {"critic": KEYS[:2]}, "critic", 1, cnns=trunk)


def test_config_validation_catches_silent_failures() -> None:
    with pytest.raises(ConfigError, match="learn nothing"):
        build_config("pointgoal", "test", ["env.num_envs=2", "runner.algorithm.num_mini_batches=4"])
    with pytest.raises(ConfigError, match="silently drop"):
        build_config("pointgoal", "test", ["env.num_envs=3", "runner.algorithm.num_mini_batches=2"])
    with pytest.raises(ConfigError, match="stepped twice"):
        build_config("pointgoal", "test", ["runner.critic.class_name=mjav.rl.models:MultimodalRecurrentPolicy"])
    with pytest.raises(ConfigError, match="needs runner.algorithm.share_cnn_encoders"):
        build_config("pointgoal", "test", ["runner.algorithm.share_cnn_encoders=false"])
    with pytest.raises(ConfigError, match="unknown key"):
        build_config("pointgoal", "test", ["runner.algorithm.entropy_cof=0.1"])
    with pytest.raises(ConfigError, match="unknown preset"):
        build_config("nope")
    if not torch.cuda.is_available():
        with pytest.raises(ConfigError, match="CUDA is not available"):
            build_config("pointgoal", "test", ["device=cuda"])


@pytest.mark.parametrize("budget", ["full", "quick", "test"])
def test_every_preset_builds_a_valid_config_and_model(budget: str) -> None:
    from mjav.rl.presets import AGENTS

    for agent in AGENTS:
        cfg = build_config(agent, budget)  # validation raises ConfigError on a setting that cannot work
        actor = cfg["runner"]["actor"]
        trunk = MultimodalTrunk(make_obs(2), KEYS, encoder_dim=8, rnn_hidden_dim=8,
                                pointgoal_encoding=actor["pointgoal_encoding"])
        assert trunk.feature_dim > 0
    if budget == "quick":  # the main job: recurrent mini-batches hold whole envs
        assert cfg["env"]["num_envs"] % cfg["runner"]["algorithm"]["num_mini_batches"] == 0


def test_torchrun_without_cuda_is_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    if torch.cuda.is_available():
        pytest.skip("this machine has CUDA")
    monkeypatch.setenv("WORLD_SIZE", "2")
    with pytest.raises(ConfigError, match="needs CUDA"):
        build_config("pointgoal", "test", ["device=cuda:0"])


def test_gru_step_loop_matches_nn_gru_with_resets() -> None:
    from mjav.rl.recurrence import gru_with_starts

    torch.manual_seed(0)
    gru = torch.nn.GRU(6, 5, num_layers=2)
    steps, envs = 9, 3
    x = torch.randn(steps, envs, 6, requires_grad=True)
    starts = torch.zeros(steps, envs, dtype=torch.bool)
    starts[0] = True
    starts[3, 1] = starts[4, 0] = starts[4, 2] = starts[7, 1] = True
    stored = torch.randn(steps, 2, envs, 5)  # a state per step, written in where a trajectory starts
    out = gru_with_starts(gru, x, starts, lambda t, idx: stored[t][:, idx])
    # reference: nn.GRU env by env, restarted from the stored state at each of its starts
    ref = torch.zeros(steps, envs, 5)
    for n in range(envs):
        cuts = starts[:, n].nonzero().squeeze(1).tolist() + [steps]
        for t0, t1 in zip(cuts[:-1], cuts[1:]):
            y, _ = gru(x[t0:t1, n:n + 1], stored[t0][:, n:n + 1].contiguous())
            ref[t0:t1, n] = y[:, 0]
    assert torch.allclose(out, ref, atol=1e-5)
    out.sum().backward()
    assert x.grad is not None and torch.isfinite(x.grad).all() and gru.weight_hh_l1.grad is not None
    with pytest.raises(ValueError, match="first step"):
        gru_with_starts(gru, x, torch.zeros(steps, envs, dtype=torch.bool), lambda t, idx: stored[t][:, idx])


def test_bf16_encoders_give_float32_features_close_to_fp32() -> None:
    obs = make_obs(6, [1, 0, 1, 1, 0, 1])
    torch.manual_seed(0)
    fp32 = MultimodalTrunk(obs, KEYS, encoder_dim=32, rnn_hidden_dim=16)
    torch.manual_seed(0)
    bf16 = MultimodalTrunk(obs, KEYS, encoder_dim=32, rnn_hidden_dim=16, encoder_precision="bf16")
    with torch.no_grad():
        a, b = fp32.encode(obs.to_dict()), bf16.encode(obs.to_dict())
    assert b.dtype == torch.float32 and not torch.equal(a, b), "bf16 must actually run in bf16"
    assert torch.allclose(a, b, rtol=0.05, atol=0.05 * float(a.abs().max()))
    with pytest.raises(ValueError, match="encoder_precision"):
        MultimodalTrunk(obs, KEYS, encoder_precision="fp16")


def test_polar_pointgoal_encoding_feeds_distance_and_bearing() -> None:
    from mjav.rl.encoders import polar

    goals = torch.tensor([[3.0, 4.0], [0.0, -2.0], [0.0, 0.0]])
    expected = torch.tensor([[5.0, 0.6, 0.8], [2.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    assert torch.allclose(polar(goals), expected)
    obs = make_obs(3)
    obs["pointgoal"] = goals
    identity = MultimodalTrunk(obs, KEYS, encoder_dim=8, rnn_hidden_dim=8)
    trunk = MultimodalTrunk(obs, KEYS, encoder_dim=8, rnn_hidden_dim=8, pointgoal_encoding="polar")
    assert trunk.feature_dim == identity.feature_dim + 1
    with torch.no_grad():
        feats = trunk.encode(obs.to_dict())
    assert torch.allclose(feats[:, -4:-1], expected)  # vector groups in order: pointgoal (polar), depth_on
    with pytest.raises(ValueError, match="pointgoal_encoding"):
        MultimodalTrunk(obs, KEYS, pointgoal_encoding="log")


def test_polar_log_encoding_adds_log_distance_that_resolves_the_success_radius() -> None:
    from mjav.rl.encoders import polar

    goals = torch.tensor([[0.2, 0.0], [0.0, 0.25], [0.0, 0.0], [6.0, -8.0]])
    feats = polar(goals, log_distance=True)
    assert feats.shape == (4, 4)
    assert torch.allclose(feats[:, [0, 2, 3]], polar(goals))  # distance, cos, sin as "polar"
    assert torch.allclose(feats[:, 1], torch.log(torch.tensor([0.21, 0.26, 0.01, 10.01])))
    # near the goal the log feature separates 0.2 from 0.25 m four times more than metres do
    assert float(feats[1, 1] - feats[0, 1]) > 4 * float(feats[1, 0] - feats[0, 0])
    obs = make_obs(4)
    obs["pointgoal"] = goals
    plain = MultimodalTrunk(obs, KEYS, encoder_dim=8, rnn_hidden_dim=8, pointgoal_encoding="polar")
    trunk = MultimodalTrunk(obs, KEYS, encoder_dim=8, rnn_hidden_dim=8, pointgoal_encoding="polar_log")
    assert trunk.feature_dim == plain.feature_dim + 1
    with torch.no_grad():
        assert torch.allclose(trunk.encode(obs.to_dict())[:, -5:-1], feats)  # then depth_on


def test_polar_fourier_encoding_makes_the_step_trap_one_threshold() -> None:
    from mjav.rl.encoders import DISTANCE_PERIODS, polar

    goals = torch.tensor([[0.2, 0.0], [0.0, 0.25], [0.7, 0.0], [6.0, -8.0]])
    feats = polar(goals, log_distance=True, periods=DISTANCE_PERIODS)
    assert feats.shape == (4, 4 + 2 * len(DISTANCE_PERIODS))
    assert torch.allclose(feats[:, :4], polar(goals, log_distance=True))  # polar_log first
    half = DISTANCE_PERIODS.index(0.5)
    sin_half, cos_half = feats[:, 4 + 2 * half], feats[:, 5 + 2 * half]
    assert torch.allclose(sin_half[[0, 2]], sin_half[[2, 0]], atol=1e-5)  # 0.2 and 0.7 m: one 0.5 m step apart
    assert torch.allclose(cos_half[0], cos_half[2], atol=1e-5)
    assert torch.allclose(feats[3, 4:], torch.tensor([0.0, 1.0] * 4), atol=1e-4)  # 10 m: whole periods
    # walking straight at the goal in 0.5 m steps ends 0.2-0.3 m away iff distance mod 0.5 is in (0.2, 0.3):
    # in metres a sawtooth, with these features one threshold on one of them
    d = torch.linspace(0.01, 4.0, 3991)
    trapped = ((d % 0.5) > 0.2) & ((d % 0.5) < 0.3)
    f = polar(torch.stack([d, torch.zeros_like(d)], -1), periods=(0.5,))
    detector = -f[:, 4] > torch.cos(torch.tensor(0.2 * torch.pi))
    edge = ((d % 0.5 - 0.2).abs() < 1e-3) | ((d % 0.5 - 0.3).abs() < 1e-3)  # float rounding at the edges
    assert bool((detector == trapped)[~edge].all()) and int(trapped.sum()) > 700
    obs = make_obs(4)
    obs["pointgoal"] = goals
    log = MultimodalTrunk(obs, KEYS, encoder_dim=8, rnn_hidden_dim=8, pointgoal_encoding="polar_log")
    trunk = MultimodalTrunk(obs, KEYS, encoder_dim=8, rnn_hidden_dim=8, pointgoal_encoding="polar_fourier")
    assert trunk.feature_dim == log.feature_dim + 2 * len(DISTANCE_PERIODS)
    with torch.no_grad():
        assert torch.allclose(trunk.encode(obs.to_dict())[:, -13:-1], feats)  # then depth_on


def _conv_out(size: int, kernel: int, stride: int) -> int:
    return (size - kernel) // stride + 1


def test_policy_reports_its_own_encoder_flops_default_and_small() -> None:
    from mjav.suite.energy_hook import reference_encoder_flops

    obs = make_obs(1, hw=128)
    dist = {"class_name": "mjav.rl.distributions:CategoricalDistribution"}
    default = MultimodalRecurrentPolicy(obs, {"actor": KEYS}, "actor", 4, distribution_cfg=dist)
    # by hand: depth 128 -> 31 -> 14 -> 6 (strides 4/2/2), spectrogram 65x26 -> 31x11 -> 15x5 -> 13x3; 2 FLOPs/MAC
    depth = 2 * (31 * 31 * 32 * 8 * 8 * 1 + 14 * 14 * 64 * 4 * 4 * 32 + 6 * 6 * 64 * 3 * 3 * 64 + 64 * 6 * 6 * 512)
    audio = 2 * (31 * 11 * 32 * 5 * 5 * 2 + 15 * 5 * 64 * 3 * 3 * 32 + 13 * 3 * 64 * 3 * 3 * 64 + 64 * 13 * 3 * 512)
    core = 2 * 3 * (1027 * 512 + 512 * 512) + 2 * 512 * 4  # GRU(512 + 512 + pointgoal 2 + depth_on 1) + actor head
    assert default.encoder_flops() == {"depth": depth, "spectrogram": audio, "core": core}
    assert depth == 21_794_816
    # the energy model's fallback for scripted policies is this same default layout
    assert reference_encoder_flops(vector_dim=3, num_actions=4) == default.encoder_flops()

    small_obs = make_obs(1, hw=40)
    small = MultimodalRecurrentPolicy(small_obs, {"actor": ["depth", "pointgoal"]}, "actor", 8, encoder_dim=16,
                                      rnn_hidden_dim=8, distribution_cfg=dist)
    h = _conv_out(_conv_out(_conv_out(40, 8, 4), 4, 2), 3, 2)  # 40 -> 9 -> 3 -> 1
    d_small = 2 * (9 * 9 * 32 * 64 + 3 * 3 * 64 * 16 * 32 + h * h * 64 * 9 * 64 + 64 * h * h * 16)
    assert small.encoder_flops() == {"depth": d_small, "core": 2 * 3 * (18 * 8 + 8 * 8) + 2 * 8 * 8}
