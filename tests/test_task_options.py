"""Task options are checked when the task is built, before any scene or bake, and a refusal names
the option, its value and what is allowed; the trainer checks them before it bakes anything."""
from __future__ import annotations

import math

import pytest

import mjav.suite.navigation_tasks as navigation_tasks
from mjav import suite
from mjav.envs.vec import MjavVecEnv, SuiteEnvFactory
from mjav.errors import TaskOptionError
from mjav.suite.navigation_tasks import COMMON_DEFAULTS, task_options

BAD = [
    ("success_distance", -1), ("success_distance", math.nan), ("reward_distance", 0), ("reward_distance", "2"),
    ("max_steps", 0), ("max_steps", -5),
    ("max_steps", 2.5), ("depth_size", 0), ("depth_size", "64"), ("num_goals", -1), ("num_goals", 0),
    ("slack_reward", math.nan), ("success_reward", math.inf), ("receiver_spacing", 0), ("scene", []),
    ("sound", "telefone"), ("head", "kemr"), ("heading_bin_deg", 0), ("heading_bin_deg", -10),
    ("split", "training"), ("seed", -1), ("seed", True), ("episode_stride", 0), ("num_episodes", 0),
    ("spectrogram_table", "yes"), ("audio_output", "wave"), ("energy_budget", -1.0), ("scale", 0),
    ("min_geodesic", -1), ("depth_noise", {"sigma_typo": 1}), ("audio_seed", 1.5),
]


@pytest.fixture()
def no_scene_work(monkeypatch):
    """Any scene loading, gridding or baking fails the test: options must be refused first."""
    def forbidden(*a, **k):
        raise AssertionError("scene work started before the options were checked")

    monkeypatch.setattr(navigation_tasks, "scene_bundle", forbidden)
    monkeypatch.setattr(navigation_tasks, "scene_refs", forbidden)


@pytest.mark.parametrize("option,value", BAD, ids=[f"{o}={v!r}" for o, v in BAD])
def test_bad_option_is_refused_before_any_scene_work_naming_itself(no_scene_work, option, value):
    with pytest.raises(TaskOptionError, match=rf"option {option}\b") as err:
        suite.load("apartment", "audiopointgoal", {option: value})
    assert "\n" not in str(err.value)
    assert repr(value) in str(err.value) or option == "depth_noise"


def test_gated_options_and_pairs(no_scene_work):
    with pytest.raises(TaskOptionError, match="option depth_period=0"):
        suite.load("apartment", "audiopointgoal_sparse", {"depth_period": 0})
    with pytest.raises(TaskOptionError, match="option first_depth_on='no'"):
        suite.load("apartment", "pointgoal_scheduled", {"first_depth_on": "no"})
    with pytest.raises(TaskOptionError, match="max_geodesic=2.0 must exceed min_geodesic=3.0"):
        suite.load("apartment", "pointgoal", {"min_geodesic": 3.0, "max_geodesic": 2.0})
    with pytest.raises(TypeError, match="unknown task_kwargs"):  # still a TypeError, as before
        suite.load("apartment", "pointgoal", {"colour": 1})


def test_refusal_says_what_is_allowed():
    with pytest.raises(TaskOptionError, match=r"sound='telefone' .* a shipped sound: .*telephone"):
        task_options("audiogoal", {"sound": "telefone"})
    with pytest.raises(TaskOptionError, match=r"max_steps=0 .* an integer >= 1"):
        task_options("pointgoal", {"max_steps": 0})


def test_defaults_and_good_values_pass():
    # pointgoal takes the shared defaults of its own groups: no audio options (they are audio tasks')
    audio = {"sound", "receiver_spacing", "heading_bin_deg", "head", "audio_output", "audio_seed", "spectrogram_table"}
    assert task_options("pointgoal", {}) == {k: v for k, v in COMMON_DEFAULTS.items() if k not in audio}
    assert task_options("audiopointgoal", {}) == COMMON_DEFAULTS
    kw = task_options("audiopointgoal_sparse", {"max_steps": 3, "success_distance": 0.5, "heading_bin_deg": 10,
                                                "scene": ["room_0", "room_1"], "depth_noise": {}})
    assert kw["depth_period"] == 5 and kw["max_steps"] == 3


def test_trainer_checks_options_before_baking(monkeypatch):
    import mjav.rl.training as ppo
    from mjav.rl.config import ConfigError, build_config

    with pytest.raises(ConfigError, match="env.task_kwargs: task 'audiopointgoal': option sound='telefone'"):
        build_config("audiopointgoal", "test", ["env.task_kwargs.sound=telefone"])
    cfg = build_config("audiopointgoal", "test")
    cfg["env"]["task_kwargs"] = {"heading_bin_deg": -2}  # edited after the config was checked
    monkeypatch.setattr(ppo, "prepare_scenes", lambda *a, **k: pytest.fail("baked before checking the options"))
    with pytest.raises(TaskOptionError, match="option heading_bin_deg=-2"):
        ppo.make_env(cfg)


@pytest.mark.parametrize("option,value", [("num_envs", 0), ("num_envs", -1), ("num_workers", 0), ("num_envs", 1.5)])
def test_vec_env_refuses_zero_envs(option, value):
    with pytest.raises(ValueError, match=rf"MjavVecEnv: {option}={value!r} is not allowed"):
        MjavVecEnv(SuiteEnvFactory(task="pointgoal", scenes=("room_0",), split="val"), **{option: value})


def test_metrics_before_reset_says_so(open_room):
    env = suite.load("apartment", "pointgoal", {"scene": open_room, "depth_size": 16})
    with pytest.raises(RuntimeError, match=r"metrics\(\) before the first reset\(\)"):
        env.metrics()
    env.reset()
    assert env.metrics()["num_steps"] == 0
