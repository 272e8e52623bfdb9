"""The RGB camera and the rgb_pointgoal task, end to end: suite, Gymnasium, gating, energy, training, evaluation."""
from __future__ import annotations

import json
from pathlib import Path

import gymnasium
import numpy as np
import pytest

import mjav.envs  # noqa: F401  (registers the Gymnasium ids)
from mjav import suite
from mjav.envs.gym import TASK_IDS
from mjav.sensors.registry import sensor_info
from mjav.sensors.rgb import RGBOptions
from mjav.suite.navigation_tasks import navigation_env
from mjav.suite.options import EnergyOptions, EpisodeOptions, GateOptions, RewardOptions, SceneOptions


def test_rgb_pointgoal_steps_in_the_apartment_and_sees_the_scene() -> None:
    env = suite.load("apartment", "rgb_pointgoal", {"scene": "room_0", "seed": 0, "max_steps": 5})
    assert set(env.observation_spec()) == {"rgb", "pointgoal"}
    ts = env.reset()
    frames = [ts.observation["rgb"]]
    for a in (2, 2, 1):
        ts = env.step(a)
        frames.append(ts.observation["rgb"])
    assert all(f.shape == (64, 64, 3) and f.dtype == np.uint8 for f in frames)
    assert frames[0].std() > 5  # a drawn scene, not a blank frame
    assert not np.array_equal(frames[0], frames[1])  # turning changes the view
    m = env.metrics()
    # no shipped profile lists an RGB camera: it is charged the registration's figures
    assert m["energy_rgb"] > sensor_info("rgb").energy.power_w * 4 * 0.1 * 0.99
    env.close()


def test_the_gymnasium_id_exists_and_checks(open_room) -> None:
    from gymnasium.utils.env_checker import check_env

    assert TASK_IDS["rgb_pointgoal"] == "mjav/RgbPointGoal-v0" and "mjav/RgbPointGoal-v0" in gymnasium.registry
    env = gymnasium.make("mjav/RgbPointGoal-v0", scene=open_room, task_kwargs={"rgb_size": 16}, disable_env_checker=True)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


def test_a_gated_rgb_camera_renders_only_on_its_steps_and_charges_them(open_room) -> None:
    def run(gate):
        env = navigation_env("apartment", "rgb_gated", SceneOptions(scene=open_room), EpisodeOptions(max_steps=20),
                             RewardOptions(), EnergyOptions(), [RGBOptions(rgb_size=16)], None, gate=gate,
                             gate_mode="periodic" if gate else None)
        ts = env.reset()
        sensor = env.task.sensors(env.physics)["rgb"]
        flags = [ts.observation.get("rgb_on", [1.0])[0]]
        for _ in range(6):
            ts = env.step(2)
            flags.append(ts.observation.get("rgb_on", [1.0])[0])
        return env.metrics(), sensor.render_calls, flags

    gated, calls, flags = run(GateOptions(gated_sensor="rgb", depth_period=3))
    always, always_calls, _ = run(None)
    assert flags == [1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0] and calls == 3 and always_calls == 7
    assert gated["rgb_on_rate"] == pytest.approx(3 / 7)
    assert gated["energy_rgb"] < always["energy_rgb"]  # off steps are charged the camera's off power


def test_mjav_train_trains_it_and_mjav_eval_evaluates_it(tmp_path: Path) -> None:
    from mjav.rl.checkpoints import load_checkpoint
    from mjav.rl.cli import eval_main, train_main

    assert train_main(["--preset", "pointgoal", "--budget", "test", "--set", "env.task=rgb_pointgoal",
                       "--set", "env.task_kwargs.rgb_size=40", "--log-dir", str(tmp_path), "--run-name", "r"]) == 0
    run = tmp_path / "pointgoal" / "r"
    state = load_checkpoint(str(run / "model_1.pt"))["actor_state_dict"]
    assert tuple(state["trunk.encoders.rgb.0.weight"].shape) == (32, 3, 8, 8)  # the registration's layout
    out = tmp_path / "eval.json"
    assert eval_main([str(run / "model_1.pt"), "--episodes", "2", "--split", "val", "--out", str(out)]) == 0
    report = json.loads(out.read_text())
    assert report["num_episodes"] == 2 and report["sensor_modality"] == "RGB + GPS"
    assert report["mean"]["energy_rgb"] > 0 and report["mean"]["energy_joules"] > report["mean"]["energy_rgb"]
