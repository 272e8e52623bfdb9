"""Scene sources: one registry names every domain; a new source is one call and loads a task at once."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mjav import suite
from mjav.scenes import sources
from mjav.scenes.sources import SceneSourceError, folder_source, register_source, scene_refs

CHEAP = {"depth_size": 16, "max_steps": 6, "seed": 3}


@pytest.fixture
def registered():
    """Register sources for one test and remove them after it."""
    names = []

    def add(name, fn, **kw):
        names.append(name)
        return register_source(name, fn, **kw)

    yield add
    for name in names:
        sources.unregister_source(name)


def _rollout(env, actions=(1, 2, 1, 3)):
    ts = env.reset()
    out = [ts.observation["depth"].copy()]
    for a in actions:
        ts = env.step(a)
        out.append(ts.observation["depth"].copy())
    return env.episode, env.physics.robot_pose(), out


def test_a_registered_source_loads_a_task_with_the_catalogs_episodes(registered):
    """A source returning a catalog scene under another domain name: the same episodes and observations."""
    registered("mirror", lambda options: ["room_0"])
    assert "mirror" in suite.navigation_tasks.DOMAINS and ("mirror", "pointgoal") in suite.tasks_tagged("depth")
    ours = _rollout(suite.load("mirror", "pointgoal", dict(CHEAP)))
    theirs = _rollout(suite.load("apartment", "pointgoal", {**CHEAP, "scene": "room_0"}))
    assert ours[0] == theirs[0] and ours[0].scene == "room_0"
    assert np.allclose(ours[1], theirs[1])
    assert all(np.array_equal(a, b) for a, b in zip(ours[2], theirs[2]))


def test_a_source_of_scenes_built_in_the_test(open_room):
    """A user function building its Scene: the task runs in it, and the robot stops at its wall."""
    @register_source("boxes")
    def boxes(options):
        """An open 6 x 4 m room, renamed after the split."""
        return [dataclasses.replace(open_room, name=f"boxes_{options['split']}")]

    try:
        assert sources.describe()["boxes"] == "An open 6 x 4 m room, renamed after the split."
        env = suite.load("boxes", "pointgoal", {**CHEAP, "split": "val"})
        env.reset()
        assert env.episode.scene == "boxes_val" and env.physics.scene.name == "boxes_val"
        env.physics.set_robot_pose(5.0, 2.0, 0.0)  # facing the wall at x = 6, 1 m away
        for _ in range(6):
            env.physics.move(0.5, 0.0)
        x, _, _ = env.physics.robot_pose()
        assert 5.5 < x < 6.0 - 0.18 + 0.01, x  # moved, then stopped at the wall (a 0.18 m-radius base)
    finally:
        sources.unregister_source("boxes")
    with pytest.raises(ValueError, match="unknown domain 'boxes'; known: apartment, scan"):
        suite.load("boxes", "pointgoal", dict(CHEAP))


def test_clear_errors():
    with pytest.raises(SceneSourceError, match=r"^unknown domain 'mars'; known: apartment, scan \(add one with"):
        suite.load("mars", "pointgoal")
    with pytest.raises(SceneSourceError, match=r"^the 'scan' domain needs task_kwargs\['path'\] \(a mesh file"):
        suite.load("scan", "pointgoal", dict(CHEAP))
    with pytest.raises(SceneSourceError, match="'apartment' is already registered; pass replace=True"):
        register_source("apartment", lambda options: [])
    with pytest.raises(SceneSourceError, match="expected a function of the task options"):
        register_source("nothing", "room_0")
    assert "nothing" not in sources.SOURCES


def test_a_source_listing_nothing_says_so(registered):
    registered("empty", lambda options: [])
    with pytest.raises(SceneSourceError, match=r"the 'empty' domain lists no scene for scene=None, split='test'"):
        suite.load("empty", "pointgoal", {**CHEAP, "split": "test"})


def test_the_catalog_source_lists_what_the_task_did():
    from mjav.scenes.catalog import scene_names

    assert scene_refs("apartment", {"split": "val"}) == scene_names("val") and len(scene_names("val")) == 3
    assert scene_refs("apartment", {"scene": None, "split": "test"}) == scene_names("test")
    assert scene_refs("apartment", {"scene": "room_0", "split": "test"}) == ["room_0"]
    assert scene_refs("apartment", {"scene": ("room_0", "room_1")}) == ["room_0", "room_1"]


def test_a_folder_of_exported_scenes_is_one_call(registered, open_room, two_rooms, tmp_path):
    dataclasses.replace(open_room, split="train").save(tmp_path / "flat_a")
    dataclasses.replace(two_rooms, split="test").save(tmp_path / "flat_b")
    (tmp_path / "notes").mkdir()  # no scene.json: not a scene
    registered("exported", folder_source(tmp_path))
    assert scene_refs("exported", {"split": "train"}) == [tmp_path / "flat_a"]
    assert scene_refs("exported", {"scene": ["flat_b", "flat_a"]}) == [tmp_path / "flat_b", tmp_path / "flat_a"]
    env = suite.load("exported", "pointgoal", {**CHEAP, "scene": "flat_b"})
    env.reset()
    assert env.physics.scene.digest == dataclasses.replace(two_rooms, split="test").digest
    with pytest.raises(SceneSourceError, match=r"no scene 'flat_c' under .* \(there: flat_a, flat_b\)"):
        suite.load("exported", "pointgoal", {**CHEAP, "scene": "flat_c"})
    with pytest.raises(SceneSourceError, match=r"no scene of split 'val' under .* \(splits there: test, train\)"):
        suite.load("exported", "pointgoal", {**CHEAP, "split": "val"})


# ---------------------------------------------------------------------- the pre-bakes ask the registry
class _Baked(Exception):
    """Raised by the recording bake so that nothing is traced."""


def _recording_bake(monkeypatch, seen: list):
    from mjav.acoustics import points

    def record(scene, src, rec, params, **kw):
        seen.append((scene, src, rec, params))
        raise _Baked

    monkeypatch.setattr(points, "bake", record)


def test_bake_cli_and_sensor_bake_the_same_points_under_the_same_key(monkeypatch):
    """mjav-bake computed its points from a scene of its own (NavGrid.build + goal_candidates), the
    sensor from its task's bundle; both now bake through acoustics.points.scene_acoustics: same key."""
    from mjav.acoustics.bake import bake_key
    from mjav.acoustics.materials import DEFAULT_TABLE
    from mjav.cli import bake_main

    seen: list = []
    _recording_bake(monkeypatch, seen)
    with pytest.raises(_Baked):
        bake_main(["--scene", "room_0"])
    with pytest.raises(_Baked):
        suite.load("apartment", "audiopointgoal_blind", {"scene": "room_0", "seed": 0}).reset()
    (cli_scene, cli_src, cli_rec, cli_p), (env_scene, env_src, env_rec, env_p) = seen
    assert np.array_equal(cli_src, env_src) and np.array_equal(cli_rec, env_rec) and cli_p == env_p
    assert cli_src.shape == (48, 3) and len(cli_rec) > 10
    assert bake_key(cli_scene, cli_src, cli_rec, cli_p, DEFAULT_TABLE) == \
        bake_key(env_scene, env_src, env_rec, env_p, DEFAULT_TABLE)


def test_bake_cli_lists_a_split_and_any_domain_through_the_registry(monkeypatch, registered, open_room, capsys):
    from mjav.cli import bake_main

    seen: list = []
    _recording_bake(monkeypatch, seen)
    registered("boxes", lambda options: [open_room])
    with pytest.raises(_Baked):
        bake_main(["--domain", "boxes", "--split", "val"])
    assert seen[-1][0].name == "open_room"
    with pytest.raises(SystemExit):
        bake_main(["--domain", "scan", "--split", "train"])
    assert "error: the 'scan' domain needs task_kwargs['path']" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        bake_main(["--domain", "mars", "--scene", "room_0"])
    assert "error: unknown domain 'mars'; known: apartment, scan, boxes" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        bake_main([])  # nothing named
    assert "error: name the scenes: --scene NAME" in capsys.readouterr().err


def test_trainer_prebakes_the_scenes_its_domain_lists(monkeypatch, registered, open_room):
    """The trainer pre-baked only the "apartment" domain; now what the registry lists for any domain."""
    import mjav.suite.navigation_tasks
    from mjav.rl.training import prepare_scenes

    calls = []
    monkeypatch.setattr(mjav.suite.navigation_tasks, "prepare_task",
                        lambda task, kw, scenes, **options: calls.append((scenes, kw)))
    registered("boxes", lambda options: [dataclasses.replace(open_room, name=f"boxes_{options['split']}")])
    env = {"domain": "boxes", "task": "audiopointgoal", "scenes": None, "task_kwargs": {"num_goals": 8}}
    prepare_scenes({"env": env}, "val")
    assert [s.name for s in calls[-1][0]] == ["boxes_val"] and calls[-1][1] == {"num_goals": 8, "split": "val"}
    prepare_scenes({"env": {**env, "domain": "apartment", "scenes": ["room_0", "room_1"]}}, "train")
    assert calls[-1][0] == ["room_0", "room_1"]
    prepare_scenes({"env": {**env, "domain": "apartment", "task_kwargs": {}}}, "test")
    from mjav.scenes.catalog import scene_names

    assert calls[-1][0] == scene_names("test")
    # which sensors' prepare hooks run (none for pointgoal): test_train's prepare-hook test


def _fake_entry_points(monkeypatch, tmp_path, body: str, value: str = "mjav_test_plugin:flats"):
    """Publish ``value`` as the entry point 'flats' of a fake installed package whose module is ``body``."""
    import importlib.metadata
    import sys

    (tmp_path / "mjav_test_plugin.py").write_text(body)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "mjav_test_plugin", raising=False)
    ep = importlib.metadata.EntryPoint("flats", value, sources.ENTRY_POINT_GROUP)
    real = importlib.metadata.entry_points
    monkeypatch.setattr(importlib.metadata, "entry_points",
                        lambda group=None, **kw: [ep] if group == sources.ENTRY_POINT_GROUP else real(group=group, **kw))
    monkeypatch.setattr(sources, "_SOURCES", dict(sources._SOURCES))  # the loaded plugin leaves with the test


def test_an_installed_package_publishes_a_source_by_entry_point(monkeypatch, tmp_path):
    # what mjav-train's worker processes see: no register_source call in any script
    _fake_entry_points(monkeypatch, tmp_path, "def flats(options):\n    return ['room_0']\n")
    assert "flats" not in sources.SOURCES and "flats" in sources.installed_domains()
    assert scene_refs("flats", {}) == ["room_0"]
    env = suite.load("flats", "pointgoal", {"num_episodes": 2})
    assert env.reset().observation["depth"].shape == (128, 128, 1)
    with pytest.raises(SceneSourceError, match=r"unknown domain 'nowhere'; known: apartment, .*flats"):
        scene_refs("nowhere", {})


def test_a_broken_plugin_is_named_in_one_line(monkeypatch, tmp_path):
    _fake_entry_points(monkeypatch, tmp_path, "raise ImportError('no module named shapely')\n")
    with pytest.raises(SceneSourceError, match=r"scene source 'flats' from entry point 'mjav_test_plugin:flats' "
                                               r"failed to load: ImportError: no module named shapely"):
        scene_refs("flats", {})
