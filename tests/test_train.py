"""End to end on the real suite: train a tiny agent, checkpoint, resume, evaluate; the energy constraint."""
from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from mjav.envs.vec import MjavVecEnv
from mjav.errors import ConfigError
from mjav.rl.config import build_config, load_config
from mjav.rl.constrained import LagrangianEnergy
from mjav.rl.cli import eval_main
from mjav.rl.cli import train_main
from mjav.rl.training import env_factory, make_env, train_cfg
from mjav.rl.checkpoints import CheckpointError, load_checkpoint
from mjav.rl.runner import MjavRunner


#: the smallest PointGoal training run: two envs, two steps per env and iteration
TINY_POINTGOAL = ["--preset", "pointgoal", "--budget", "test", "--set", "env.num_envs=2", "--set", "runner.num_steps_per_env=2"]


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("runs")
    assert train_main(["--preset", "pointgoal", "--budget", "test", "--log-dir", str(root), "--run-name", "r"]) == 0
    return root / "pointgoal" / "r"


def test_training_writes_config_checkpoints_and_tensorboard(run: Path) -> None:
    assert {"config.yaml", "model_0.pt", "model_1.pt"} <= {p.name for p in run.iterdir()}
    assert list(run.glob("events.out.tfevents.*"))
    cfg = load_config(run / "config.yaml")
    assert cfg["preset"] == "pointgoal" and cfg["runner"]["actor"]["rnn_hidden_dim"] == 16
    ckpt = load_checkpoint(str(run / "model_1.pt"))  # weights_only=True
    assert ckpt["iter"] == 1 and "actor_state_dict" in ckpt and "optimizer_state_dict" in ckpt


def test_resume_continues_from_the_saved_iteration(run: Path) -> None:
    cfg = load_config(run / "config.yaml")
    saved = load_checkpoint(str(run / "model_1.pt"))
    env = make_env(cfg)
    try:
        runner = MjavRunner(env, train_cfg(cfg, list(env.get_observations().keys())), None, "cpu", cfg["optimizer"])
        runner.load(str(run / "model_1.pt"))
        assert runner.current_learning_iteration == saved["iter"] + 1
        for k, v in saved["actor_state_dict"].items():
            assert torch.equal(runner.alg.actor.state_dict()[k], v)
        assert runner.alg.optimizer.param_groups[0]["eps"] == cfg["optimizer"]["eps"]
    finally:
        env.close()
    before = (run / "model_1.pt").stat().st_mtime_ns
    assert train_main(["--resume", str(run), "--iterations", "3"]) == 0
    assert load_checkpoint(str(run / "model_2.pt"))["iter"] == 2
    assert (run / "model_1.pt").stat().st_mtime_ns == before, "resuming must not redo finished iterations"


def test_a_resumed_run_draws_new_training_episodes_and_a_repeat_draws_the_same(tmp_path, monkeypatch) -> None:
    """Each segment of a run (start, resume, resume from committed weights) starts its envs on their own
    episodes: a restart must not send the agent through the episodes it began with again."""
    import mjav.rl.training as training

    starts: list[tuple[int, torch.Tensor]] = []

    def recording_make_env(cfg, **kwargs):
        env = real_make_env(cfg, **kwargs)
        obs = env.get_observations()
        starts.append((kwargs["base_seed"], torch.cat([obs[k].flatten(1).float() for k in sorted(obs.keys())], 1)))
        return env

    real_make_env = training.make_env
    monkeypatch.setattr(training, "make_env", recording_make_env)
    for name in ("a", "b"):  # the same run twice: segment 0, then resumed after iteration 0
        assert train_main([*TINY_POINTGOAL, "--log-dir", str(tmp_path), "--run-name", name, "--iterations", "1"]) == 0
        assert train_main(["--resume", str(tmp_path / "pointgoal" / name), "--iterations", "2"]) == 0
    cfg = load_config(tmp_path / "pointgoal" / "a" / "config.yaml")
    weights = load_checkpoint(str(tmp_path / "pointgoal" / "a" / "model_0.pt"))
    training.train(cfg, tmp_path / "c", initial_weights=weights)  # a new machine, from the same weights
    (seed_a0, obs_a0), (seed_a1, obs_a1), (seed_b0, obs_b0), (seed_b1, obs_b1), (seed_c1, obs_c1) = starts
    assert (seed_a0, seed_a1) == (0, 2)  # never resumed: the streams it always had; resumed at 1: the next ones
    assert not torch.equal(obs_a0, obs_a1), "the resumed segment began on the episodes the run began with"
    assert (seed_b0, seed_b1, seed_c1) == (seed_a0, seed_a1, seed_a1)
    assert torch.equal(obs_b0, obs_a0) and torch.equal(obs_b1, obs_a1) and torch.equal(obs_c1, obs_a1)


def test_eval_writes_json_and_table(run: Path) -> None:
    out = run / "eval.json"
    assert eval_main([str(run / "model_1.pt"), "--episodes", "3", "--split", "val", "--out", str(out)]) == 0
    report = json.loads(out.read_text())
    assert report["num_episodes"] == 3 and [e["episode"] for e in report["episodes"]] == [0, 1, 2]
    assert {"success", "spl", "depth_on_rate", "energy_joules", "energy_depth"} <= set(report["mean"])
    eps = report["episodes"]
    assert report["pooled"]["depth_on_rate"] == pytest.approx(
        sum(e["depth_on_count"] for e in eps) / sum(e["num_observations"] for e in eps))
    table = out.with_suffix(".md").read_text()
    assert ("| Task | Agent | Sensor Modality | Success | SPL | depth on-rate | depth requests per action (paper's "
            "turn-on rate) | energy J |") in table
    assert "| pointgoal | pointgoal | Depth + GPS |" in table and "| 100.0% / 100.0% | n/a / n/a |" in table
    # the precision the encoders ran in is recorded, and --precision replaces the run's
    assert report["encoder_precision"] == "fp32"
    bf16 = run / "bf16.json"
    assert eval_main([str(run / "model_1.pt"), "--episodes", "1", "--split", "val", "--precision", "bf16",
                      "--out", str(bf16)]) == 0
    assert json.loads(bf16.read_text())["encoder_precision"] == "bf16"
    rand = run / "rand.json"
    assert eval_main([str(run), "--episodes", "3", "--split", "val", "--random", "--out", str(rand)]) == 0
    again = run / "rand2.json"
    assert eval_main([str(run), "--episodes", "3", "--split", "val", "--random", "--out", str(again)]) == 0
    assert json.loads(rand.read_text())["episodes"] == json.loads(again.read_text())["episodes"], "deterministic"


def test_a_bad_action_distribution_option_is_one_line_naming_the_key(tmp_path: Path) -> None:
    """A distribution option the class refuses (a prior of the wrong length) or does not take is a
    one-line error naming runner.actor.distribution_cfg, not a traceback from inside the model; an
    option it does not take is caught with the config, before a run folder or an env worker exists."""
    tiny = [*TINY_POINTGOAL, "--log-dir", str(tmp_path), "--iterations", "1"]
    for option, message in (("initial_probs=[1, 2]", "initial_probs must be 4 positive numbers, got \\[1, 2\\]"),
                            ("temperature=2", "unexpected keyword argument 'temperature'")):
        with pytest.raises(SystemExit, match=r"^mjav-train: runner.actor.distribution_cfg "
                                             r"\(mjav.rl.distributions:CategoricalDistribution\): .*" + message):
            train_main([*tiny, "--set", f"runner.actor.distribution_cfg.{option}", "--run-name", option[:4]])
    assert not (tmp_path / "pointgoal" / "temp").exists()
    for trusted in (False, True):  # --trust-config lifts the allow-list, not the check of mjav's own class
        with pytest.raises(ConfigError, match=r"^runner.actor.distribution_cfg .*unexpected keyword argument 'temp"):
            build_config("pointgoal", "test", ["runner.actor.distribution_cfg.temperature=2"], allow_any_class=trusted)


def test_bad_checkpoint_is_a_clear_error(run: Path, tmp_path: Path) -> None:
    bad = tmp_path / "model_0.pt"
    bad.write_bytes(b"not a checkpoint")
    (tmp_path / "config.yaml").write_text((run / "config.yaml").read_text())
    with pytest.raises(SystemExit, match="cannot read checkpoint"):
        eval_main([str(bad), "--episodes", "1"])


def test_lagrangian_raises_lambda_while_over_budget() -> None:
    cfg = build_config("pointgoal", "test", ["env.num_envs=2"])
    env = MjavVecEnv(env_factory(cfg), num_envs=2, num_workers=1, track_energy="energy_depth")
    wrapped = LagrangianEnergy(env, budget_joules=0.5, update_every=4, lambda_init=0.0, lambda_lr=1.0)
    try:
        forward = torch.ones(2, dtype=torch.long)
        lambdas = []
        for _ in range(8):
            obs, rewards, dones, extras = wrapped.step(torch.zeros(2, dtype=torch.long))  # stop: 1-step episodes
            lambdas.append(extras["log"]["Constraint/lambda"].item())
        assert lambdas[3] > 0 and lambdas[7] > lambdas[3], "episodes spend more than 0.5 J of depth: price rises"
        _, _, _, extras = wrapped.step(forward)
        assert (extras["step_energy"] > 0).all() and lambdas[-1] > 0
        assert wrapped.state_dict()["lambda"] == pytest.approx(lambdas[-1])
    finally:
        wrapped.close()
    with pytest.raises(ValueError, match="track_energy"):
        LagrangianEnergy(env, 1.0, 4, energy_metric="energy_joules")


def test_checkpoint_loader_rejects_missing_file(tmp_path: Path) -> None:
    with pytest.raises(CheckpointError, match="not found"):
        load_checkpoint(str(tmp_path / "none.pt"))


def test_lagrangian_reward_is_reward_minus_lambda_energy() -> None:
    cfg = build_config("pointgoal", "test", ["env.num_envs=1"])
    plain = MjavVecEnv(env_factory(cfg), num_envs=1, num_workers=1, base_seed=3, track_energy="energy_depth")
    priced = LagrangianEnergy(MjavVecEnv(env_factory(cfg), num_envs=1, num_workers=1, base_seed=3,
                                         track_energy="energy_depth"), 1.0, 100, lambda_init=2.0, lambda_lr=0.0)
    try:
        for action in (1, 2, 1):
            a = torch.tensor([action])
            _, r0, _, e0 = plain.step(a)
            _, r1, _, _ = priced.step(a)
            assert torch.allclose(r1, r0 - 2.0 * e0["step_energy"], atol=1e-5)
    finally:
        plain.close()
        priced.close()


def test_overrides_read_exponent_numbers_and_refuse_text_for_numbers() -> None:
    from mjav.rl.config import ConfigError

    cfg = build_config("pointgoal", "test", ["runner.algorithm.learning_rate=3e-4", "runner.algorithm.clip_param=0.2"])
    assert cfg["runner"]["algorithm"]["learning_rate"] == 3e-4  # YAML 1.1 alone would give the string '3e-4'
    assert cfg["runner"]["algorithm"]["clip_param"] == 0.2
    with pytest.raises(ConfigError, match="learning_rate takes a number, got 'fast'"):
        build_config("pointgoal", "test", ["runner.algorithm.learning_rate=fast"])
    # YAML 1.1 would read off/on/yes/no as booleans: an option word stays a word, true/false stay booleans
    cfg = build_config("audiopointgoal", "test", ["env.task_kwargs.spectrogram_table=off",
                                                  "runner.check_for_nan=false"])
    assert cfg["env"]["task_kwargs"]["spectrogram_table"] == "off"
    assert cfg["runner"]["check_for_nan"] is False
    assert build_config("pointgoal", "test", ["runner.check_for_nan=no"])["runner"]["check_for_nan"] is False


def test_env_is_charged_the_trained_models_own_flops(run: Path) -> None:
    from mjav.suite.energy_hook import reference_encoder_flops
    from mjav.rl.evaluation import build_policy

    cfg = load_config(run / "config.yaml")
    env = make_env(cfg, num_envs=1)
    try:
        policy = build_policy(cfg, env.get_observations(), env.num_actions, None, "cpu")
        charged = env.cfg["task_kwargs"]["encoder_flops"]
    finally:
        env.close()
    assert charged == policy.encoder_flops() and set(charged) == {"depth", "core"}
    assert charged["depth"] < reference_encoder_flops()["depth"]  # the test preset's tiny CNN, not the 512-unit one
    explicit = {"depth": 5, "core": 7}  # a config that sets the counts keeps them
    cfg["env"]["task_kwargs"] = {**(cfg["env"]["task_kwargs"] or {}), "encoder_flops": explicit}
    env = make_env(cfg, num_envs=1)
    try:
        assert env.cfg["task_kwargs"]["encoder_flops"] == explicit
    finally:
        env.close()


def test_resume_skips_a_cut_short_checkpoint_and_keeps_it(run: Path, tmp_path: Path, capsys) -> None:
    import shutil

    from mjav.rl.checkpoints import checkpoint_files

    copy = tmp_path / "run"
    shutil.copytree(run, copy)
    (copy / "model_best.pt").write_bytes(b"a user's file: not a checkpoint name")  # was an IndexError
    *older, newest = checkpoint_files(copy)
    data = newest.read_bytes()
    newest.write_bytes(data[: len(data) // 2])  # what a kill inside a pre-atomic save left
    (copy / f".{newest.name}.abc123.tmp").write_bytes(b"partial")  # and what a kill inside an atomic one leaves
    assert train_main(["--resume", str(copy), "--iterations", str(int(newest.stem.split("_")[1]) + 1)]) == 0
    err = capsys.readouterr().err
    skipped = [line for line in err.splitlines() if "skipped unreadable checkpoint" in line]
    assert len(skipped) == 1 and newest.name in skipped[0] and f"kept as {newest.name}.broken" in skipped[0]
    assert f"resuming {older[-1]}" in err and "removed 1 temporary file" in err
    assert (copy / f"{newest.name}.broken").read_bytes() == data[: len(data) // 2], "never deleted"
    assert load_checkpoint(str(newest))["iter"] == int(newest.stem.split("_")[1]), "redone from the older one"
    assert not list(copy.glob(".*.tmp")) and (copy / "model_best.pt").exists()


def test_a_run_folder_of_the_previous_layout_loads_resumes_and_evaluates(run: Path, tmp_path: Path, capsys) -> None:
    """A config.yaml written when the classes lived in train/ (train.models:..., train.storage:SegmentPPO,
    train.distributions:...) is read with the library's names and one notice line; its checkpoints load,
    resume and evaluate as before, and the config written back names the new classes."""
    import shutil

    from mjav.policies import CheckpointPolicy

    old = tmp_path / "old"
    shutil.copytree(run, old)
    text = (old / "config.yaml").read_text()
    for new, former in (("mjav.rl.ppo:SegmentPPO", "train.storage:SegmentPPO"), ("mjav.rl.models:", "train.models:"),
                        ("mjav.rl.distributions:", "train.distributions:")):
        assert new in text
        text = text.replace(new, former)
    (old / "config.yaml").write_text(text)
    capsys.readouterr()
    cfg = load_config(old / "config.yaml")
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "uses the old class path(s) train.storage:SegmentPPO" in err[0]
    assert "read as mjav.rl.ppo:SegmentPPO" in err[0] and "mjav.rl.models:MultimodalRecurrentPolicy" in err[0]
    assert cfg["runner"]["algorithm"]["class_name"] == "mjav.rl.ppo:SegmentPPO"
    assert cfg["runner"]["critic"]["class_name"] == "mjav.rl.models:SharedTrunkCritic"
    assert cfg["runner"]["actor"]["distribution_cfg"]["class_name"] == "mjav.rl.distributions:CategoricalDistribution"
    assert CheckpointPolicy(old).task == "pointgoal"  # mjav.policies loads it through the library
    out = old / "eval.json"
    assert eval_main([str(old / "model_1.pt"), "--episodes", "2", "--split", "val", "--out", str(out)]) == 0
    assert json.loads(out.read_text())["num_episodes"] == 2
    assert train_main(["--resume", str(old), "--iterations", "3"]) == 0
    assert load_checkpoint(str(old / "model_2.pt"))["iter"] == 2
    assert "train.models" not in (old / "config.yaml").read_text(), "the resumed run writes the new names"


def test_plain_rsl_rl_ppo_gets_the_configs_optimizer_and_threads() -> None:
    """runner.algorithm.class_name=PPO runs as mjav.rl.ppo:PaddedPPO: Adam's eps and the thread counts
    of the config apply (they used to be patched onto the runner's algorithm after construction)."""
    from mjav.rl.ppo import PaddedPPO, SegmentPPO
    from mjav.rl.storage import SegmentRolloutStorage

    before = torch.get_num_threads()
    for name, storage in (("PPO", "RolloutStorage"), ("mjav.rl.ppo:SegmentPPO", "SegmentRolloutStorage")):
        cfg = build_config("pointgoal", "test", [f"runner.algorithm.class_name={name}", "env.num_envs=2",
                                                 "optimizer.eps=1e-3", "threads.act=1", "threads.update=1"])
        env = make_env(cfg)
        try:
            runner = MjavRunner(env, train_cfg(cfg, list(env.get_observations().keys())), None, "cpu",
                                cfg["optimizer"], cfg["threads"])
            assert isinstance(runner.alg, PaddedPPO) and type(runner.alg.storage).__name__ == storage
            assert isinstance(runner.alg, SegmentPPO) == (storage == "SegmentRolloutStorage")
            assert isinstance(runner.alg.storage, SegmentRolloutStorage) == isinstance(runner.alg, SegmentPPO)
            assert all(g["eps"] == 1e-3 and g["betas"] == (0.9, 0.999) for g in runner.alg.optimizer.param_groups)
            assert (runner.alg.act_threads, runner.alg.update_threads) == (1, 1) and torch.get_num_threads() == 1
        finally:
            env.close()
            torch.set_num_threads(before)
