"""Furnishing a room: what each room type holds, and placing it without blocking doors or paths.

A rug lies under the middle of living rooms, bedrooms, offices and some kitchens, a runner along
corridors (1 cm thick: below the robot's step height, so never an obstacle); then the items the room type must have, biggest first, against
walls or near the centre; then curtains at the sides of the room's windows; then optional items.
"""
from __future__ import annotations

import functools
import math
from typing import Any, Callable

import numpy as np
from scipy.ndimage import distance_transform_edt, label

from mjav.scenes.furniture import beds, decor, kitchen, seating, storage, tables
from mjav.scenes.furniture.primitives import Item, footprint, parts_top, picture, place_parts, rot, tint

def _measured(build: Callable[..., Item]) -> Callable[..., Item]:
    """``build`` with the item's height raised to the top of its parts (clutter stands on the top)."""
    @functools.wraps(build)
    def wrapped(rng, *args) -> Item:
        item = build(rng, *args)
        return item._replace(h=max(item.h, parts_top(item.parts)))

    return wrapped


BUILDERS: dict[str, Callable[..., Item]] = {
    f.__name__: _measured(f) for f in (seating.sofa, seating.armchair, tables.coffee_table, tables.dining_set, tables.meeting_set,
                            storage.tv_stand, storage.shelf, storage.console, storage.wardrobe, storage.cabinet,
                            storage.coat_rack, beds.bed, beds.nightstand, tables.desk_unit, kitchen.counter,
                            kitchen.fridge, kitchen.toilet, kitchen.sink, kitchen.bath, kitchen.towel_rail,
                            decor.plant, decor.floor_lamp, decor.acoustic_panel, picture)
}

#: What each room type gets, biggest first: (builder, placement "wall"|"centre", min count, max count).
ROOM_PLANS: dict[str, list[tuple[str, str, int, int]]] = {
    "living_room": [("sofa", "wall", 1, 1), ("tv_stand", "wall", 1, 1), ("shelf", "wall", 1, 2),
                    ("dining_set", "centre", 0, 1), ("coffee_table", "centre", 1, 1), ("armchair", "wall", 1, 2),
                    ("floor_lamp", "wall", 1, 1), ("plant", "wall", 1, 2), ("picture", "wall", 1, 2)],
    "kitchen": [("counter", "wall", 1, 1), ("fridge", "wall", 1, 1), ("dining_set", "centre", 0, 1),
                ("shelf", "wall", 0, 1), ("plant", "wall", 0, 1), ("picture", "wall", 0, 1)],
    "bedroom": [("bed", "wall", 1, 1), ("wardrobe", "wall", 1, 1), ("nightstand", "wall", 1, 2),
                ("desk_unit", "wall", 0, 1), ("armchair", "wall", 0, 1), ("shelf", "wall", 0, 1),
                ("floor_lamp", "wall", 0, 1), ("plant", "wall", 0, 1), ("picture", "wall", 1, 2)],
    "bathroom": [("bath", "wall", 1, 1), ("toilet", "wall", 1, 1), ("sink", "wall", 1, 1),
                 ("towel_rail", "wall", 2, 2), ("plant", "wall", 0, 1)],
    "corridor": [("coat_rack", "wall", 1, 2), ("console", "wall", 0, 1), ("shelf", "wall", 0, 1),
                 ("plant", "wall", 0, 2), ("picture", "wall", 1, 2)],
    "office": [("desk_unit", "wall", 3, 8), ("meeting_set", "centre", 0, 1), ("desk_unit", "centre", 0, 3),
               ("cabinet", "wall", 1, 3), ("shelf", "wall", 0, 2), ("acoustic_panel", "wall", 2, 4), ("plant", "wall", 1, 3),
               ("picture", "wall", 0, 2)],
    "meeting_room": [("meeting_set", "centre", 1, 1), ("tv_stand", "wall", 0, 1), ("cabinet", "wall", 0, 1),
                     ("shelf", "wall", 0, 1), ("acoustic_panel", "wall", 2, 4), ("plant", "wall", 0, 2),
                     ("picture", "wall", 0, 2)],
}
#: Probability of a rug in the middle of the room (a kitchen's lies under its dining table). A corridor's
#: is a runner along its length instead.
RUG_ROOMS = {"living_room": 1.0, "bedroom": 0.9, "office": 0.7, "meeting_room": 1.0, "corridor": 1.0, "bathroom": 1.0,
             "kitchen": 0.5}

RES = 0.05  # navigability grid cell (m)
PATH_HALF = 0.4  # furniture must leave a 0.8 m wide free path joining the doors
DOOR_KEEP = 0.9  # furniture-free depth in front of each door (the brief asks >= 0.6 m)
GAP = 0.03  # between a wall face and an item's back (clears window panes and frames)
CURTAIN_W = 0.35  # one gathered curtain panel beside each side of a window
SHORT_CURTAIN_Z = 1.0  # lower hem of a curtain hung above a low item under the window
UPPER_CABINET_Z = 1.44  # parts of a counter from here up (wall cabinets, hood) are left out under a window


def _navigable(occ: np.ndarray, door_cells: list[tuple[int, int]]) -> bool:
    """True when cells at least PATH_HALF from any obstacle form one main region reaching every door."""
    dist = distance_transform_edt(np.pad(~occ, 1))[1:-1, 1:-1] * RES  # the pad is the room's walls
    ok = dist >= PATH_HALF + RES / 2
    lab, _ = label(ok)
    ids = {int(lab[c]) for c in door_cells}
    if 0 in ids or len(ids) != 1:
        return False
    return bool((lab == ids.pop()).sum() >= 0.85 * ok.sum())


def _overlaps(a, b, pad: float = 0.0) -> bool:
    return a[0] < b[2] + pad and b[0] < a[2] + pad and a[1] < b[3] + pad and b[1] < a[3] + pad


class _Room:
    """The occupancy state of one room being furnished."""

    def __init__(self, room: dict, doors: list[dict]) -> None:
        x0, y0, x1, y1 = room["rect"]
        self.room = room
        self.inner = (x0 + 0.05, y0 + 0.05, x1 - 0.05, y1 - 0.05)  # inner wall faces
        ix0, iy0, ix1, iy1 = self.inner
        self.occ = np.zeros((round((iy1 - iy0) / RES), round((ix1 - ix0) / RES)), bool)
        self.keep, self.door_cells, self.placed, self.records = [], [], [], []
        self.windows: list[dict] = []
        ny, nx = self.occ.shape
        for d in doors:
            (cx, cy), w = d["center"], d["width"] / 2 + 0.1
            if d["normal"] == "x":
                inside = 1 if abs(cx - x0) < 1e-6 else -1
                face = ix0 if inside > 0 else ix1
                self.keep.append((min(face, face + inside * DOOR_KEEP), cy - w, max(face, face + inside * DOOR_KEEP), cy + w))
                px, py = face + inside * 0.45, cy
            else:
                inside = 1 if abs(cy - y0) < 1e-6 else -1
                face = iy0 if inside > 0 else iy1
                self.keep.append((cx - w, min(face, face + inside * DOOR_KEEP), cx + w, max(face, face + inside * DOOR_KEEP)))
                px, py = cx, face + inside * 0.45
            self.door_cells.append((min(ny - 1, int((py - iy0) / RES)), min(nx - 1, int((px - ix0) / RES))))

    def try_place(self, item: Item, k: int, tx: float, ty: float, mb: Any) -> bool:
        """Place ``item`` rotated by k * 90° at (tx, ty) if it fits; add its parts to ``mb``."""
        ix0, iy0, ix1, iy1 = self.inner
        rect = footprint(item.w, item.d, k, tx, ty)
        if (rect[0] < ix0 - 1e-6 or rect[1] < iy0 - 1e-6 or rect[2] > ix1 + 1e-6 or rect[3] > iy1 + 1e-6
                or any(_overlaps(rect, p, 0.02) for p in self.placed) or any(_overlaps(rect, z) for z in self.keep)):
            return False
        trial = self.occ.copy()
        trial[max(0, math.floor((rect[1] - iy0) / RES)):math.ceil((rect[3] - iy0) / RES),
              max(0, math.floor((rect[0] - ix0) / RES)):math.ceil((rect[2] - ix0) / RES)] = True
        if not _navigable(trial, self.door_cells):
            return False
        self.occ = trial
        self.placed.append(rect)
        mb.parts(place_parts(item.parts, k, tx, ty))
        self.records.append({"kind": item.kind, "room": self.room["id"], "rect": [round(v, 4) for v in rect],
                             "height": round(float(item.h), 4)})
        return True


def _curtains(rng, state: _Room, windows: list[dict], mb: Any, ceiling: float) -> None:
    """Two gathered curtain panels beside every window of the room, hanging from above it to the floor."""
    ix0, iy0, ix1, iy1 = state.inner
    color = tint(rng, "curtain")
    for win in windows:
        lo, hi = win["lo"], win["hi"]
        top = min(ceiling - 0.1, hi[2] + 0.15)
        along_x = (hi[0] - lo[0]) > (hi[1] - lo[1])  # the pane spans x: a wall facing +-y
        a0, a1 = (lo[0], hi[0]) if along_x else (lo[1], hi[1])
        lo_u, hi_u = (ix0, ix1) if along_x else (iy0, iy1)
        for u in (a0 - CURTAIN_W / 2 + 0.05, a1 + CURTAIN_W / 2 - 0.05):
            u = float(np.clip(u, lo_u + CURTAIN_W / 2 + 0.01, hi_u - CURTAIN_W / 2 - 0.01))  # near a corner: over the pane
            item = decor.curtain(rng, CURTAIN_W, top, color)
            if along_x:
                south = abs(lo[1] - iy0) < 0.1
                k, tx, ty = (0, u, iy0 + GAP) if south else (2, u, iy1 - GAP)
            else:
                west = abs(lo[0] - ix0) < 0.1
                k, tx, ty = (3, ix0 + GAP, u) if west else (1, ix1 - GAP, u)
            if not state.try_place(item, k, tx, ty, mb):
                _short_curtain(rng, state, k, tx, ty, top, color, mb)


def _short_curtain(rng, state: _Room, k: int, tx: float, ty: float, top: float, color, mb: Any) -> None:
    """A curtain ending at SHORT_CURTAIN_Z, hung where a low item (a sofa, a counter) stands under the
    window; skipped when a taller item is there or a door's clear zone would be entered."""
    rect = footprint(CURTAIN_W, 0.1, k, tx, ty)
    ix0, iy0, ix1, iy1 = state.inner
    if (rect[0] < ix0 - 1e-6 or rect[1] < iy0 - 1e-6 or rect[2] > ix1 + 1e-6 or rect[3] > iy1 + 1e-6
            or any(_overlaps(rect, z) for z in state.keep)):
        return
    below = [r for p, r in zip(state.placed, state.records) if _overlaps(rect, p, 0.02)]
    if not below or any(r["height"] > SHORT_CURTAIN_Z - 0.05 for r in below):
        return
    item = decor.curtain(rng, CURTAIN_W, top - SHORT_CURTAIN_Z, color)
    mb.parts(place_parts(item.parts, k, tx, ty, SHORT_CURTAIN_Z))


def furnish_room(rng: np.random.Generator, room: dict, doors: list[dict], mb: Any, ceiling: float,
                 windows: list[dict] | None = None, tries: int = 30) -> list[dict]:
    """Place a rug, the room type's furniture and curtains without overlaps, door blockage or cutting
    the free floor. Adds the parts to ``mb`` (a MeshBuilder) and returns furniture records
    ``{kind, room, rect, height}`` (the rug, flat on the floor, is not one)."""
    state = _Room(room, doors)
    state.windows = list(windows or [])
    ix0, iy0, ix1, iy1 = state.inner
    if rng.random() < RUG_ROOMS.get(room["type"], 0.0):
        cx, cy = (ix0 + ix1) / 2, (iy0 + iy1) / 2
        if room["type"] == "corridor":  # a runner the length of the hall, 0.3 m short of its ends
            along_x = (ix1 - ix0) >= (iy1 - iy0)
            long_half, short = ((ix1 - ix0) if along_x else (iy1 - iy0)) / 2 - 0.3, min(ix1 - ix0, iy1 - iy0)
            half_w = min(0.45, short / 2 - 0.2)
            hw, hh = (long_half, half_w) if along_x else (half_w, long_half)
            mb.parts(decor.rug_parts(rng, cx - hw, cy - hh, cx + hw, cy + hh))
        else:
            mx, my = min(0.8, 0.2 * (ix1 - ix0)), min(0.8, 0.2 * (iy1 - iy0))
            big = room["type"] in ("living_room", "bedroom")  # a 240 x 340 cm rug where the room allows
            hw, hh = min(1.7 if big else 1.5, (ix1 - ix0) / 2 - mx), min(1.2 if big else 1.1, (iy1 - iy0) / 2 - my)
            mb.parts(decor.rug_parts(rng, cx - hw, cy - hh, cx + hw, cy + hh))
    plan = ROOM_PLANS[room["type"]]
    extra = [int(rng.integers(lo, hi + 1)) - lo for _, _, lo, hi in plan]
    # the items a room must have first (a bedroom's bed before its curtains), then curtains, then the rest
    for (kind, mode, lo, _), n in zip(plan, [lo for _, _, lo, _ in plan]):
        for _ in range(n):
            _place(rng, state, kind, mode, mb, ceiling, tries * 3)
    _curtains(rng, state, windows or [], mb, ceiling)
    for (kind, mode, _, _), n in zip(plan, extra):
        for _ in range(n):
            _place(rng, state, kind, mode, mb, ceiling, tries)
    return state.records


def _place(rng, state: _Room, kind: str, mode: str, mb: Any, ceiling: float, tries: int) -> bool:
    """Up to ``tries`` random placements of a ``kind`` against a wall or near the centre."""
    ix0, iy0, ix1, iy1 = state.inner
    sides = {"S": (0, ix1 - ix0), "N": (2, ix1 - ix0), "W": (3, iy1 - iy0), "E": (1, iy1 - iy0)}
    for attempt in range(tries):
        if attempt % 10 == 0:  # a fresh draw every few tries: a smaller variant may fit
            args = (max(ix1 - ix0, iy1 - iy0) - 1.0,) if kind == "counter" else ()  # counters fit the room
            item = BUILDERS[kind](rng, *args)
        if item.h > ceiling - 0.1:
            continue
        if mode == "wall":
            side = "SNWE"[int(rng.integers(4))]
            k, length = sides[side]
            if item.w > length - 0.02:
                continue
            u = rng.uniform(item.w / 2 + 0.01, length - item.w / 2 - 0.01)
            tx, ty = {"S": (ix0 + u, iy0 + GAP), "N": (ix1 - u, iy1 - GAP),
                      "W": (ix0 + GAP, iy1 - u), "E": (ix1 - GAP, iy0 + u)}[side]
        else:
            k = int(rng.integers(2))
            cx = (ix0 + ix1) / 2 + rng.normal(0.0, 0.15) * (ix1 - ix0)
            cy = (iy0 + iy1) / 2 + rng.normal(0.0, 0.15) * (iy1 - iy0)
            ox, oy = rot(k, 0.0, item.d / 2)
            tx, ty = cx - ox, cy - oy
        placed = item
        if kind == "counter" and _covers_window(state, footprint(item.w, item.d, k, tx, ty)):
            # no wall cabinets or hood in front of a window: the run keeps its worktop and splashback
            low = [p for p in item.parts if _bottom(p) < UPPER_CABINET_Z]
            placed = item._replace(parts=low, h=parts_top(low))
        if state.try_place(placed, k, tx, ty, mb):
            return True
    return False


def _bottom(part) -> float:
    return part.lo[2] if hasattr(part, "lo") else part.z0 if hasattr(part, "z0") else float(part.vertices[:, 2].min())


def _covers_window(state: _Room, rect) -> bool:
    """Whether a wall item's footprint touches the wall strip in front of one of the room's windows."""
    for w in state.windows:
        lo, hi = w["lo"], w["hi"]
        win = (lo[0] - 0.1, lo[1] - 0.1, hi[0] + 0.1, hi[1] + 0.1)  # the pane grown to reach the item's back
        if _overlaps(rect, win):
            return True
    return False
