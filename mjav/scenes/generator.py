"""Procedural Replica-like apartments: a seeded floor plan, walls with doors, windows, furniture.

The plan is a partition of a rectangle into axis-aligned rooms, either by recursive splits or as
a corridor spine with rooms off both sides. Doors follow a minimum spanning tree of the room
adjacency graph (so every room is reachable) plus, sometimes, one extra loop. The resulting
:class:`ApartmentLayout` is kept, JSON-ready, in ``scene.meta``. All coordinates sit on a 5 cm grid.
"""
from __future__ import annotations

import json
import math
import numbers
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components, minimum_spanning_tree

from mjav.scenes.architecture import HALF, MeshBuilder, shared_wall, walls as build_walls, windows as build_windows
from mjav.scenes.furniture import furnish_room, tint
from mjav.scenes.materials import MATERIALS, material_index
from mjav.scenes.scene import Scene

GENERATOR_VERSION = "3"  # 2: furniture library with clutter, curtains, rugs, framed doors and windows
# 3: rooms furnished to real reverberation times (0.3-0.8 s): towels, shower curtains, hall runners and coats,
#    padded dining chairs, armchairs, acoustic wall panels, carpet in more bedrooms, offices and meeting rooms

GRID = 0.05  # every layout coordinate is a multiple of this
DOOR_MARGIN = 0.35  # door edge to wall end: keeps jambs clear of corners
MAX_FACES = 60000  # generator v2 catalog: 7.8k-24k; the MJCF build decimates its rendered copy

#: Per style: room-count range, total-area range (m²), minimum room side (m), room types by area
#: (largest first, cycled) and the types of the smallest rooms (smallest first).
STYLES: dict[str, dict[str, Any]] = {
    "apartment": {"n_rooms": (3, 7), "area": (40.0, 150.0), "min_side": 2.2, "smallest": ["bathroom"],
                  "types": ["living_room", "bedroom", "kitchen", "bedroom", "bedroom", "bedroom"]},
    "office": {"n_rooms": (3, 5), "area": (90.0, 150.0), "min_side": 3.0,
               "types": ["office", "meeting_room", "kitchen", "office"], "smallest": ["bathroom"]},
    "hotel": {"n_rooms": (3, 4), "area": (40.0, 60.0), "min_side": 2.2,
              "types": ["bedroom", "living_room"], "smallest": ["bathroom", "corridor"]},
}
OPTIONS = ("style", "n_rooms", "area", "ceiling_height", "corridor", "furnish", "windows")

Rect = tuple[float, float, float, float]


@dataclass
class ApartmentLayout:
    """The floor plan: rooms ``{id, type, rect, floor, ceiling}``, doors, windows, furniture."""

    style: str
    outer: Rect
    ceiling_height: float
    rooms: list[dict] = field(default_factory=list)
    doors: list[dict] = field(default_factory=list)  # {rooms: [i, j], center: [x, y], normal: "x"|"y", width, top}
    windows: list[dict] = field(default_factory=list)  # {room, lo: [x, y, z], hi: [x, y, z]}
    furniture: list[dict] = field(default_factory=list)  # {kind, room, rect, height}

    def to_dict(self) -> dict:
        """Plain JSON types only (the round trip also proves the layout is serialisable)."""
        return json.loads(json.dumps(asdict(self)))

    @classmethod
    def from_meta(cls, meta: dict) -> "ApartmentLayout":
        """The layout stored in a generated scene's ``meta``."""
        if "layout" not in meta:
            raise ValueError("scene meta holds no procedural layout (only generated scenes have one)")
        return cls(**{k: meta["layout"][k] for k in cls.__dataclass_fields__})

    def room_graph(self) -> np.ndarray:
        """(R, R) bool matrix: rooms joined by at least one door."""
        g = np.zeros((len(self.rooms),) * 2, bool)
        for d in self.doors:
            i, j = d["rooms"]
            g[i, j] = g[j, i] = True
        return g

    def is_connected(self) -> bool:
        """True when every room can be reached from every other through doors."""
        return connected_components(csr_matrix(self.room_graph()), directed=False)[0] == 1

    @property
    def area(self) -> float:
        return float(sum(_area(r["rect"]) for r in self.rooms))

    def room_at(self, x: float, y: float) -> int | None:
        """Index of the room containing (x, y), or None outside the plan."""
        for r in self.rooms:
            x0, y0, x1, y1 = r["rect"]
            if x0 <= x < x1 and y0 <= y < y1:
                return r["id"]
        return None



def _q(x: float) -> float:
    return round(round(x / GRID) * GRID, 2)


# ---------------------------------------------------------------------------------- partition
def _bsp(rng: np.random.Generator, rect: Rect, n: int, min_side: float) -> list[Rect] | None:
    """Split ``rect`` recursively into ``n`` rooms, mostly across its longer side."""
    if n == 1:
        return [rect]
    x0, y0, x1, y1 = rect
    axis = 0 if ((x1 - x0) >= (y1 - y0)) == (rng.random() < 0.85) else 1
    k = int(rng.integers(1, n))
    lo, hi = (x0, x1) if axis == 0 else (y0, y1)
    cut = _q(lo + (k / n + rng.uniform(-0.08, 0.08)) * (hi - lo))
    if min(cut - lo, hi - cut) < min_side:
        return None
    a, b = ((x0, y0, cut, y1), (cut, y0, x1, y1)) if axis == 0 else ((x0, y0, x1, cut), (x0, cut, x1, y1))
    left, right = _bsp(rng, a, k, min_side), _bsp(rng, b, n - k, min_side)
    return None if left is None or right is None else left + right


def _strip(rng, x0: float, x1: float, y0: float, y1: float, k: int, min_side: float) -> list[Rect] | None:
    """Cut the strip [x0, x1] x [y0, y1] into ``k`` rooms along x."""
    cuts = [x0] + [_q(x0 + t * (x1 - x0)) for t in np.cumsum(rng.dirichlet(np.full(k, 6.0)))[:-1]] + [x1]
    if min(b - a for a, b in zip(cuts, cuts[1:])) < min_side:
        return None
    return [(a, y0, b, y1) for a, b in zip(cuts, cuts[1:])]


def _spine(rng, area: float, n: int, min_side: float) -> tuple[list[Rect], int, int | None] | None:
    """A corridor along x with rooms above and below it and, sometimes, a full-depth room at its end.

    Returns (rects, corridor index, end-room index or None)."""
    c = _q(rng.uniform(1.2, 1.6))
    depth = _q(rng.uniform(2 * min_side + c + 0.2, 2 * min_side + c + 3.0))
    width = _q(area / depth)
    end = n >= 5 and rng.random() < 0.5
    length = _q(width - rng.uniform(3.2, 4.5)) if end else width
    yc = _q(rng.uniform(min_side, depth - c - min_side))
    k = n - 1 - int(end)
    k_bottom = int(rng.integers(1, k))
    bottom = _strip(rng, 0.0, length, 0.0, yc, k_bottom, min_side)
    top = _strip(rng, 0.0, length, yc + c, depth, k - k_bottom, min_side)
    if bottom is None or top is None or (end and width - length < min_side + 0.8):
        return None
    rects = bottom + top + [(0.0, yc, length, yc + c)]
    if end:
        rects.append((length, 0.0, width, depth))
    return rects, len(bottom) + len(top), (len(rects) - 1 if end else None)


def _bsp_plan(rng, area: float, n: int, min_side: float) -> list[Rect] | None:
    aspect = rng.uniform(1.0, 1.7)
    width = _q(math.sqrt(area * aspect))
    rects = _bsp(rng, (0.0, 0.0, width, _q(area / width)), n, min_side)
    if rects is None or any(max(x1 - x0, y1 - y0) > 3.0 * min(x1 - x0, y1 - y0) for x0, y0, x1, y1 in rects):
        return None
    return rects


# ---------------------------------------------------------------------------------- plan
def _room_types(rects: list[Rect], style: str, corridor: int | None, end: int | None) -> list[str]:
    """Types by area rank: the style's big-room list from the top, its small-room list from the bottom."""
    types = [""] * len(rects)
    order = [i for i in sorted(range(len(rects)), key=lambda i: -_area(rects[i])) if i != corridor]
    if end is not None:  # the full-depth room at a corridor's end is the main room
        order.remove(end)
        order.insert(0, end)
    if corridor is not None:
        types[corridor] = "corridor"
    small = [t for t in STYLES[style]["smallest"] if corridor is None or t != "corridor"][:len(order) - 1]
    big = STYLES[style]["types"]
    for rank, i in enumerate(order[:len(order) - len(small)]):
        types[i] = big[rank % len(big)]
    for t, i in zip(small, reversed(order)):
        types[i] = t
    return types


def _area(r: Rect) -> float:
    return (r[2] - r[0]) * (r[3] - r[1])


def _doors(rng, rects: list[Rect], types: list[str]) -> list[dict]:
    """Doors along a minimum spanning tree of the adjacency graph (hubs cheap, bathrooms dear)."""
    n, hubs = len(rects), {"corridor", "living_room", "office"}
    weight, walls = np.zeros((n, n)), {}
    for i in range(n):
        for j in range(i + 1, n):
            wall = shared_wall(rects[i], rects[j])
            if wall is None or wall[3] - wall[2] < 1.1 + 2 * DOOR_MARGIN:
                continue
            pair = {types[i], types[j]}
            weight[i, j] = 1.0 + 4.0 * ("bathroom" in pair) + 1.5 * (not pair & hubs) + 0.1 * rng.random()
            walls[i, j] = wall
    tree = minimum_spanning_tree(csr_matrix(weight)).toarray() > 0
    pairs = [p for p in walls if tree[p]]
    spare = [p for p in walls if not tree[p] and "bathroom" not in (types[p[0]], types[p[1]])]
    if spare and rng.random() < 0.3:
        pairs.append(spare[int(rng.integers(len(spare)))])
    doors = []
    for i, j in sorted(pairs):
        normal, coord, lo, hi = walls[i, j]
        width = _q(rng.uniform(0.9, 1.1))
        centre = _q(rng.uniform(lo + DOOR_MARGIN + width / 2, hi - DOOR_MARGIN - width / 2))
        xy = [coord, centre] if normal == "x" else [centre, coord]
        doors.append({"rooms": [i, j], "center": xy, "normal": normal, "width": width, "top": 2.0})
    return doors


#: Floor per room type: (usual material, alternative, probability of the alternative).
FLOORS = {"kitchen": ("tile", "tile", 0.0), "bathroom": ("tile", "tile", 0.0), "corridor": ("wood_floor", "tile", 0.3),
          "office": ("wood_floor", "carpet", 0.85), "meeting_room": ("wood_floor", "carpet", 0.85),
          "bedroom": ("wood_floor", "carpet", 0.5)}


def _floor_material(rng, room_type: str) -> str:
    usual, alternative, p = FLOORS.get(room_type, ("wood_floor", "carpet", 0.25))  # living rooms
    return alternative if rng.random() < p else usual


def plan_layout(rng: np.random.Generator, style: str, n: int, area: float, height: float,
                corridor: bool | None, tries: int = 300) -> ApartmentLayout:
    """A connected floor plan; ValueError when no plan fits after ``tries`` attempts."""
    min_side = STYLES[style]["min_side"]
    for _ in range(tries):
        spine = corridor if corridor is not None else (style == "apartment" and n >= 5 and rng.random() < 0.6)
        got = _spine(rng, area, n, min_side) if spine else _bsp_plan(rng, area, n, min_side)
        if got is None:
            continue
        rects, cor, end = got if spine else (got, None, None)
        if not STYLES[style]["area"][0] <= sum(map(_area, rects)) <= STYLES[style]["area"][1]:
            continue  # rounding to the grid pushed the total just out of range
        types = _room_types(rects, style, cor, end)
        doors = _doors(rng, rects, types)
        xs, ys = [r[2] for r in rects], [r[3] for r in rects]
        layout = ApartmentLayout(style, (0.0, 0.0, max(xs), max(ys)), height, doors=doors)
        ceiling = "ceiling_tile" if style == "office" else None
        layout.rooms = [{"id": i, "type": t, "rect": list(r), "floor": _floor_material(rng, t),
                         "ceiling": ceiling or ("plaster" if rng.random() < 0.6 else "ceiling_tile")}
                        for i, (r, t) in enumerate(zip(rects, types))]
        if layout.is_connected():  # a door per spanning-tree edge, so only a disconnected adjacency fails
            return layout
    raise ValueError(f"generate_apartment: could not lay out {n} {style} rooms in {area:.0f} m² "
                     f"(rooms need sides >= {min_side} m); try a larger area or fewer rooms")


def _check_options(options: dict) -> str:
    """Validate the options (ValueError naming the bad one); return the style."""
    unknown = sorted(set(options) - set(OPTIONS))
    if unknown:
        raise ValueError(f"generate_apartment: unknown option(s) {unknown}; known: {list(OPTIONS)}")
    style = options.get("style", "apartment")
    if style not in STYLES:
        raise ValueError(f"generate_apartment: unknown style {style!r}; known: {list(STYLES)}")
    cfg = STYLES[style]
    for key, (lo, hi) in (("n_rooms", cfg["n_rooms"]), ("area", cfg["area"]), ("ceiling_height", (2.4, 2.8))):
        v = options.get(key)
        if v is not None and not (isinstance(v, numbers.Real) and lo <= v <= hi and (key != "n_rooms" or v == int(v))):
            kind = "an integer" if key == "n_rooms" else "a number"
            raise ValueError(f"generate_apartment: {key}={v!r} must be {kind} in [{lo}, {hi}] for style {style!r}")
    n, area = options.get("n_rooms"), options.get("area")
    need = None if n is None else n * 2.0 * cfg["min_side"] ** 2  # rooms are rarely near-square at min size
    if need is not None and area is not None and area < need:
        raise ValueError(f"generate_apartment: area={area} m² too small for {n} rooms (need >= {need:.0f})")
    if options.get("corridor") and n is not None and n < 4:
        raise ValueError(f"generate_apartment: a corridor plan needs n_rooms >= 4, got {n}")
    return style


def generate_apartment(seed: int, name: str | None = None, **options: Any) -> Scene:
    """A furnished apartment (or office / hotel suite) as a Scene; the same seed gives the same scene.

    Options: ``style`` ("apartment", "office", "hotel"), ``n_rooms``, ``area`` (m², floor area),
    ``ceiling_height`` (2.4-2.8 m), ``corridor`` (force/forbid a corridor spine), ``furnish`` and
    ``windows`` (bools). Unset options are drawn from the seed. The layout is in ``meta["layout"]``.
    """
    if not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"generate_apartment: seed must be a non-negative int, got {seed!r}")
    style = _check_options(options)
    cfg, n, area, height = STYLES[style], options.get("n_rooms"), options.get("area"), options.get("ceiling_height")
    rng = np.random.default_rng([int(seed), 0x5CE7E])
    n = int(n if n is not None else rng.integers(cfg["n_rooms"][0], cfg["n_rooms"][1] + 1))
    if area is None:
        lo, hi = cfg["area"][0] + 1, cfg["area"][1] - 1  # the margin absorbs rounding to the 5 cm grid
        area = float(np.clip(n * rng.uniform(11.0, 19.0), lo, hi)) if style == "apartment" else rng.uniform(lo, hi)
    height = round(float(height if height is not None else rng.uniform(2.4, 2.8)), 2)
    layout = plan_layout(rng, style, n, float(area), height, options.get("corridor"))

    mb = MeshBuilder()
    paints = [tint(rng, "plaster") for _ in layout.rooms]
    for room in layout.rooms:
        x0, y0, x1, y1 = room["rect"]
        mb.quad(x0, y0, x1, y1, 0.0, True, room["floor"], tint(rng, room["floor"]))
        mb.quad(x0, y0, x1, y1, height, False, room["ceiling"], tint(rng, room["ceiling"]))
    walls = build_walls(rng, layout, mb, paints)
    if options.get("windows", True):
        build_windows(rng, layout, mb)
    if options.get("furnish", True):
        for room in layout.rooms:
            doors = [d for d in layout.doors if room["id"] in d["rooms"]]
            windows = [w for w in layout.windows if w["room"] == room["id"]]
            layout.furniture += furnish_room(rng, room, doors, mb, height, windows)
    v, f, m, c = mb.arrays(floor=0.0)
    if len(f) > MAX_FACES:  # a render-time budget, not a hard limit downstream: fail loudly in tests
        raise RuntimeError(f"generate_apartment(seed={seed}): {len(f)} faces, over the {MAX_FACES} budget")
    plain_options = json.loads(json.dumps(options, default=lambda v: v.item()))  # numpy scalars -> numbers
    meta = {"generator_version": GENERATOR_VERSION, "seed": int(seed), "options": plain_options,
            "layout": layout.to_dict(), "walls": walls}
    return Scene(name=name or f"{style}_seed{seed}", vertices=v, faces=f, face_materials=m, materials=MATERIALS,
                 face_colors=c, floor_height=0.0, ceiling_height=height, source="procedural", meta=meta)
