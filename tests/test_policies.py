"""Scripted policies: the geodesic oracle reaches goals (through a doorway), the GPS walker steers by its GPS
reading alone and escapes walls, the depth scheduler reacts to stalls and collisions, random policies are
seeded, checkpoints load through train/."""
from types import SimpleNamespace

import numpy as np
import pytest

from mjav import suite
from mjav.errors import MjavError
from mjav.policies import (CheckpointPolicy, GpsWalker, GreedyGeodesic, PolicyError, RandomPolicy, StallDepthScheduler,
                           make_policy)
from mjav.suite.navigation import FORWARD, STOP, TURN_LEFT, TURN_RIGHT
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


def test_gps_walker_steers_by_its_gps_reading_alone(open_room, tmp_path):
    # facing away from a goal 4 m off in an empty room: it turns round, walks and lands inside 0.2 m
    episode = Episode("open", "open_room", (1.0, 2.0), np.pi, (5.0, 2.0), 0, 4.0, 4.0)
    env = _env(open_room, tmp_path, episode, max_steps=60)
    record = record_episode(env, GpsWalker(), keep_frames=False)
    assert record.metrics["success"] == 1.0 and record.metrics["spl"] > 0.8
    assert record.actions[-1] == STOP and record.metrics["collisions"] == 0
    # the action follows the reading alone (act gets no env: no pose, no map): left, right, ahead, there
    walker = GpsWalker()
    walker.reset(env)
    readings = ((0.0, 3.0), (0.0, -3.0), (3.0, 0.05), (0.1, 0.05))
    actions = [walker.act(SimpleNamespace(observation={"pointgoal": np.array(g, np.float32)}), None) for g in readings]
    assert actions == [TURN_LEFT, TURN_RIGHT, FORWARD, STOP]


def test_gps_walker_escapes_a_wall_it_walks_into(two_rooms, tmp_path):
    # the goal straight ahead behind the wall at x = 3: forward steps end on the wall, then a seeded escape
    # (3 to 9 turns of 10 degrees one way, then two steps) before it heads for the bearing again
    episode = Episode("wall", "two_rooms", (2.0, 1.0), 0.0, (5.0, 1.0), 0, 6.5, 3.0)
    env = _env(two_rooms, tmp_path, episode, max_steps=60)
    turn_deg = env.physics.controller.cfg.turn_angle
    records = [record_episode(env, GpsWalker(seed=seed), keep_frames=False) for seed in range(4)]
    for record in records:
        moved = np.linalg.norm(np.diff(record.poses[:, :2], axis=0), axis=1)
        blocked = next(i for i, (a, m) in enumerate(zip(record.actions, moved)) if a == FORWARD and m < 0.125)
        assert record.poses[: blocked + 2, 0].max() < 2.95 - 0.18 + 0.02  # it stopped at the wall, not through it
        after = record.actions[blocked + 1:].tolist()
        turns = next(i for i, a in enumerate(after) if a not in (TURN_LEFT, TURN_RIGHT))
        assert 30 <= turns * turn_deg <= 90 and len(set(after[:turns])) == 1, after
        assert after[turns:turns + 2] == [FORWARD, FORWARD] and record.metrics["collisions"] >= 1
    again = record_episode(env, GpsWalker(seed=0), keep_frames=False)
    assert np.array_equal(again.actions, records[0].actions)  # seeded
    assert len({tuple(r.actions) for r in records}) > 1  # and the seed draws the escapes


def test_gps_walker_needs_a_task_with_gps():
    audiogoal = SimpleNamespace(observation_spec=lambda: {"depth": None, "spectrogram": None},  # its observations
                                task=SimpleNamespace(name="audiogoal"))
    with pytest.raises(PolicyError, match="'pointgoal' observation.*task 'audiogoal' observes depth, spectrogram: "
                                          "use a task with GPS"):
        GpsWalker().reset(audiogoal)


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
