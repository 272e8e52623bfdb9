"""The depth sensor's private merged scene: the same frames as the model's own geoms, fewer draw calls."""
import gc
from types import SimpleNamespace

import mujoco
import numpy as np
import pytest
from scipy.spatial import cKDTree

from mjav.robot.base import GROUP_SCENE_VISUAL
from mjav.sensors.depth import DepthSensor
from mjav.sensors.depth_scene import static_visual_geoms, world_triangles
from mjav.sensors.frustum import boxes_outside_frustum
from mjav.suite.physics import NavPhysics, scene_bundle

# the copy's meshes are re-centred by MuJoCo's compiler, so vertices differ in the last float bits;
# frames then differ by the depth buffer's quantum (~1e-4 m at 10 m), never by a whole surface
TOL = 1e-3


@pytest.fixture(scope="module", params=["room_0", "apartment_0"])
def catalog_physics(request):
    return NavPhysics(scene_bundle(request.param))


def _poses(physics, n=12):
    """Episode starts in 8 headings each: the pose nearest a wall (centre pixel) and the most open one."""
    rng = np.random.default_rng(0)
    ref = DepthSensor(physics.model, 64, 64, merged=False)
    poses = []
    for _ in range(n):
        ep = physics.bundle.sampler.sample(rng)
        for yaw in np.linspace(0, 2 * np.pi, 8, endpoint=False):
            physics.set_robot_pose(*ep.start_position, yaw)
            depth = ref.observe(physics)
            poses.append((float(depth[32, 32, 0]), float(np.median(depth)), (*ep.start_position, yaw)))
    ref.close()
    wall = min(poses)[2]
    open_ = max(poses, key=lambda p: p[1])[2]
    return wall, open_, [p[2] for p in poses[::13]]


def test_merged_and_tiled_frames_equal_the_reference(catalog_physics):
    wall, open_, others = _poses(catalog_physics)
    ref = DepthSensor(catalog_physics.model, 128, 128, merged=False)
    merged = DepthSensor(catalog_physics.model, 128, 128)
    tiled = DepthSensor(catalog_physics.model, 128, 128, tile_size=2.0)
    for pose in [wall, open_, *others]:
        catalog_physics.set_robot_pose(*pose)
        expect = ref.observe(catalog_physics)
        assert ref.drawn_geoms > 50  # the per-colour geoms
        got = merged.observe(catalog_physics)
        assert merged.drawn_geoms == 1
        assert np.abs(got - expect).max() < TOL, pose
        assert np.abs(tiled.observe(catalog_physics) - expect).max() < TOL, pose
    catalog_physics.set_robot_pose(*wall)
    ref.observe(catalog_physics)
    tiled.observe(catalog_physics)
    total = tiled._scene.model.ngeom
    assert total > 4 and tiled.drawn_geoms < total  # facing a wall, the tiles behind are culled
    for sensor in (ref, merged, tiled):
        sensor.close()


def test_merged_copy_holds_every_visual_triangle_once(catalog_physics):
    model = catalog_physics.model
    geoms = static_visual_geoms(model, GROUP_SCENE_VISUAL)
    assert len(geoms) > 50
    expect = world_triangles(model, geoms)
    assert len(expect) == model.mesh_facenum[model.geom_dataid[geoms]].sum()
    for tile_size in (0.0, 2.0):
        copy = DepthSensor(model, 32, 32, tile_size=tile_size)._scene
        got = world_triangles(copy.model, np.arange(copy.model.ngeom))
        assert len(got) == len(expect)

        # each triangle as its coordinates sorted per axis (free of vertex order): every triangle of
        # one set has a twin within float error in the other, and the counts are equal
        a, b = (np.sort(t, axis=1).reshape(-1, 9) for t in (got, expect))
        assert cKDTree(b).query(a)[0].max() < 1e-4 and cKDTree(a).query(b)[0].max() < 1e-4


def test_frustum_keeps_what_it_touches_and_culls_what_is_behind():
    # camera at the origin looking along +x (MuJoCo camera frame: x right = -y, y up = +z, z back = -x)
    mat = np.array([[0, 0, -1], [-1, 0, 0], [0, 1, 0]], float)
    centres = np.array([[3, 0, 0],      # ahead
                        [-3, 0, 0],     # behind
                        [0, 0, 0],      # holds the camera
                        [1, 1.5, 0],    # beside (45 degree half angle: y = 1.5 > x = 1)
                        [1, 1.4, 0],    # beside, but its corner reaches into the view
                        [30, 0, 0]])    # beyond the far plane
    halves = np.array([[0.1] * 3, [1.0] * 3, [0.5] * 3, [0.2] * 3, [0.5] * 3, [1.0] * 3])
    out = boxes_outside_frustum(centres, halves, np.zeros(3), mat, 90.0, zfar=20.0)
    assert out.tolist() == [False, True, False, True, False, True]


def test_moving_visual_geoms_fall_back_to_the_model():
    model = mujoco.MjModel.from_xml_string(
        "<mujoco><worldbody><body><freejoint/><geom type='box' size='1 1 1' group='1'/></body>"
        "<camera name='depth_camera' pos='-5 0 0' xyaxes='0 -1 0 0 0 1'/></worldbody></mujoco>")
    assert static_visual_geoms(model, GROUP_SCENE_VISUAL) is None
    sensor = DepthSensor(model, 16, 16)
    assert sensor._scene is None
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    assert sensor.observe(SimpleNamespace(data=data))[8, 8, 0] == pytest.approx(4.0, abs=0.01)  # the box's face
    sensor.close()


def test_a_model_without_visual_geoms_renders_nothing_within_range():
    model = mujoco.MjModel.from_xml_string(
        "<mujoco><worldbody><geom type='plane' size='1 1 1' group='3'/>"
        "<camera name='depth_camera' pos='0 0 1'/></worldbody></mujoco>")
    sensor = DepthSensor(model, 16, 16)  # the merged copy has no geom (a mesh of no triangles fails to compile)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    assert sensor._scene.model.ngeom == 0 and (sensor.observe(SimpleNamespace(data=data)) == 10.0).all()
    sensor.close()


def test_envs_of_one_scene_share_one_renderer_and_see_their_own_poses():
    from mjav.sensors.depth_scene import SharedDepthView

    bundle = scene_bundle("room_0")
    first, second = NavPhysics(bundle), NavPhysics(bundle)  # two envs' physics of one scene: two models
    rng = np.random.default_rng(3)
    poses = [(*bundle.sampler.sample(rng).start_position, yaw) for yaw in (0.3, 2.0, 4.1)]
    before = set(SharedDepthView._views)  # other tests' sensors, still open
    alone = DepthSensor(first.model, 32, 32)
    expect = []
    for pose in poses:
        first.set_robot_pose(*pose)
        expect.append(alone.observe(first))
    alone.close()
    assert set(SharedDepthView._views) == before, "the last user's close closed the renderer"

    a, b = DepthSensor(first.model, 32, 32), DepthSensor(second.model, 32, 32)
    other_size = DepthSensor(second.model, 16, 16)
    assert a._renderer is b._renderer and other_size._renderer is not a._renderer
    assert len(set(SharedDepthView._views) - before) == 2
    for i, pose in enumerate(poses):  # interleaved: each env at its own pose, rendered by the shared view
        first.set_robot_pose(*pose)
        second.set_robot_pose(*poses[-1 - i])
        assert np.array_equal(a.observe(first), expect[i])
        assert np.array_equal(b.observe(second), expect[-1 - i])
    a.close()
    assert np.array_equal(b.observe(second), expect[0]), "the other env's sensor still renders"
    b.close()
    del other_size  # dropped without close(): released when collected
    gc.collect()
    assert set(SharedDepthView._views) == before
