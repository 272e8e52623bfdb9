"""One shape for every extension: typed option groups per task, and sensors that describe themselves
(gating, energy and the policy's encoders of any registered sensor)."""
from __future__ import annotations


import dm_env
import numpy as np
import pytest
import torch
import yaml
from tensordict import TensorDict

from mjav import suite
from mjav.energy.profile import PROFILES_DIR
from mjav.errors import TaskOptionError
from mjav.sensors.depth import DepthOptions
from mjav.sensors.registry import EncoderDefaults, SensorEnergy, SensorInfo, register_sensor, sensor_info
from mjav.sensors.spectrogram import AudioOptions
from mjav.suite.navigation_tasks import TASKS, navigation_env, task_options
from mjav.suite.options import EnergyOptions, EpisodeOptions, GateOptions, RewardOptions, SceneOptions


# ---------------------------------------------------------------------- typed options
def test_pointgoal_given_sound_fails_with_pointgoals_own_options() -> None:
    with pytest.raises(TaskOptionError, match=r"task 'pointgoal': unknown task_kwargs \['sound'\]; it takes") as err:
        suite.load("apartment", "pointgoal", {"sound": "telephone"})
    takes = str(err.value).split("it takes ")[1]
    assert "'depth_size'" in takes and "'max_steps'" in takes
    assert "'receiver_spacing'" not in takes and "'depth_period'" not in takes  # not pointgoal's groups
    assert "\n" not in str(err.value)
    # the same key is an option of the audio tasks
    assert task_options("audiopointgoal", {"sound": "telephone"})["sound"] == "telephone"


def test_a_factorys_signature_is_its_option_list() -> None:
    groups = TASKS.groups("audiopointgoal_sparse")
    assert [type(g) for g in groups.values()] == [SceneOptions, EpisodeOptions, RewardOptions, EnergyOptions,
                                                  DepthOptions, AudioOptions, GateOptions]
    assert groups["gate"].depth_period == 5  # the sparse task's own default, from its signature
    assert AudioOptions not in [type(g) for g in TASKS.groups("pointgoal").values()]


def test_a_group_checks_itself_and_the_suite_names_the_task() -> None:
    with pytest.raises(TaskOptionError, match=r"^option depth_size=0 is not allowed; it must be an integer >= 1"):
        DepthOptions(depth_size=0)
    with pytest.raises(TaskOptionError, match=r"^task 'pointgoal': option depth_size=0 is not allowed"):
        task_options("pointgoal", {"depth_size": 0})
    with pytest.raises(TaskOptionError, match="energy_account=False cannot be given with energy_budget"):
        EnergyOptions(energy_account=False, energy_budget=3.0)


def test_an_old_flat_kwargs_config_still_loads(two_rooms, tmp_path, capsys) -> None:
    """A flat dict naming options of several groups loads; a run folder written when one table served
    every task (a blind agent's config carrying the test budget's depth_size) loads with one notice."""
    env = suite.load("apartment", "audiopointgoal_sparse", {
        "scene": two_rooms, "seed": 1, "max_steps": 4, "success_distance": 0.5, "depth_size": 16, "num_goals": 6,
        "receiver_spacing": 1.0, "depth_period": 2, "energy_reward_scale": 0.0})
    ts = env.reset()
    assert ts.observation["depth"].shape == (16, 16, 1) and env.task.gates["depth"].period == 2
    env.close()
    from mjav.rl.config import build_config, load_config, save_config

    cfg = build_config("audiopointgoal_blind", "test")  # the test budget's depth_size is dropped silently for the blind task
    assert "depth_size" not in cfg["env"]["task_kwargs"]
    cfg["env"]["task_kwargs"] = {"depth_size": 40, "max_steps": 7}  # as the previous layout wrote it
    save_config(cfg, tmp_path / "config.yaml")
    capsys.readouterr()
    loaded = load_config(tmp_path / "config.yaml")
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "['depth_size'] are not options of task 'audiopointgoal_blind'" in err[0]
    assert loaded["env"]["task_kwargs"] == {"max_steps": 7}


# ---------------------------------------------------------------------- any sensor can be gated
def _gated_audio_env(two_rooms, **energy):
    return navigation_env(
        "apartment", "audio_gated", SceneOptions(scene=two_rooms), EpisodeOptions(num_goals=6, max_steps=20),
        RewardOptions(), EnergyOptions(**energy), [DepthOptions(depth_size=16), AudioOptions(receiver_spacing=1.0)],
        None, gate=GateOptions(gated_sensor="spectrogram", depth_period=3), gate_mode="periodic")


def test_a_gated_audio_sensor_is_computed_only_on_its_steps(two_rooms) -> None:
    env = _gated_audio_env(two_rooms)
    ts = env.reset()
    assert set(env.observation_spec()) == {"depth", "spectrogram", "pointgoal", "spectrogram_on"}
    flags, heard = [], []
    for t in range(7):
        flags.append(float(ts.observation["spectrogram_on"][0]))
        heard.append(bool(ts.observation["spectrogram"].any()))
        assert ts.observation["depth"].any()  # depth is not gated here
        ts = env.step(2)
    assert flags == [1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0] and heard == [f == 1.0 for f in flags]
    m = env.metrics()
    assert m["spectrogram_on_rate"] == pytest.approx(3 / 8)  # 8 observations: 0 .. 7 and m["depth_on_rate"] == 1.0
    env.close()


def test_a_budget_on_the_gated_audio_keeps_it_off_once_spent(two_rooms) -> None:
    env = _gated_audio_env(two_rooms, energy_budget=0.001, energy_budget_scope="spectrogram")
    ts = env.reset()
    flags = [float(ts.observation["spectrogram_on"][0])]
    for _ in range(9):
        ts = env.step(2)
        flags.append(float(ts.observation["spectrogram_on"][0]))
    # the microphones cost ~3 mW: 1 mJ lasts a step or so, then the gate's on-steps are refused
    assert flags[0] == 1.0 and sum(flags) < 4 and ts.observation["energy_budget"][0] == 0.0
    assert env.metrics()["energy_budget_spent"] >= 0.001
    env.close()


def test_the_gate_must_name_one_of_the_tasks_sensors(two_rooms) -> None:
    with pytest.raises(TaskOptionError, match=r"option gated_sensor='rgb' is not allowed; it must be one of"):
        suite.load("apartment", "pointgoal_sparse", {"scene": two_rooms, "gated_sensor": "rgb"})


# ---------------------------------------------------------------------- energy from the registry
def test_a_profile_without_a_sensors_entry_charges_the_registrys_figures(two_rooms, tmp_path) -> None:
    data = yaml.safe_load((PROFILES_DIR / "jetson_orin_nano.yaml").read_text())
    del data["sensors"]["spectrogram"]
    (tmp_path / "no_mics.yaml").write_text(yaml.safe_dump(data))
    env = suite.load("apartment", "audiopointgoal_blind", {"scene": two_rooms, "num_goals": 6, "receiver_spacing": 1.0,
                                                           "energy_profile": str(tmp_path / "no_mics.yaml")})
    env.reset()
    env.step(1)
    spec = env.task._energy(env.physics).model.profile.sensors["spectrogram"]
    assert spec.power_w == sensor_info("spectrogram").energy.power_w and "registration" in spec.sources[0].figure
    assert env.metrics()["energy_spectrogram"] > 0
    del data["sensors"]["pointgoal"]  # nothing describes the GPS but the profile: still refused
    (tmp_path / "no_gps.yaml").write_text(yaml.safe_dump(data))
    with pytest.raises(ValueError, match=r"has no figures for sensors \['pointgoal'\]"):
        env = suite.load("apartment", "pointgoal", {"scene": two_rooms, "energy_profile": str(tmp_path / "no_gps.yaml")})
        env.reset()


# ---------------------------------------------------------------------- the policy's encoders
def _thermal() -> SensorInfo:
    """A made-up image sensor, registered the way a new sensor module does."""
    return register_sensor(SensorInfo(
        name="test_thermal", options=type("ThermalOptions", (), {}), make=_no_make, modality="image", label="Thermal",
        spec=lambda o: dm_env.specs.Array((24, 32, 1), np.float32, name="test_thermal"),
        energy=SensorEnergy("a thermal camera", 0.5), encoder=EncoderDefaults(((4, 3, 3), (2, 2, 1)), scale=0.01)))


def _no_make(options, physics):
    raise AssertionError("not built in this test")


def test_the_policy_encodes_any_registered_image_sensor_from_its_registration() -> None:
    from mjav.rl.encoders import MultimodalTrunk
    from mjav.rl.evaluation import sensor_modality

    _thermal()
    obs = TensorDict({"test_thermal": torch.rand(3, 1, 24, 32), "test_thermal_on": torch.tensor([[1.0], [0.0], [1.0]]),
                      "pointgoal": torch.zeros(3, 2)}, batch_size=[3])
    trunk = MultimodalTrunk(obs, ["test_thermal", "pointgoal", "test_thermal_on"], encoder_dim=8, rnn_hidden_dim=8)
    assert trunk.image_cfg["test_thermal"] == {"layout": ((4, 3, 3), (2, 2, 1)), "scale": 0.01, "gate": "test_thermal_on"}
    feats = trunk.encode(obs.to_dict())
    assert torch.equal(feats[1, :8], trunk.off_embedding["test_thermal"].detach())  # an off frame: not encoded
    assert sensor_modality(["test_thermal", "pointgoal", "test_thermal_on"]) == "Thermal (gated) + GPS"
    assert sensor_modality(["depth", "spectrogram", "pointgoal", "depth_on"]) == "Depth (gated) + Audio + GPS"


def test_a_checkpoint_of_the_depth_only_gate_still_loads() -> None:
    """Checkpoints written before the per-observation encoders call depth's off-embedding ``no_depth``."""
    from mjav.rl.encoders import MultimodalTrunk

    obs = TensorDict({"depth": torch.rand(2, 1, 40, 40), "depth_on": torch.ones(2, 1), "pointgoal": torch.zeros(2, 2)},
                     batch_size=[2])
    trunk = MultimodalTrunk(obs, ["depth", "pointgoal", "depth_on"], encoder_dim=8, rnn_hidden_dim=8)
    old = {("no_depth" if k == "off_embedding.depth" else k): v + 1.0 for k, v in trunk.state_dict().items()}
    fresh = MultimodalTrunk(obs, ["depth", "pointgoal", "depth_on"], encoder_dim=8, rnn_hidden_dim=8)
    fresh.load_state_dict(old)  # strict
    assert torch.equal(fresh.off_embedding["depth"], old["no_depth"])


def test_reference_flops_come_from_the_registrations() -> None:
    from mjav.suite.energy_hook import reference_encoder_flops

    flops = reference_encoder_flops()
    assert flops["depth"] == 21_794_816  # docs/energy.md's table: conv 32/64/64 + Linear(2304, 512) at 128^2
    assert flops["depth"] == sensor_info("depth").reference_flops(DepthOptions())
    assert flops["spectrogram"] == sensor_info("spectrogram").reference_flops(AudioOptions())
    assert reference_encoder_flops(64)["depth"] == sensor_info("depth").reference_flops(DepthOptions(depth_size=64))


def test_the_scripted_policy_table_is_the_make_policy_names() -> None:
    from mjav.policies import SCRIPTED, SCRIPTED_POLICIES, make_policy

    assert SCRIPTED == tuple(SCRIPTED_POLICIES) == ("random", "forward", "greedy", "gps_walker", "scheduler")
    assert [make_policy(name).name for name in SCRIPTED] == list(SCRIPTED)  # each factory builds its own policy


def test_the_trainers_pre_bake_runs_the_tasks_sensors_prepare_hooks(two_rooms, monkeypatch) -> None:
    from mjav.sensors import spectrogram
    from mjav.suite.navigation_tasks import prepare_task

    baked = []
    monkeypatch.setattr(spectrogram, "scene_acoustics",
                        lambda bundle, spacing, **kw: baked.append((bundle, spacing, kw["ahead"])))
    prepare_task("pointgoal", {"depth_size": 16}, [two_rooms])
    assert baked == []  # no sensor of pointgoal has a prepare hook
    prepare_task("audiopointgoal_blind", {"receiver_spacing": 1.0, "num_goals": 6}, [two_rooms])
    assert [(b.scene.name, s, len(b.goals), ahead) for b, s, ahead in baked] == [("two_rooms", 1.0, 6, None)]
    # a fixed episode set (an evaluation) bakes ahead the goals its episodes play, and only those
    from mjav.suite.navigation_tasks import episodes_for, load_scenes, task_groups

    kw = {"receiver_spacing": 1.0, "num_goals": 6, "episode_sampling": "fixed", "num_episodes": 2}
    groups = task_groups("audiopointgoal_blind", kw)
    played = episodes_for(load_scenes([two_rooms], groups["episodes"]), groups["scene"], groups["episodes"]).episodes
    prepare_task("audiopointgoal_blind", kw, [two_rooms], shared_episodes=True)
    assert len(played) == 2 and baked[-1][2] == sorted({e.goal_index for e in played})
    prepare_task("audiopointgoal_blind", kw, [two_rooms])  # a fixed set per env (no stride): any goal
    assert baked[-1][2] is None
