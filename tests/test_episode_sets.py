"""The shipped val/test episode sets: contents, the loader's checks against the scenes, the script."""
from __future__ import annotations

import gzip
import json
import re
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from mjav import suite
from mjav.errors import EpisodeError
from mjav.scenes import episode_sets
from mjav.scenes.catalog import scene_names
from mjav.scenes.episode_sets import read_episode_set, shipped_set_path
from mjav.scenes.generator import GENERATOR_VERSION
from mjav.suite import episode_source
from mjav.suite.physics import scene_bundle

from conftest import load_script


def _script():
    return load_script("make_episode_sets")


@pytest.mark.parametrize("split", ["val", "test"])
def test_shipped_sets_hold_1000_balanced_episodes_of_the_split(split: str) -> None:
    header, episodes = read_episode_set(shipped_set_path(split))
    names = scene_names(split)
    assert header["split"] == split and header["generator_version"] == GENERATOR_VERSION
    assert sorted(header["scenes"]) == sorted(names) and len(episodes) == header["num_episodes"] == 1000
    assert sorted(Counter(e.scene for e in episodes).values()) == [333, 333, 334]
    assert sorted(Counter(e.scene for e in episodes[:100]).values()) == [33, 33, 34]  # any prefix is balanced
    assert len({e.episode_id for e in episodes}) == 1000


def _val_env(**kw):
    """A val-split pointgoal env with fixed episodes, and the shipped val set."""
    env = suite.load("apartment", "pointgoal", {"split": "val", "depth_size": 16, **kw})
    return env, read_episode_set(shipped_set_path("val"))[1]


def test_fixed_sampling_of_val_uses_the_shipped_file() -> None:
    env, shipped = _val_env(num_episodes=4, episode_offset=2)
    try:
        env.reset()
        assert env.episode == shipped[2]
        env.reset()
        assert env.episode == shipped[3]
        env.reset()
        assert env.episode == shipped[0], "the set holds num_episodes=4 episodes and wraps around"
    finally:
        env.close()


def _damaged_copy(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, edit) -> Path:
    """A copy of the shipped test set with ``edit(data)`` applied, read in place of the real one."""
    data = json.loads(gzip.decompress(shipped_set_path("test").read_bytes()))
    edit(data)
    path = tmp_path / "episodes" / "test.json.gz"
    path.parent.mkdir()
    path.write_bytes(gzip.compress(json.dumps(data).encode()))
    monkeypatch.setattr(episode_source, "shipped_set_path", lambda split: tmp_path / "episodes" / f"{split}.json.gz")
    episode_source._CHECKED.clear()
    return path


def _load_test_set(n: int = 1000):
    return episode_source.fixed_episode_set(scene_names("test"), scene_bundle, n, seed=3, split="test")


def _goal_in_wall(ep: dict) -> None:
    grid = scene_bundle(ep["scene"]).navgrid
    ep["goal_position"] = grid.to_world(np.argwhere(~grid.free)[0]).tolist()  # a cell the robot cannot touch


def _longer(ep: dict) -> None:
    ep["geodesic_distance"] += 0.05  # 5 cm: beyond the 1 cm tolerance


@pytest.mark.parametrize("index, damage, message", [(7, _goal_in_wall, r"goal .* is not on a navigable cell"),
                                                     (11, _longer, r"stored geodesic distance")])
def test_a_damaged_episode_names_the_file_and_the_episode(tmp_path, monkeypatch, index, damage, message) -> None:
    path = _damaged_copy(tmp_path, monkeypatch, lambda data: damage(data["episodes"][index]))
    episode_id = read_episode_set(path)[1][index].episode_id
    with pytest.raises(EpisodeError, match=rf"{re.escape(str(path))}: episode '{re.escape(episode_id)}'.*{message}"):
        _load_test_set()


def test_a_file_of_another_generator_version_is_stale_with_the_command_to_fix_it(tmp_path, monkeypatch) -> None:
    def older(data):
        data["generator_version"] = "0"

    path = _damaged_copy(tmp_path, monkeypatch, older)
    with pytest.raises(EpisodeError, match=rf"{re.escape(str(path))} is stale.*version 0.*python scripts/make_episode_sets.py"):
        _load_test_set()


def test_a_corrupt_file_is_a_clear_error(tmp_path, monkeypatch) -> None:
    path = _damaged_copy(tmp_path, monkeypatch, lambda data: None)
    path.write_bytes(b"not gzip")
    with pytest.raises(EpisodeError, match=rf"{re.escape(str(path))}: not a valid episode-set file.*make_episode_sets"):
        _load_test_set()


def test_more_episodes_than_shipped_is_a_clear_error() -> None:
    with pytest.raises(EpisodeError, match="num_episodes=1001 but the shipped test set .* holds 1000"):
        _load_test_set(1001)


def test_other_scenes_or_parameters_sample_their_own_set() -> None:
    env, shipped = _val_env(num_episodes=2, max_geodesic=4.0)
    try:
        env.reset()
        assert env.episode.geodesic_distance <= 4.0 and env.episode != shipped[0]
    finally:
        env.close()


def test_the_script_is_deterministic_and_writes_what_the_loader_accepts(tmp_path) -> None:
    make = _script().make_split
    a = make("val", 30, tmp_path / "a.json.gz")
    b = make("val", 30, tmp_path / "b.json.gz")
    assert a.read_bytes() == b.read_bytes()
    header, episodes = read_episode_set(a)
    _, shipped = read_episode_set(shipped_set_path("val"))
    assert header["generator_version"] == GENERATOR_VERSION and len(episodes) == 30
    # the same sampling as the shipped file: its first 30 (balanced) episodes
    assert [e.episode_id for e in episodes] == [e.episode_id for e in shipped[:30]]
    assert episode_sets.SHIPPED_SPLITS == ("val", "test")
