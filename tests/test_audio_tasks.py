"""The audio tasks end to end on a small two-room scene (its acoustic bake is cached per test run)."""
import numpy as np
import pytest

from mjav import suite


@pytest.fixture(scope="module")
def small_goals_kwargs(two_rooms):
    # few goals (= sound sources) and a coarse receiver lattice keep the bake to a few seconds
    return {"scene": two_rooms, "seed": 0, "receiver_spacing": 1.0, "num_goals": 6}


@pytest.mark.parametrize("task, keys", [
    ("audiopointgoal_blind", {"spectrogram", "pointgoal"}),
    ("audiopointgoal", {"depth", "spectrogram", "pointgoal"}),
    ("audiogoal", {"depth", "spectrogram"}),
    ("audiopointgoal_sparse", {"depth", "spectrogram", "pointgoal", "depth_on"}),
    ("audiopointgoal_scheduled", {"depth", "spectrogram", "pointgoal", "depth_on"}),
])
def test_audio_task_observations(task, keys, small_goals_kwargs):
    env = suite.load("apartment", task, small_goals_kwargs)
    spec = env.observation_spec()
    assert set(spec) == keys
    ts = env.reset()
    for k in keys:
        spec[k].validate(ts.observation[k])
    assert ts.observation["spectrogram"].shape == (65, 26, 2)
    assert ts.observation["spectrogram"].max() > 0  # the source is audible
    ts = env.step(2)
    assert not ts.first()
    if task == "audiopointgoal_blind":
        assert env.metrics().get("depth_on_rate") is None  # no camera at all
        assert "energy_depth" not in env.metrics()


def test_turning_changes_what_the_robot_hears(small_goals_kwargs):
    env = suite.load("apartment", "audiopointgoal_blind", small_goals_kwargs)
    specs = [env.reset().observation["spectrogram"]]
    for _ in range(9):
        specs.append(env.step(2).observation["spectrogram"])
    diffs = [np.abs(a - b).mean() for a, b in zip(specs, specs[1:])]
    assert all(d > 0 for d in diffs)  # every 10 degree turn changes the binaural cues


def test_audio_is_deterministic(small_goals_kwargs):
    def run():
        env = suite.load("apartment", "audiopointgoal", small_goals_kwargs)
        out = [env.reset().observation["spectrogram"]]
        for a in (1, 2, 1, 3):
            out.append(env.step(a).observation["spectrogram"])
        return out

    for a, b in zip(run(), run()):
        assert np.array_equal(a, b)



def test_envs_of_one_scene_share_one_audio_engine_and_each_hears_its_own_sound(small_goals_kwargs):
    from mjav.sensors.audio import BinauralAudio

    envs = [suite.load("apartment", "audiopointgoal_blind", {**small_goals_kwargs, "seed": k, "sound": sound})
            for k, sound in ((0, "telephone"), (1, "alarm"))]
    for env in envs:
        env.reset()
    phone, alarm = (env.task.sensors(env.physics)["spectrogram"] for env in envs)
    assert phone._shared is alarm._shared, "one engine (bake, renderer, caches) for the scene's two envs"
    bake = phone.audio.bake

    def heard_alone(sensor, env, sound):  # a private engine of the same bake, options and sound
        x, y, yaw = env.physics.robot_pose()
        return BinauralAudio(bake, sound, head="spherical", heading_bin_deg=2.0, seed=0).spectrogram(sensor.source,
                                                                                                     (x, y), yaw)

    expect = [heard_alone(phone, envs[0], "telephone"), heard_alone(alarm, envs[1], "alarm")]
    for _ in range(2):  # interleaved, as a worker steps its envs: each switches the engine to its own sound
        assert np.array_equal(phone.observe(envs[0].physics), expect[0])
        assert np.array_equal(alarm.observe(envs[1].physics), expect[1])
    assert phone.audio.sound_key == "telephone" and alarm.audio.sound_key == "alarm"
    assert not np.allclose(heard_alone(phone, envs[0], "alarm"), expect[0]), "the two sounds differ there"


def test_the_sound_option_is_what_every_episode_plays(small_goals_kwargs):
    from mjav.sensors.audio import BinauralAudio

    def first_two(sound):
        env = suite.load("apartment", "audiopointgoal_blind", {**small_goals_kwargs, "sound": sound})
        sensor = env.task.sensors(env.physics)["spectrogram"]
        heard = []
        for _ in range(2):  # two episodes: the option holds after every reset
            obs = env.reset().observation["spectrogram"]
            x, y, yaw = env.physics.robot_pose()
            alone = BinauralAudio(sensor.audio.bake, sound, seed=0).spectrogram(env.episode.goal_index, (x, y), yaw)
            assert np.array_equal(obs, alone), (sound, env.episode.episode_id)
            heard.append(obs)
        return heard

    assert not np.allclose(first_two("alarm")[1], first_two("telephone")[1])
