"""The furniture library: detail of the catalog scenes, thin legs as real obstacles, collision."""
from __future__ import annotations

import mujoco
import numpy as np
import pytest

from mjav.mjcf.build import build_model
from mjav.robot.base import RobotConfig
from mjav.robot.controller import WheelController
from mjav.scenes.architecture import MeshBuilder
from mjav.scenes.catalog import CATALOG
from mjav.scenes.furniture import BUILDERS, place_parts
from mjav.scenes.furniture.decor import floor_lamp
from mjav.scenes.furniture.tables import dining_set
from mjav.scenes.generator import ApartmentLayout, generate_apartment
from mjav.scenes.materials import MATERIALS
from mjav.scenes.navgrid import NavGrid
from mjav.scenes.scene import Scene


@pytest.fixture(scope="module")
def catalog_scenes() -> dict[str, Scene]:
    return {name: generate_apartment(seed, name=name, **opts) for name, (seed, opts) in CATALOG.items()}


def test_catalog_scenes_are_detailed(catalog_scenes):
    counts = np.array([len(s.faces) for s in catalog_scenes.values()])
    curtained = windowed = 0
    assert np.median(counts) >= 15_000 and counts.min() >= 8_000  # generator v1: median 2,562
    for name, s in catalog_scenes.items():
        used = {MATERIALS[i] for i in np.unique(s.face_materials)}
        assert len(used) >= 10, (name, used)
        assert {"plaster", "wood", "fabric", "glass", "metal", "tile", "plant"} <= used, name
        lay = ApartmentLayout.from_meta(s.meta)
        windowed += bool(lay.windows)
        curtained += bool(lay.windows) and "curtain" in used  # a curtain may not fit beside a wardrobe
        if any(r["type"] in ("living_room", "bedroom") for r in lay.rooms):
            assert "rug" in used, name
    assert curtained >= 0.8 * windowed


def test_every_room_is_furnished(catalog_scenes):
    must = {"living_room": {"sofa", "coffee_table"}, "bedroom": {"bed", "wardrobe"}, "kitchen": {"counter", "fridge"},
            "bathroom": {"toilet", "sink"}, "office": {"desk_unit"}, "meeting_room": {"meeting_set"}}
    seen: dict[str, list[bool]] = {}
    full: dict[str, list[bool]] = {}
    for name, s in catalog_scenes.items():
        lay = ApartmentLayout.from_meta(s.meta)
        for r in lay.rooms:
            kinds = {f["kind"] for f in lay.furniture if f["room"] == r["id"]}
            assert kinds, f"{name}: room {r['id']} ({r['type']}) is empty"
            seen.setdefault(r["type"], []).append(bool(must.get(r["type"], set()) & kinds))
            full.setdefault(r["type"], []).append(must.get(r["type"], set()) <= kinds)
    for room_type, got in ((t, g) for t, g in seen.items() if t in must):  # a small room may not fit everything (a wardrobe beside the bed)
        assert all(got), (room_type, got)
        assert np.mean(full[room_type]) >= 0.7, (room_type, full[room_type])


def test_builders_give_closed_detailed_parts():
    rng = np.random.default_rng(0)
    for kind, build in BUILDERS.items():
        item = build(rng, 3.0) if kind == "counter" else build(rng)
        mb = MeshBuilder()
        mb.parts(item.parts)
        v, f, m, c = mb.arrays()
        assert len(f) >= 12 and np.isfinite(v).all(), kind
        # every part inside the item's declared footprint (a small overhang for handles and pictures)
        assert v[:, 0].min() >= -item.w / 2 - 0.03 and v[:, 0].max() <= item.w / 2 + 0.03, kind
        assert v[:, 1].min() >= -0.03 and v[:, 1].max() <= item.d + 0.03, kind
        assert v[:, 2].min() >= -1e-6 and v[:, 2].max() <= item.h + 1e-6, kind
    assert generate_apartment(7).digest == generate_apartment(7).digest  # seeded


def _room_with(parts: list, width: float = 6.0, depth: float = 4.0) -> Scene:
    mb = MeshBuilder()
    mb.quad(0, 0, width, depth, 0.0, True, "wood_floor", (150, 110, 80))
    for lo, hi in (([-0.1, 0, 0], [0, depth, 2.5]), ([width, 0, 0], [width + 0.1, depth, 2.5]),
                   ([0, -0.1, 0], [width, 0, 2.5]), ([0, depth, 0], [width, depth + 0.1, 2.5])):
        mb.box(lo, hi, "plaster", (220, 220, 210))
    mb.quad(0, 0, width, depth, 2.5, False, "plaster", (230, 230, 230))
    mb.parts(parts)
    v, f, m, c = mb.arrays()
    return Scene("furnished_test_room", v, f, m, MATERIALS, c, floor_height=0.0, ceiling_height=2.5)


def _drive(model, x, y, yaw, steps=8):
    data = mujoco.MjData(model)
    ctrl = WheelController(model, RobotConfig())
    ctrl.set_pose(data, x, y, yaw)
    xs, blocked, res = [], False, None
    for _ in range(steps):
        res = ctrl.execute(data, 0.5, 0.0)
        blocked |= res.blocked
        xs.append(ctrl.pose(data)[0])
    return np.array(xs), blocked, res


def test_robot_stops_at_a_thin_lamp_pole():
    lamp = floor_lamp(np.random.default_rng(1))
    pole_x, pole_y = 4.0, 2.0  # the pole stands at the item's local (0, 0.2)
    scene = _room_with(place_parts(lamp.parts, 0, pole_x, pole_y - 0.2))
    grid = NavGrid.build(scene, use_cache=False)
    pole_r = next(p.r for p in lamp.parts if getattr(p, "r", 1.0) < 0.02)
    assert pole_r < 0.015  # a 2.6 cm pole: thinner than half a navgrid cell
    # the pole's cell is blocked and no navigable cell lies within the robot radius of it
    assert not grid.free[tuple(grid.to_cell(np.array([pole_x, pole_y])))]
    nav_xy = grid.to_world(np.argwhere(grid.navigable))
    assert np.linalg.norm(nav_xy - [pole_x, pole_y], axis=1).min() > 0.18
    model = build_model(scene, grid)
    xs, blocked, res = _drive(model, 2.2, pole_y, 0.0)  # straight at the pole
    assert blocked and res.collided
    assert xs.max() < pole_x - 0.18  # the body never reaches the pole, so it never passes through it
    assert xs[-1] == pytest.approx(pole_x - 0.18 - 0.16, abs=0.1)  # stopped by the lamp's base plate


def test_robot_stops_at_a_table_leg_and_never_goes_under_the_table():
    table = dining_set(np.random.default_rng(3))
    tx, ty = 4.2, 1.0
    scene = _room_with(place_parts(table.parts, 1, tx, ty))  # rotated: the table's long side faces -x
    grid = NavGrid.build(scene, use_cache=False)
    legs = [p for p in place_parts(table.parts, 1, tx, ty)
            if hasattr(p, "lo") and p.hi[2] - p.lo[2] > 0.6 and p.hi[0] - p.lo[0] < 0.06 and p.hi[1] - p.lo[1] < 0.06]
    assert len(legs) >= 4
    leg = min(legs, key=lambda p: (p.lo[0], p.lo[1]))  # the table leg nearest the robot, on the -x side
    lx, ly = (leg.lo[0] + leg.hi[0]) / 2, (leg.lo[1] + leg.hi[1]) / 2
    top = next(p for p in place_parts(table.parts, 1, tx, ty) if hasattr(p, "lo") and p.hi[2] == pytest.approx(0.75))
    # the gap under the table is in the robot's body slab: nothing under it is navigable
    under = grid.to_world(np.argwhere(grid.navigable))
    inside = ((under[:, 0] > top.lo[0]) & (under[:, 0] < top.hi[0]) & (under[:, 1] > top.lo[1]) & (under[:, 1] < top.hi[1]))
    assert not inside.any()
    model = build_model(scene, grid)
    xs, blocked, res = _drive(model, 1.2, ly, 0.0)  # aimed at the leg, past the chairs' side
    assert blocked and res.collided
    assert xs.max() < leg.lo[0] - 0.18 + 0.03  # never into the leg, never under the table


def test_no_wall_cabinets_in_front_of_a_window():
    from mjav.scenes.furniture import furnish_room

    room = {"id": 0, "type": "kitchen", "rect": [0.0, 0.0, 3.6, 2.6]}
    # a window in the middle of every wall (panes just off the inner wall faces, as the generator's)
    windows = [{"room": 0, "lo": [1.2, 0.053, 0.9], "hi": [2.4, 0.073, 2.1]},
               {"room": 0, "lo": [1.2, 2.527, 0.9], "hi": [2.4, 2.547, 2.1]},
               {"room": 0, "lo": [0.053, 0.8, 0.9], "hi": [0.073, 1.8, 2.1]},
               {"room": 0, "lo": [3.527, 0.8, 0.9], "hi": [3.547, 1.8, 2.1]}]
    door = {"rooms": [0, 1], "center": [3.6, 0.6], "normal": "x", "width": 0.9, "top": 2.0}
    seen = 0
    for seed in range(6):
        mb = MeshBuilder()
        records = furnish_room(np.random.default_rng(seed), room, [door], mb, 2.5, windows)
        v, f, _, _ = mb.arrays()
        for r in (r for r in records if r["kind"] == "counter"):
            seen += 1
            x0, y0, x1, y1 = r["rect"]
            inside = (v[:, 0] > x0 + 0.03) & (v[:, 0] < x1 - 0.03) & (v[:, 1] > y0 + 0.03) & (v[:, 1] < y1 - 0.03)
            assert v[inside, 2].max() < 1.46 and r["height"] < 1.46  # worktop, tap, kettle: no wall cabinets
    assert seen >= 3


def test_soft_furnishings_of_generator_3(catalog_scenes):
    """Corridors get a runner along their length, offices and meeting rooms wall absorbers, bathrooms
    towels (generator v3: these rooms had measured RT60 0.8-1.1 s at 500 Hz-1 kHz with v2)."""
    rug, panel, fabric = (MATERIALS.index(m) for m in ("rug", "acoustic_panel", "fabric"))
    corridors = 0
    for name, s in catalog_scenes.items():
        lay = ApartmentLayout.from_meta(s.meta)
        c = s.mesh.triangles_center
        area = s.mesh.area_faces
        for r in lay.rooms:
            x0, y0, x1, y1 = r["rect"]
            inside = (c[:, 0] > x0) & (c[:, 0] < x1) & (c[:, 1] > y0) & (c[:, 1] < y1)
            if r["type"] == "corridor":
                corridors += 1
                flat = inside & (s.face_materials == rug) & (c[:, 2] < 0.02)
                assert flat.any(), (name, r["id"])
                along = 0 if x1 - x0 >= y1 - y0 else 1
                span = c[flat, along].max() - c[flat, along].min()
                assert span >= max(x1 - x0, y1 - y0) - 1.0, (name, span)  # the runner: 0.3 m short of each end
            if r["type"] in ("office", "meeting_room"):
                assert area[inside & (s.face_materials == panel)].sum() > 0.5, (name, r["type"])
            if r["type"] == "bathroom":
                assert area[inside & (s.face_materials == fabric)].sum() > 1.0, name  # towels on the rail
    assert corridors >= 3
