"""mjav-eval runs each fixed episode exactly once, balanced over scenes, whatever the number of envs."""
from __future__ import annotations

from collections import Counter

import pytest
import torch

from mjav.scenes.episode_sets import read_episode_set, shipped_set_path
from mjav.suite.episode_source import fixed_episode_set
from mjav.suite.physics import scene_bundle
from mjav.rl.config import build_config
from mjav.rl.evaluation import evaluate


def _cfg(*overrides: str) -> dict:
    # a random policy walks for at most 3 steps: the test is about which episodes run, not how well
    return build_config("pointgoal", "test", ["env.task_kwargs.max_steps=3", *overrides])


@pytest.mark.parametrize("num_envs", [3, 4])
def test_every_shipped_episode_runs_once_when_num_envs_does_not_divide_the_count(num_envs: int) -> None:
    report = evaluate(_cfg("env.scenes=null"), None, 7, "val", num_envs)
    _, shipped = read_episode_set(shipped_set_path("val"))
    assert [r["episode_id"] for r in report["episodes"]] == [e.episode_id for e in shipped[:7]]
    assert sorted(report["scenes"].values()) == [2, 2, 3]  # 7 over 3 scenes, balanced
    assert report["num_episodes"] == 7


def test_envs_share_one_set_over_several_configured_scenes() -> None:
    # Before the fix each env got one scene, hence its own one-scene set: with 2 envs over 2 scenes
    # episodes 0, 2, 4 came from room_0's set and 1, 3 from room_1's, so room_0's second episode ran
    # in place of the set's episode 2 (and the set's own episodes 2-4 never ran).
    scenes = ["room_0", "room_1"]
    report = evaluate(_cfg(f"env.scenes={scenes}"), None, 5, "val", 2)
    expected = fixed_episode_set(scenes, scene_bundle, 5, seed=2, split="val")
    assert [r["episode_id"] for r in report["episodes"]] == [e.episode_id for e in expected]
    assert Counter(r["scene"] for r in report["episodes"]) == {"room_0": 3, "room_1": 2}


def test_envs_that_played_their_share_wait_and_the_results_do_not_change(monkeypatch) -> None:
    """7 val episodes on 3 envs: the env with 2 episodes waits for the others (held, not stepped), and every
    episode's result is what it was when the envs played on uncounted episodes."""
    from mjav.envs.vec import MjavVecEnv

    cfg = _cfg("env.scenes=null", "env.task_kwargs.max_steps=12")
    real_step, active_steps = MjavVecEnv.step, []

    def counting(self, actions, active=None):
        active_steps.append(self.num_envs if active is None else int(torch.as_tensor(active).sum()))
        return real_step(self, actions, active)

    monkeypatch.setattr(MjavVecEnv, "step", counting)
    held = evaluate(cfg, None, 7, "val", 3)
    held_steps, active_steps[:] = sum(active_steps), []
    monkeypatch.setattr(MjavVecEnv, "step", lambda self, actions, active=None: counting(self, actions))
    played_on = evaluate(cfg, None, 7, "val", 3)
    assert held["episodes"] == played_on["episodes"]
    assert held_steps < sum(active_steps), (held_steps, sum(active_steps))

