"""Procedural apartments: plan ranges, doors, closed exterior, furniture rules, determinism."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy import ndimage

from mjav.scenes.furniture import BUILDERS, DOOR_KEEP, ROOM_PLANS
from mjav.scenes.generator import GENERATOR_VERSION, MAX_FACES, ApartmentLayout, generate_apartment
from mjav.scenes.materials import DEFAULT_COLORS, MATERIALS
from mjav.scenes.scene import Scene

SEEDS = range(10)
CELL = 0.05


@pytest.fixture(scope="module")
def scenes() -> list[Scene]:
    styles = ["apartment"] * 6 + ["office"] * 2 + ["hotel"] * 2
    return [generate_apartment(seed, style=style) for seed, style in zip(SEEDS, styles)]


def _layout(scene: Scene) -> ApartmentLayout:
    return ApartmentLayout.from_meta(scene.meta)


def test_materials_table():
    assert MATERIALS[:3] == ("plaster", "concrete", "wood_floor") and len(MATERIALS) == 15
    assert MATERIALS[12:] == ("curtain", "rug", "acoustic_panel")  # generator v3 appended the panel
    assert set(DEFAULT_COLORS) == set(MATERIALS)
    assert all(len(c) == 3 and all(0 <= v <= 255 for v in c) for c in DEFAULT_COLORS.values())


def test_room_count_area_ceiling_ranges(scenes):
    counts = set()
    for s in scenes:
        lay = _layout(s)
        counts.add(len(lay.rooms))
        assert 3 <= len(lay.rooms) <= 7
        assert 40.0 <= lay.area <= 150.0
        x0, y0, x1, y1 = lay.outer
        assert lay.area == pytest.approx((x1 - x0) * (y1 - y0))  # the rooms tile the outline
        assert 2.4 <= s.ceiling_height <= 2.8 and s.floor_height == 0.0
        assert s.bounds[0, 2] == pytest.approx(0.0) and s.bounds[1, 2] == pytest.approx(s.ceiling_height)
        assert s.meta["generator_version"] == GENERATOR_VERSION
        assert len(s.faces) <= MAX_FACES
        assert {"bathroom"} <= {r["type"] for r in lay.rooms}
    assert len(counts) >= 3  # the seed really varies the plan


def test_doors_connect_every_room_and_fit_the_robot(scenes):
    for s in scenes:
        lay = _layout(s)
        assert lay.is_connected()
        for d in lay.doors:
            assert 0.9 <= d["width"] <= 1.1 and d["top"] == pytest.approx(2.0)
            a, b = (lay.rooms[i]["rect"] for i in d["rooms"])
            axis = 0 if d["normal"] == "x" else 1
            # the door sits on the wall the two rooms share
            assert d["center"][axis] in (a[axis], a[axis + 2]) and d["center"][axis] in (b[axis], b[axis + 2])


def _rays(scene: Scene, origins: np.ndarray, dirs: np.ndarray) -> np.ndarray:
    return trimesh.ray.ray_pyembree.RayMeshIntersector(scene.mesh).intersects_any(origins, dirs)


def test_door_openings_are_open_and_the_outside_is_closed():
    s = generate_apartment(3, furnish=False)
    lay = _layout(s)
    # a short horizontal ray through each doorway at knee height meets no wall
    orig, dirs = [], []
    for d in lay.doors:
        n = np.array([1.0, 0, 0]) if d["normal"] == "x" else np.array([0, 1.0, 0])
        c = np.array([*d["center"], 0.5])
        orig.append(c - 0.3 * n)
        dirs.append(n)
    hits = trimesh.ray.ray_pyembree.RayMeshIntersector(s.mesh).intersects_location(np.array(orig), np.array(dirs))
    locs, idx = hits[0], hits[1]
    dist = np.linalg.norm(locs - np.array(orig)[idx], axis=1)
    assert np.all(dist > 0.6), "a doorway is blocked"
    # the lintel closes the wall above the door
    up = _rays(s, np.array(orig) + [0, 0, 1.8], np.array(dirs))
    assert up.all()
    # no ray from any room centre escapes the apartment (exterior walls closed, ceiling present)
    angles = np.linspace(0, 2 * np.pi, 48, endpoint=False)
    for room in lay.rooms:
        x0, y0, x1, y1 = room["rect"]
        for z in (0.3, 1.0, 2.2):
            o = np.tile([(x0 + x1) / 2, (y0 + y1) / 2, z], (len(angles), 1))
            dirs = np.stack([np.cos(angles), np.sin(angles), np.full_like(angles, 0.1)], 1)
            assert _rays(s, o, dirs).all()


def test_every_face_has_a_valid_material(scenes):
    for s in scenes:
        assert s.materials == MATERIALS
        assert s.face_materials.shape == (len(s.faces),)
        assert s.face_materials.min() >= 0 and s.face_materials.max() < len(MATERIALS)
        used = {MATERIALS[i] for i in np.unique(s.face_materials)}
        assert {"plaster"} <= used and used & {"wood_floor", "tile", "carpet"}
        # floor faces at z = 0 facing up carry their room's floor material
        lay = _layout(s)
        n = s.mesh.face_normals
        c = s.mesh.triangles_center
        floor = (n[:, 2] > 0.99) & (np.abs(c[:, 2]) < 1e-6)
        for f in np.flatnonzero(floor):
            room = lay.rooms[lay.room_at(c[f, 0], c[f, 1])]
            assert MATERIALS[s.face_materials[f]] == room["floor"]
        assert len(np.unique(s.face_colors, axis=0)) > 10  # coloured per object


def test_furniture_matches_the_room_type(scenes):
    variants = {"bath": {"bathtub", "shower"}}
    beds = bedrooms = 0
    for s in scenes:
        lay = _layout(s)
        for f in lay.furniture:
            room_type = lay.rooms[f["room"]]["type"]
            allowed = set().union(*(variants.get(k, {k}) for k, *_ in ROOM_PLANS[room_type]))
            if any(w["room"] == f["room"] for w in lay.windows):
                allowed.add("curtain")  # curtains hang beside windows, in any room that has one
            assert f["kind"] in allowed, (f["kind"], room_type)
        for r in lay.rooms:
            kinds = {f["kind"] for f in lay.furniture if f["room"] == r["id"]}
            bedrooms += r["type"] == "bedroom"
            beds += r["type"] == "bedroom" and "bed" in kinds
            if r["type"] == "bathroom":
                assert kinds & {"toilet", "sink", "bathtub", "shower"}
    assert bedrooms and beds >= 0.8 * bedrooms
    assert set(k for plan in ROOM_PLANS.values() for k, *_ in plan) <= set(BUILDERS)


def _free_grid(lay: ApartmentLayout, walls: list, extra: list) -> tuple[np.ndarray, float, float]:
    x0, y0, x1, y1 = lay.outer
    nx, ny = round((x1 - x0) / CELL), round((y1 - y0) / CELL)
    occ = np.zeros((ny, nx), bool)
    for lo, hi in walls + extra:
        if lo[2] > 1.5:  # door lintels are above the robot
            continue
        i0, i1 = int(np.floor((lo[1] - y0) / CELL + 1e-6)), int(np.ceil((hi[1] - y0) / CELL - 1e-6))
        j0, j1 = int(np.floor((lo[0] - x0) / CELL + 1e-6)), int(np.ceil((hi[0] - x0) / CELL - 1e-6))
        occ[max(i0, 0):i1, max(j0, 0):j1] = True
    return ~occ, x0, y0


def test_furniture_keeps_rooms_connected_and_doors_clear(scenes):
    for s in scenes:
        lay = _layout(s)
        assert lay.furniture, "no furniture placed"
        rects = [f["rect"] for f in lay.furniture]
        for i, a in enumerate(rects):  # no two items overlap
            for b in rects[i + 1:]:
                assert not (a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]), (a, b)
        for f in lay.furniture:  # each item inside its room's inner wall faces
            r = lay.rooms[f["room"]]["rect"]
            assert r[0] + 0.05 - 1e-6 <= f["rect"][0] and f["rect"][2] <= r[2] - 0.05 + 1e-6
            assert r[1] + 0.05 - 1e-6 <= f["rect"][1] and f["rect"][3] <= r[3] - 0.05 + 1e-6
            assert f["height"] < s.ceiling_height
        for d in lay.doors:  # >= 0.6 m clear in front of every door, on both sides
            cx, cy = d["center"]
            w = d["width"] / 2
            dx, dy = (0.65, w) if d["normal"] == "x" else (w, 0.65)  # 0.05 wall half + 0.6 m
            zone = (cx - dx, cy - dy, cx + dx, cy + dy)
            for a in rects:
                assert not (a[0] < zone[2] and zone[0] < a[2] and a[1] < zone[3] and zone[1] < a[3])
        # a robot of radius 0.18 m on a 5 cm grid reaches every room from every other
        boxes = [[[*f["rect"][:2], 0.0], [*f["rect"][2:], f["height"]]] for f in lay.furniture]
        free, x0, y0 = _free_grid(lay, s.meta["walls"], boxes)
        nav = ndimage.distance_transform_edt(free) * CELL > 0.18 + CELL
        lab, _ = ndimage.label(nav)
        ids = set()
        for r in lay.rooms:
            rx0, ry0, rx1, ry1 = r["rect"]
            i0, i1, j0, j1 = (round((v - o) / CELL) for v, o in ((ry0, y0), (ry1, y0), (rx0, x0), (rx1, x0)))
            sl = lab[i0:i1, j0:j1]
            vals, counts = np.unique(sl[sl > 0], return_counts=True)
            assert len(vals), f"room {r['id']} ({r['type']}) has no navigable cell"
            ids.add(int(vals[np.argmax(counts)]))
        assert len(ids) == 1, f"rooms split into {len(ids)} navigable regions"
    assert DOOR_KEEP >= 0.6


def test_deterministic_and_seed_dependent():
    a, b, c = generate_apartment(5), generate_apartment(5), generate_apartment(6)
    assert a.digest == b.digest and np.array_equal(a.face_colors, b.face_colors) and a.meta == b.meta
    assert a.digest != c.digest


def test_save_load_keeps_the_digest(tmp_path):
    s = generate_apartment(2, n_rooms=4)
    back = Scene.load(s.save(tmp_path / "s"))
    assert back.digest == s.digest and np.array_equal(back.face_colors, s.face_colors)
    assert _layout(back).rooms == _layout(s).rooms


def test_options_are_honoured():
    s = generate_apartment(1, n_rooms=7, area=140.0, ceiling_height=2.7, corridor=True)
    lay = _layout(s)
    assert len(lay.rooms) == 7 and lay.area == pytest.approx(140.0, abs=1.0) and s.ceiling_height == 2.7
    assert "corridor" in {r["type"] for r in lay.rooms}
    bare = generate_apartment(1, furnish=False, windows=False)
    assert not _layout(bare).furniture and not _layout(bare).windows
    assert "glass" not in {MATERIALS[i] for i in np.unique(bare.face_materials)}


@pytest.mark.parametrize("options, words", [
    ({"n_rooms": 9}, "n_rooms"),
    ({"n_rooms": 2}, "n_rooms"),
    ({"area": 500}, "area"),
    ({"n_rooms": 7, "area": 40}, "too small"),
    ({"ceiling_height": 3.5}, "ceiling_height"),
    ({"style": "castle"}, "style"),
    ({"colour": "red"}, "unknown option"),
    ({"corridor": True, "n_rooms": 3}, "corridor"),
])
def test_impossible_options_are_rejected(options, words):
    with pytest.raises(ValueError, match=words):
        generate_apartment(0, **options)
    with pytest.raises(ValueError, match="seed"):
        generate_apartment(-1)
