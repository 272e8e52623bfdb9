"""Scripted policies: the geodesic oracle reaches goals (through a doorway), the depth scheduler reacts to
stalls and collisions, random policies are seeded, checkpoints load through train/."""
import numpy as np
import pytest

from mjav import suite
from mjav.errors import MjavError
from mjav.policies import (CheckpointPolicy, GreedyGeodesic, PolicyError, RandomPolicy, StallDepthScheduler,
                           make_policy)
from mjav.scenes.episodes import Episode, save_episodes
from mjav.video import record_episode


def _env(scene, tmp_path, episode, task="pointgoal", **kw):
    path = tmp_path / "episodes.json"
    save_episodes(path, [episode])
    return suite.load("apartment", task, {"scene": scene, "split": "test", "episodes_path": str(path),
                                          "num_episodes": 1, "depth_size": 32, **kw})


def test_oracle_goes_through_the_doorway(two_rooms, tmp_path):
    # start in the left room facing away from the door, goal in the right room: the straight line is walled off
    episode = Episode("door", "two_rooms", (1.0, 1.0), -np.pi / 2, (5.0, 1.0), 0, 0.0, 4.0)
    env = _env(two_rooms, tmp_path, episode, max_steps=200)
    record = record_episode(env, GreedyGeodesic())
    m = record.metrics
    assert m["success"] == 1.0
    assert m["spl"] > 0.85
    assert record.poses[:, 1].max() > 3.0  # it went up to the opening at y in [3, 4]
    assert record.actions[-1] == 0 and (record.actions[:-1] != 0).all()  # stops once, at the end


def test_oracle_success_on_a_catalog_scene():
    env = suite.load("apartment", "pointgoal", {"scene": "room_0", "split": "test", "episode_sampling": "fixed",
                                                "num_episodes": 5, "depth_size": 16})
    results = [record_episode(env, GreedyGeodesic(), keep_frames=False).metrics for _ in range(5)]
    assert all(r["success"] == 1.0 for r in results)
    assert np.mean([r["spl"] for r in results]) > 0.85


def test_scheduler_asks_for_depth_after_a_collision_or_a_stall(open_room, tmp_path):
    # facing the wall 0.4 m away: the first forward step collides
    episode = Episode("wall", "open_room", (5.6, 2.0), 0.0, (1.0, 2.0), 0, 4.6, 4.6)
    env = _env(open_room, tmp_path, episode, max_steps=20)
    env.reset()
    scheduler = StallDepthScheduler(window=3, min_progress=0.2)
    scheduler.reset(env)
    assert not scheduler.wants_depth(env)  # nothing happened yet
    env.step(1)
    assert env.metrics()["collisions"] == 1
    assert scheduler.wants_depth(env)  # collided
    env.step(2)
    assert not scheduler.wants_depth(env)  # a turn, no collision, history too short to call it a stall
    env.step(2)
    assert scheduler.wants_depth(env)  # three steps (collision, turn, turn) without 0.2 m of progress
    for _ in range(3):
        env.step(1)  # not scheduled: act() never asks for depth in a 4-action task
    scheduler.reset(env)
    assert all(scheduler.act(None, env) < 4 for _ in range(3))


def test_random_policies_are_seeded(open_room, tmp_path):
    episode = Episode("r", "open_room", (2.0, 2.0), 0.0, (4.0, 2.0), 0, 2.0, 2.0)
    env = _env(open_room, tmp_path, episode, max_steps=30)
    runs = [record_episode(env, RandomPolicy(seed=s), keep_frames=False).actions for s in (3, 3, 4)]
    assert np.array_equal(runs[0], runs[1]) and not np.array_equal(runs[0], runs[2])
    assert len(runs[0]) == 30 and (runs[0] != 0).all()  # never stops by default
    env.reset()
    uniform = RandomPolicy(seed=0, include_stop=True)
    uniform.reset(env)
    draws = [uniform.act(None, env) for _ in range(400)]
    assert set(draws) == {0, 1, 2, 3}


def test_make_policy_names_and_errors(tmp_path):
    assert isinstance(make_policy("greedy"), GreedyGeodesic)
    assert isinstance(make_policy("scheduler"), StallDepthScheduler)
    with pytest.raises(PolicyError, match="teleport"):
        make_policy("teleport")


def test_checkpoint_policy_drives_its_own_task(open_room, tmp_path):
    torch = pytest.importorskip("torch")
    from mjav.rl.config import build_config, save_config
    from mjav.rl.evaluation import build_policy

    cfg = build_config("pointgoal", "test")
    save_config(cfg, tmp_path / "config.yaml")
    env = suite.load("apartment", cfg["env"]["task"], {**cfg["env"]["task_kwargs"], "scene": open_room, "max_steps": 5})
    ts = env.reset()
    policy = CheckpointPolicy.__new__(CheckpointPolicy)  # only to format an observation like the trainer does
    policy.device = "cpu"
    actor = build_policy(cfg, policy._obs(ts.observation), 4, None, "cpu")
    torch.save({"actor_state_dict": actor.state_dict(), "iter": 0}, tmp_path / "model_0.pt")
    loaded = make_policy(str(tmp_path))  # a run folder: its latest checkpoint
    assert isinstance(loaded, CheckpointPolicy) and loaded.task == "pointgoal"
    record = record_episode(env, loaded, keep_frames=False)
    assert 1 <= record.num_steps <= 5 and set(record.actions.tolist()) <= {0, 1, 2, 3}
    (tmp_path / "model_1.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(MjavError, match="model_1.pt"):
        make_policy(str(tmp_path))
