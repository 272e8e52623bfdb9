"""Gymnasium wrapper and registered ids over the real suite (pointgoal in a small scene)."""
from __future__ import annotations

import gymnasium
import numpy as np
import pytest

import mjav.envs  # noqa: F401  (registers the ids)
from mjav.envs.gym import TASK_IDS
from mjav.errors import InvalidActionError


@pytest.fixture(scope="module")
def env():
    e = gymnasium.make("mjav/PointGoal-v0", scene="room_0", split="val", seed=0, task_kwargs={"depth_size": 40})
    yield e
    e.close()


def test_every_suite_task_has_an_id() -> None:
    from mjav.suite import ALL_TASKS

    assert set(TASK_IDS) == {t for _, t in ALL_TASKS}
    assert all(env_id in gymnasium.registry for env_id in TASK_IDS.values())
    # the ids published before the registry was the source stay as they were
    assert TASK_IDS["audiopointgoal_blind"] == "mjav/AudioPointGoalBlind-v0"
    assert TASK_IDS["pointgoal_scheduled"] == "mjav/PointGoalScheduled-v0"
    assert len(set(TASK_IDS.values())) == len(TASK_IDS)


#: cheap options for every task: tiny depth, few goals (= sound sources) and a coarse receiver
#: lattice, so the two-room scene's acoustic bake takes seconds and is shared with test_audio_tasks
CHEAP = {"depth_size": 16, "num_goals": 6, "receiver_spacing": 1.0}


def cheap(task: str) -> dict:
    """CHEAP's options that ``task`` takes (each task takes only its own groups': no sound= for pointgoal)."""
    from mjav.suite.navigation_tasks import task_options

    return {k: v for k, v in CHEAP.items() if k in task_options(task, {})}


@pytest.mark.parametrize("task", sorted(TASK_IDS))
def test_gymnasium_check_env_passes(task, two_rooms) -> None:
    from gymnasium.utils.env_checker import check_env

    env = gymnasium.make(TASK_IDS[task], scene=two_rooms, split="train", task_kwargs=cheap(task),
                         disable_env_checker=True)
    check_env(env.unwrapped, skip_render_check=True)  # raises AssertionError on any breach
    env.close()


@pytest.mark.parametrize("split", ["train", "val"])
def test_seeded_reset_restarts_the_stream(split, two_rooms) -> None:
    env = gymnasium.make("mjav/PointGoal-v0", scene=two_rooms, split=split,
                         task_kwargs={"depth_size": 16, "num_goals": 6, "num_episodes": 4}).unwrapped
    first = [env.reset(seed=7)[0]["pointgoal"]] + [env.reset()[0]["pointgoal"] for _ in range(2)]
    again = [env.reset(seed=7)[0]["pointgoal"]] + [env.reset()[0]["pointgoal"] for _ in range(2)]
    env.close()
    assert all(np.array_equal(a, b) for a, b in zip(first, again))
    assert not np.array_equal(first[0], first[1])  # reset() moves on to the next episode


def test_spaces_reset_and_info(env) -> None:
    space = env.observation_space
    assert isinstance(space, gymnasium.spaces.Dict) and set(space) == {"depth", "pointgoal"}
    assert space["depth"].shape == (40, 40, 1) and space["depth"].high.max() == 10.0
    assert env.action_space == gymnasium.spaces.Discrete(4)
    obs, info = env.reset()
    assert space.contains(obs) and "success" in info


def test_episode_ends_terminated_on_stop_with_metrics(env) -> None:
    env.reset()
    obs, reward, terminated, truncated, info = env.step(1)
    assert not terminated and not truncated and isinstance(reward, float)
    obs, reward, terminated, truncated, info = env.step(0)
    assert terminated and not truncated
    assert {"success", "spl", "num_steps", "energy_joules"} <= set(info) and info["num_steps"] == 2


def test_time_limit_is_truncation() -> None:
    e = gymnasium.make("mjav/PointGoal-v0", scene="room_0", split="val", task_kwargs={"depth_size": 40, "max_steps": 3})
    e.reset()
    flags = [e.step(2)[2:4] for _ in range(3)]
    assert flags == [(False, False), (False, False), (False, True)]
    e.close()


def test_reset_seed_is_deterministic() -> None:
    # train episodes are sampled from the seed (val/test use the split's fixed set whatever the seed)
    env = gymnasium.make("mjav/PointGoal-v0", scene="room_0", split="train", task_kwargs={"depth_size": 40})
    a, _ = env.reset(seed=5)
    b, _ = env.reset(seed=6)
    c, _ = env.reset(seed=5)
    env.close()
    assert np.array_equal(a["pointgoal"], c["pointgoal"]) and not np.array_equal(a["pointgoal"], b["pointgoal"])


def test_invalid_action_is_a_clear_error(env) -> None:
    env.reset()
    for bad in (4, -1, 1.5, "1"):
        with pytest.raises(InvalidActionError, match="outside"):
            env.step(bad)


def _dm_env_contract_classes():
    """One dm_env ``EnvironmentTestMixin`` case per suite task (apartment domain, the two-room scene)."""
    import unittest

    from dm_env import test_utils

    from mjav import suite

    classes = {}
    for domain, task in suite.ALL_TASKS:
        if domain != "apartment":
            continue  # the scan domain needs a mesh file; its tasks are the same factories

        def make(self, task=task):
            return suite.load("apartment", task, {**cheap(task), "scene": self.scene, "max_steps": 8})

        name = f"TestDmEnvContract_{task}"
        classes[name] = pytest.mark.usefixtures("_two_rooms_on_class")(
            type(name, (test_utils.EnvironmentTestMixin, unittest.TestCase), {"make_object_under_test": make}))
    return classes


@pytest.fixture(scope="class")
def _two_rooms_on_class(request, two_rooms):
    request.cls.scene = two_rooms


globals().update(_dm_env_contract_classes())
