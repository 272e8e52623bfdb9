import numpy as np
import pytest

from mjav import suite
from mjav.errors import InvalidActionError
from mjav.scenes.episodes import Episode, save_episodes
from mjav.suite.metrics import spl


def _env(scene, tmp_path, episodes, **kw):
    path = tmp_path / "episodes.json"
    save_episodes(path, episodes)
    return suite.load("apartment", "pointgoal", {"scene": scene, "split": "test", "episodes_path": str(path),
                                                 "num_episodes": len(episodes), **kw})


def _straight_episode(scene_name="open_room"):
    return Episode("e0", scene_name, (1.0, 2.0), 0.0, (3.0, 2.0), 0, 2.0, 2.0)


def test_spl_definition():
    assert spl(True, 2.0, 2.0) == 1.0
    assert spl(True, 2.0, 4.0) == 0.5
    assert spl(True, 2.0, 1.5) == 1.0  # a path shorter than the estimate never exceeds 1
    assert spl(False, 2.0, 2.0) == 0.0


def test_shortest_path_scores_spl_one(open_room, tmp_path):
    env = _env(open_room, tmp_path, [_straight_episode()])
    ts = env.reset()
    assert ts.observation["pointgoal"] == pytest.approx([2.0, 0.0], abs=0.02)
    total = 0.0
    for _ in range(4):
        ts = env.step(1)
        total += ts.reward
    ts = env.step(0)
    total += ts.reward
    m = env.metrics()
    assert ts.last() and ts.discount == 0.0
    assert m["success"] == 1.0 and m["spl"] > 0.98
    assert m["path_length"] == pytest.approx(2.0, abs=0.04)
    # progress 2 m, five slack penalties, success bonus
    assert total == pytest.approx(2.0 - 5 * 0.01 + 10.0, abs=0.05)


def test_detour_scores_lower_spl(open_room, tmp_path):
    env = _env(open_room, tmp_path, [_straight_episode()])
    env.reset()
    plan = [1] * 4 + [2] * 18 + [1] * 1 + [2] * 18 + [1] * 1 + [0]
    for a in plan:
        ts = env.step(a)
    m = env.metrics()
    assert ts.last()
    assert m["success"] == 1.0
    assert m["spl"] == pytest.approx(2.0 / 3.0, abs=0.05)


def test_stop_far_from_goal_fails(open_room, tmp_path):
    env = _env(open_room, tmp_path, [_straight_episode()])
    env.reset()
    ts = env.step(0)
    assert ts.last() and env.metrics()["success"] == 0.0 and env.metrics()["spl"] == 0.0
    assert ts.reward == pytest.approx(-0.01, abs=1e-6)


@pytest.mark.parametrize("reward_distance, bonus", [(None, 0.0), (2.0, 10.0), (0.5, 0.0)])
def test_reward_distance_pays_the_bonus_apart_from_the_metric(open_room, tmp_path, reward_distance, bonus):
    """Stopped 1 m short of the goal: a failure for the metric (0.2 m) either way; the +10 only when the
    reward's own distance (the reference paper's reward text: 2 m) covers 1 m."""
    env = _env(open_room, tmp_path, [_straight_episode()], reward_distance=reward_distance)
    env.reset()
    env.step(1)
    env.step(1)  # 1 m driven, 1 m left
    ts = env.step(0)
    assert ts.last() and env.metrics()["success"] == 0.0 and env.metrics()["spl"] == 0.0
    assert env.metrics()["distance_to_goal"] == pytest.approx(1.0, abs=0.05)
    assert ts.reward == pytest.approx(bonus - 0.01, abs=1e-3)


def test_time_limit_truncates(open_room, tmp_path):
    env = _env(open_room, tmp_path, [_straight_episode()], max_steps=3)
    env.reset()
    for _ in range(3):
        ts = env.step(2)
    assert ts.last() and ts.discount == 1.0  # truncation, not termination


def test_same_seed_same_observations(open_room):
    def run(seed):
        env = suite.load("apartment", "pointgoal", {"scene": open_room, "seed": seed})
        rng = np.random.default_rng(123)
        obs = [env.reset().observation]
        for _ in range(25):
            ts = env.step(int(rng.integers(4)))
            obs.append(ts.observation)
            if ts.last():
                obs.append(env.reset().observation)
        return obs

    a, b, c = run(7), run(7), run(8)
    for oa, ob in zip(a, b):
        for k in oa:
            assert np.array_equal(oa[k], ob[k]), k
    assert not np.array_equal(a[0]["pointgoal"], c[0]["pointgoal"])


@pytest.mark.parametrize("bad", [7, -1, 1.5, float("nan"), "forward", [1, 2], None])
def test_bad_action_gives_clear_error(open_room, bad):
    env = suite.load("apartment", "pointgoal", {"scene": open_room})
    env.reset()
    with pytest.raises(InvalidActionError, match="pointgoal"):
        env.step(bad)
    env.step(np.int64(2))  # the environment is still usable
    env.step(np.array([1]))


def test_unknown_task_and_kwargs(open_room):
    with pytest.raises(ValueError, match="unknown task"):
        suite.load("apartment", "fly")
    with pytest.raises(ValueError, match="unknown domain"):
        suite.load("mars", "pointgoal")
    with pytest.raises(TypeError, match="colour"):
        suite.load("apartment", "pointgoal", {"scene": open_room, "colour": 1})


def test_specs_and_registry(open_room):
    assert ("apartment", "pointgoal") in suite.ALL_TASKS
    env = suite.load("apartment", "pointgoal", {"scene": open_room})
    spec = env.observation_spec()
    assert spec["depth"].shape == (128, 128, 1) and spec["pointgoal"].shape == (2,)
    assert env.action_spec().num_values == 4
    ts = env.reset()
    for k, s in spec.items():
        s.validate(ts.observation[k])
