import numpy as np
import pytest

from mjav.sensors.depth import DepthNoise, DepthSensor
from mjav.suite.physics import NavPhysics, scene_bundle


@pytest.fixture(scope="module")
def physics(open_room):
    return NavPhysics(scene_bundle(open_room))


def test_depth_pixel_matches_distance_to_wall(physics):
    physics.set_robot_pose(1.0, 2.0, 0.0)  # facing the wall at x = 6
    sensor = DepthSensor(physics.model, 128, 128)
    depth = sensor.observe(physics)
    assert depth.shape == (128, 128, 1) and depth.dtype == np.float32
    x = physics.robot_pose()[0]
    # z-depth: every pixel that sees the far wall reads its distance along the optical axis
    assert depth[64, 64, 0] == pytest.approx(6.0 - x, abs=0.02)
    assert depth[70, 40, 0] == pytest.approx(6.0 - x, abs=0.02)
    assert depth[20, 64, 0] == pytest.approx(10.0)  # above the 2.5 m walls: nothing within range
    # the bottom row looks 45 degrees down and sees the floor 1.5 m ahead (camera at 1.5 m)
    assert depth[127, 64, 0] == pytest.approx(1.5, abs=0.05)
    sensor.close()


def test_depth_turns_with_robot_and_clips(physics):
    sensor = DepthSensor(physics.model, 64, 64, max_depth=3.0)
    physics.set_robot_pose(1.0, 2.0, np.pi)  # facing the wall at x = 0
    near = sensor.observe(physics)
    assert near[32, 32, 0] == pytest.approx(physics.robot_pose()[0], abs=0.03)
    physics.set_robot_pose(1.0, 2.0, 0.0)
    far = sensor.observe(physics)
    assert far.max() <= 3.0 and far[32, 32, 0] == pytest.approx(3.0)
    sensor.close()


def test_depth_noise_is_seeded_and_grows_with_depth(physics):
    physics.set_robot_pose(1.0, 2.0, 0.0)
    a = DepthSensor(physics.model, 64, 64, noise=DepthNoise(), seed=3).observe(physics)
    b = DepthSensor(physics.model, 64, 64, noise=DepthNoise(), seed=3).observe(physics)
    clean = DepthSensor(physics.model, 64, 64).observe(physics)
    assert np.array_equal(a, b)
    err = np.abs(a - clean)[..., 0]
    assert err[32:40, 24:40].mean() > 2 * err[-3:].mean()  # the wall 5 m away is noisier than the floor 1.5 m away


def _noisy_env(scene, path, seed, offset):
    from mjav import suite

    return suite.load("apartment", "pointgoal", {
        "scene": scene, "split": "test", "episodes_path": str(path), "num_episodes": 2, "seed": seed,
        "episode_offset": offset, "depth_size": 32, "depth_noise": {"sigma_base": 0.05}})


def test_depth_noise_is_per_episode_whatever_env_or_order_runs_it(open_room, tmp_path):
    from mjav.scenes.episodes import Episode, save_episodes

    path = tmp_path / "episodes.json"
    save_episodes(path, [Episode("e0", "open_room", (1.0, 2.0), 0.0, (4.0, 2.0), 0, 3.0, 3.0),
                         Episode("e1", "open_room", (1.5, 1.5), 0.5, (4.0, 2.0), 0, 2.5, 2.5)])
    a = _noisy_env(open_room, path, seed=0, offset=0)  # runs e0, then e1
    b = _noisy_env(open_room, path, seed=7, offset=1)  # another env seed, runs e1, then e0
    try:
        a0 = [a.reset().observation["depth"], a.step(2).observation["depth"]]
        a1 = a.reset().observation["depth"]
        b1 = b.reset().observation["depth"]
        b0 = [b.reset().observation["depth"], b.step(2).observation["depth"]]
        assert a.episode.episode_id == "e1" and b.episode.episode_id == "e0"
        assert np.array_equal(a1, b1)
        assert np.array_equal(a0[0], b0[0]) and np.array_equal(a0[1], b0[1]), "the stream continues identically"
        again = a.reset().observation["depth"]  # e0 again in env a (the set wraps): the same noise again
        assert np.array_equal(again, a0[0])
        assert not np.array_equal(a0[0], a0[1]), "each frame draws new noise"
    finally:
        a.close()
        b.close()
