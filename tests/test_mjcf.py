import mujoco
import numpy as np
import pytest
import trimesh

from mjav.mjcf.build import BuildConfig, build_model, decimate
from mjav.robot.base import GROUP_SCENE_COLLISION, GROUP_SCENE_VISUAL
from mjav.scenes.navgrid import NavGrid
from mjav.scenes.scene import Scene
from tests.conftest import boxes_scene, room_boxes


def test_model_layers(two_rooms):
    grid = NavGrid.build(two_rooms, use_cache=False)
    model = build_model(two_rooms, grid)
    groups = model.geom_group
    visual = groups == GROUP_SCENE_VISUAL
    collision = groups == GROUP_SCENE_COLLISION
    # the visual mesh never collides; collision boxes never render in the depth camera's groups
    assert visual.any() and (model.geom_contype[visual] == 0).all() and (model.geom_conaffinity[visual] == 0).all()
    assert (model.geom_type[collision] == mujoco.mjtGeom.mjGEOM_BOX).sum() >= 5  # walls as boxes
    # explicit clip planes in metres: 5 cm near plane, 20 m far plane
    assert abs(model.vis.map.znear * model.stat.extent - 0.05) < 1e-6
    assert abs(model.vis.map.zfar * model.stat.extent - 20.0) < 1e-4


def test_collision_boxes_span_the_robot_slab(two_rooms):
    grid = NavGrid.build(two_rooms, use_cache=False)
    model = build_model(two_rooms, grid)
    boxes = [i for i in range(model.ngeom) if model.geom(i).name.startswith("obstacle_")]
    z_lo = model.geom_pos[boxes, 2] - model.geom_size[boxes, 2]
    z_hi = model.geom_pos[boxes, 2] + model.geom_size[boxes, 2]
    assert np.allclose(z_lo, 0.05) and np.allclose(z_hi, 1.5)
    # the dividing wall (x = 2.95..3.05, y < 3) is covered by some box
    centre = np.array([3.0, 1.5])
    covered = [(abs(model.geom_pos[b, 0] - centre[0]) <= model.geom_size[b, 0]) and
               (abs(model.geom_pos[b, 1] - centre[1]) <= model.geom_size[b, 1]) for b in boxes]
    assert any(covered)


def test_visual_mesh_is_decimated_to_budget():
    sphere = trimesh.creation.icosphere(subdivisions=6, radius=0.5)  # 81,920 triangles
    sphere.apply_translation([3.0, 2.0, 1.0])
    room = boxes_scene(room_boxes(6.0, 4.0))
    v = np.concatenate([room.vertices, sphere.vertices])
    f = np.concatenate([room.faces, sphere.faces + len(room.vertices)])
    colors = np.concatenate([room.face_colors, np.tile([[200, 30, 30]], (len(sphere.faces), 1))])
    mats = np.zeros(len(f))
    scene = Scene("big", v, f, mats, ("plaster",), colors)
    v2, f2, c2 = decimate(scene.vertices, scene.faces, scene.face_colors, 20_000)
    assert len(f2) <= 20_000 and len(f2) > 10_000
    assert (c2 == [200, 30, 30]).all(axis=1).any()  # colours follow the faces
    model = build_model(scene, NavGrid.build(scene, use_cache=False), BuildConfig(max_visual_triangles=20_000))
    assert model.mesh_facenum.sum() <= 20_000


def test_decimated_furnished_apartment_compiles():
    # decimation can leave a rare colour a single triangle; MuJoCo rejects meshes of < 4 vertices
    # ("at least 4 vertices required" before such groups were merged into one extra geom)
    from mjav.scenes.generator import generate_apartment

    scene = generate_apartment(1001, n_rooms=7)
    assert len(scene.faces) > 12_000
    model = build_model(scene, NavGrid.build(scene, use_cache=False), BuildConfig(max_visual_triangles=6_000))
    assert model.mesh_facenum.sum() < 0.6 * len(scene.faces)  # boxes and quads (~10k here) are kept whole
    assert BuildConfig().max_visual_triangles == 16_000
    # the floors and ceilings survive (a global quadric decimation collapsed their flat quads first)
    v, f, _ = decimate(scene.vertices, scene.faces, scene.face_colors, 6_000)

    def flat_area(vv, ff, z, up):
        tri = vv[ff].astype(np.float64)
        n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        on = (np.abs(tri[:, :, 2] - z).max(1) < 1e-4) & ((n[:, 2] > 0) == up)
        return 0.5 * np.linalg.norm(n[on], axis=1).sum()

    for z, up in ((0.0, True), (scene.ceiling_height, False)):
        assert flat_area(v, f, z, up) == pytest.approx(flat_area(scene.vertices, scene.faces, z, up), rel=0.01)
