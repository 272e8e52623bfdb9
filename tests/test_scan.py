"""Scan import: a generated apartment exported as one plain mesh (PLY z-up, GLB y-up) comes back."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh

from mjav.errors import SceneFormatError, SceneNotFoundError
from mjav.scenes.generator import generate_apartment
from mjav.scenes.materials import MATERIALS
from mjav.scenes.scan import UP_AXES, estimate_floor_height, import_scan


@pytest.fixture(scope="module")
def apartment():
    return generate_apartment(4, n_rooms=4)


def _floor_and_ceiling_faces(scene):
    n, c = scene.mesh.face_normals, scene.mesh.triangles_center
    floor = (n[:, 2] > 0.99) & (np.abs(c[:, 2]) < 1e-6)
    ceiling = (n[:, 2] < -0.99) & (np.abs(c[:, 2] - scene.ceiling_height) < 1e-6)
    return floor, ceiling


def test_up_axes_are_rotations_taking_up_to_z():
    for axis, rot in UP_AXES.items():
        up = np.zeros(3)
        up["xyz".index(axis[-1])] = -1.0 if axis.startswith("-") else 1.0
        assert np.allclose(rot @ up, [0, 0, 1]) and np.isclose(np.linalg.det(rot), 1.0)


def test_ply_round_trip(apartment, tmp_path):
    path = tmp_path / "apt" / "mesh.ply"
    path.parent.mkdir()
    trimesh.Trimesh(apartment.vertices, apartment.faces, face_colors=apartment.face_colors, process=False).export(path)
    scene = import_scan(path)
    assert scene.name == "apt" and scene.source == "scan:mesh.ply"  # Replica layout: <name>/mesh.ply
    assert len(scene.faces) == len(apartment.faces)
    assert np.allclose(scene.bounds, apartment.bounds, atol=1e-5)
    assert abs(scene.floor_height - 0.0) < 0.01
    assert abs(scene.ceiling_height - apartment.ceiling_height) < 0.01
    assert np.array_equal(scene.face_colors, apartment.face_colors)
    floor, ceiling = _floor_and_ceiling_faces(apartment)
    labels = np.array(MATERIALS)[scene.face_materials]
    assert (labels[floor] == "wood_floor").all() and (labels[ceiling] == "ceiling_tile").all()
    assert (labels[~floor & ~ceiling] == "plaster").mean() > 0.9  # walls and furniture: the given material


def test_glb_y_up_round_trip_with_node_transforms(apartment, tmp_path):
    to_y_up = UP_AXES["y"].T  # inverse rotation: z-up -> y-up
    half = len(apartment.faces) // 2
    parts = []
    for sl in (slice(0, half), slice(half, None)):
        m = trimesh.Trimesh(apartment.vertices, apartment.faces[sl], face_colors=apartment.face_colors[sl],
                            process=False)
        m.remove_unreferenced_vertices()
        m.vertices = m.vertices @ to_y_up.T
        parts.append(m)
    shift = np.eye(4)
    shift[:3, 3] = [0.0, 0.0, -2.0]  # the second node is stored 2 m off and moved back by its transform
    parts[1].apply_translation([0.0, 0.0, 2.0])
    glb = trimesh.Scene()
    glb.add_geometry(parts[0], node_name="a")
    glb.add_geometry(parts[1], node_name="b", transform=shift)
    path = tmp_path / "house.glb"
    glb.export(path)
    scene = import_scan(path, up_axis="y", name="house")
    assert scene.name == "house" and len(scene.faces) == len(apartment.faces)
    assert np.allclose(scene.bounds, apartment.bounds, atol=1e-4)
    assert abs(scene.floor_height) < 0.01
    # the wrong up axis puts no floor at z = 0
    wrong = import_scan(path, up_axis="z")
    assert not np.allclose(wrong.bounds, apartment.bounds, atol=0.1)


def test_scale_and_given_floor(apartment, tmp_path):
    path = tmp_path / "cm.ply"
    trimesh.Trimesh(apartment.vertices * 100.0 + [0, 0, 50.0], apartment.faces, process=False).export(path)
    scene = import_scan(path, scale=0.01)
    assert abs(scene.floor_height - 0.5) < 0.01
    assert np.allclose(scene.bounds[1] - scene.bounds[0], apartment.bounds[1] - apartment.bounds[0], atol=1e-3)
    assert (scene.face_colors == 180).all()  # no colours in the file: grey
    assert import_scan(path, scale=0.01, floor_height=0.4).floor_height == pytest.approx(0.4)


def test_vertex_colours_become_face_colours(tmp_path):
    box = trimesh.creation.box()
    box.visual.vertex_colors = np.tile([200, 10, 10, 255], (len(box.vertices), 1))
    path = tmp_path / "box.ply"
    box.export(path)
    scene = import_scan(path)
    assert (scene.face_colors == [200, 10, 10]).all()


def test_floor_estimate_ignores_small_lower_clutter():
    # a big floor at z = 1 and a small upward patch below it (scanning noise)
    v = np.array([[0, 0, 1], [10, 0, 1], [10, 10, 1], [0, 10, 1], [0, 0, 0], [0.1, 0, 0], [0, 0.1, 0]], float)
    f = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6]])
    assert estimate_floor_height(v, f) == pytest.approx(1.0)


def _write(path, text: str):
    path.write_text(text)
    return path


def test_clear_errors(tmp_path):
    with pytest.raises(SceneNotFoundError, match="nope.ply"):
        import_scan(tmp_path / "nope.ply")
    garbage = tmp_path / "garbage.ply"
    garbage.write_bytes(b"\x00\x01 definitely not a mesh")
    with pytest.raises(SceneFormatError, match="garbage.ply"):
        import_scan(garbage)
    header = ["ply", "format ascii 1.0", "element vertex 0", "property float x", "property float y",
              "property float z", "element face 0", "property list uchar int vertex_indices", "end_header", ""]
    empty = _write(tmp_path / "empty.ply", "\n".join(header))
    with pytest.raises(SceneFormatError, match="empty.ply"):
        import_scan(empty)
    nan = _write(tmp_path / "nan.obj", "v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n")
    with pytest.raises(SceneFormatError, match=r"nan.obj: vertex 2 is not finite"):
        import_scan(nan)
    with pytest.raises(ValueError, match="up_axis"):
        import_scan(nan, up_axis="w")
    with pytest.raises(ValueError, match="scale"):
        import_scan(nan, scale=0.0)
    with pytest.raises(ValueError, match="material"):
        import_scan(nan, material="cheese")


def test_rotated_scan_is_aligned_to_its_walls(tmp_path):
    """A scan whose walls run at 30 degrees comes back axis-aligned: few collision boxes, same area."""
    import numpy as np
    import trimesh

    from mjav.mjcf.collision import merge_rectangles
    from mjav.scenes.generator import generate_apartment
    from mjav.scenes.navgrid import NavGrid
    from mjav.scenes.scan import dominant_wall_angle, import_scan

    scene = generate_apartment(3)
    angle = np.deg2rad(30)
    rot = trimesh.transformations.rotation_matrix(angle, [0, 0, 1])
    mesh = trimesh.Trimesh(scene.vertices, scene.faces, process=False)
    mesh.apply_transform(rot)
    assert abs(np.rad2deg(dominant_wall_angle(mesh.vertices, mesh.faces)) - 30) < 0.5
    path = tmp_path / "rotated.ply"
    mesh.export(path)
    aligned = import_scan(path)
    unaligned = import_scan(path, align_walls=False)
    assert abs(np.rad2deg(aligned.meta["scan"]["wall_alignment_yaw"]) + 30) < 0.5
    boxes_aligned = len(merge_rectangles(~NavGrid.build(aligned, use_cache=False).free))
    boxes_rotated = len(merge_rectangles(~NavGrid.build(unaligned, use_cache=False).free))
    assert boxes_aligned < 0.5 * boxes_rotated


def test_a_scan_in_millimetres_is_refused_with_its_extent_and_a_scale_hint(tmp_path):
    flat = trimesh.creation.box(extents=(10000.0, 8000.0, 2600.0))  # a 10 m x 8 m flat written in millimetres
    path = tmp_path / "flat_mm.ply"
    flat.export(path)
    with pytest.raises(SceneFormatError, match=r"spans 1e\+04 x 8000 x 2600 m at scale=1.*pass scale=0.001"):
        import_scan(path)
    bounds = import_scan(path, scale=0.001).bounds  # the box is centred on the origin
    np.testing.assert_allclose(bounds[1] - bounds[0], [10.0, 8.0, 2.6], atol=0.01)


def test_navgrid_memory_is_bounded_before_any_allocation():
    from mjav.scenes.navgrid import NavGrid
    from mjav.scenes.scene import Scene, box_mesh

    v, f = box_mesh([0, 0, -0.1], [2000.0, 2000.0, 0.0])  # 2 km square: 40000^2 cells, ~240 GiB
    huge = Scene("huge", v, f, np.zeros(len(f), int), ("plaster",), np.full((len(f), 3), 150, np.uint8), 0.0)
    with pytest.raises(SceneFormatError, match=r"huge.*40\d\d\d x 40\d\d\d cells.*GiB.*is it in metres"):
        NavGrid.build(huge, use_cache=False)


def _polygon_ply(path, binary: bool = False) -> tuple[int, float]:
    """A 4 m x 3 m room as polygons; returns (triangles expected, total area).

    Binary: quads only, as Replica's mesh.ply (trimesh 5.2 reads mixed-size face lists only from
    ASCII PLY: a binary file with a quad and a triangle raises "PLY is unexpected length").
    ASCII: quads, pentagons and a triangle mixed."""
    verts = np.array([[0, 0, 0], [2, 0, 0], [4, 0, 0], [4, 3, 0], [2, 3, 0], [0, 3, 0],  # floor (z = 0)
                      [0, 0, 2.5], [2, 0, 3.0], [4, 0, 2.5],  # a gabled wall along y = 0
                      [4, 3, 2.5], [0, 3, 2.5]], float)
    floor = [[0, 1, 4, 5], [1, 2, 3, 4]]  # two floor quads (counter-clockwise seen from above)
    if binary:
        faces, expect = floor + [[5, 3, 9, 10]], (6, 12.0 + 10.0)  # + the flat wall along y = 3 as a quad
    else:  # + a gabled pentagon wall (4 x 2.5 + 0.5 * 4 * 0.5 m²), a flat pentagon wall, a triangle
        faces, expect = floor + [[0, 6, 7, 8, 2], [5, 4, 3, 9, 10], [0, 5, 10]], (11, 12.0 + 11.0 + 10.0 + 3.75)
    header = ["ply", "format " + ("binary_little_endian" if binary else "ascii") + " 1.0",
              f"element vertex {len(verts)}", "property float x", "property float y", "property float z",
              f"element face {len(faces)}", "property list uchar int vertex_indices", "end_header"]
    if binary:
        import struct

        body = b"".join(struct.pack("<3f", *v) for v in verts)
        body += b"".join(struct.pack("<B", len(f)) + struct.pack(f"<{len(f)}i", *f) for f in faces)
        path.write_bytes(("\n".join(header) + "\n").encode() + body)
    else:
        lines = [" ".join(f"{c:g}" for c in v) for v in verts] + [" ".join(map(str, [len(f), *f])) for f in faces]
        path.write_text("\n".join(header + lines) + "\n")
    return expect


@pytest.mark.parametrize("binary", [False, True])
def test_quad_and_ngon_faces_are_split_into_triangles(tmp_path, binary):
    path = tmp_path / "quads" / "mesh.ply"
    path.parent.mkdir()
    n_tri, area = _polygon_ply(path, binary)
    scene = import_scan(path, align_walls=False)
    assert scene.faces.shape == (n_tri, 3)  # a quad gives 2 triangles, a pentagon 3
    assert scene.mesh.area == pytest.approx(area, rel=1e-6)  # the split covers each polygon exactly once
    assert scene.floor_height == pytest.approx(0.0)
    floor = scene.mesh.face_normals[:, 2] > 0.99
    assert floor.sum() == 4 and scene.mesh.area_faces[floor].sum() == pytest.approx(12.0)
