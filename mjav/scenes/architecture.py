"""The built shell of a procedural apartment: the mesh builder, walls with framed doorways, windows.

Walls are 0.1 m boxes centred on room boundaries with door openings; each doorway gets a wooden
casing on both wall faces and a lining inside the opening (the lining is in the door's width, so
the clear opening the planner reserved stays as wide as it was). Windows are glass panes just off
the exterior wall face with a frame, a mullion and a sill, all within the furniture gap (3 cm).
"""
from __future__ import annotations

from functools import lru_cache
from typing import Any

import numpy as np
import trimesh

from mjav.scenes.furniture import Box, Cyl, Mesh, tint
from mjav.scenes.materials import material_index
from mjav.scenes.scene import box_mesh

Rect = tuple[float, float, float, float]
HALF = 0.05  # half the wall thickness (walls are 0.1 m, centred on room boundaries)
CASING = 0.07  # width of a door casing on the wall face
CASING_PROUD = 0.015  # how far a casing stands off the wall face


def _r4(values) -> list[float]:
    return [round(float(v), 4) for v in values]


@lru_cache(maxsize=1)
def _unit_box() -> tuple[np.ndarray, np.ndarray]:
    v, f = box_mesh([0.0, 0.0, 0.0], [1.0, 1.0, 1.0])
    return v.astype(np.float64), f


@lru_cache(maxsize=16)
def _unit_cylinder(sections: int) -> tuple[np.ndarray, np.ndarray]:
    c = trimesh.creation.cylinder(radius=1.0, height=1.0, sections=sections)
    return np.asarray(c.vertices), np.asarray(c.faces)


class MeshBuilder:
    """Accumulates boxes, cylinders, free-form meshes and quads with per-face materials and colours."""

    def __init__(self) -> None:
        self._chunks: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
        self._n = 0

    def _add(self, v: np.ndarray, f: np.ndarray, material: str, colors: np.ndarray) -> None:
        self._chunks.append((np.asarray(v, np.float32), np.asarray(f, np.int32) + self._n,
                             np.full(len(f), material_index(material), np.int16),
                             np.broadcast_to(np.asarray(colors, np.uint8), (len(f), 3))))
        self._n += len(v)

    def box(self, lo, hi, material: str, color, side_colors: tuple[int, np.ndarray, np.ndarray] | None = None) -> None:
        """A closed box; ``side_colors=(axis, neg, pos)`` paints faces by the sign of their normal on ``axis``."""
        u, f = _unit_box()  # scaled, not rebuilt: a trimesh box costs ~1 ms, thousands per scene
        lo = np.asarray(lo, np.float64)
        v = lo + u * (np.asarray(hi, np.float64) - lo)
        colors = np.tile(np.asarray(color, np.uint8), (len(f), 1))
        if side_colors is not None:
            axis, neg, pos = side_colors
            n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])[:, axis]
            colors[n < -1e-9], colors[n > 1e-9] = neg, pos
        self._add(v, f, material, colors)

    def cylinder(self, p: Cyl) -> None:
        """A vertical cylinder, or a frustum when ``p.r_top`` is set."""
        v, f = _unit_cylinder(int(p.sections))
        top = p.r if p.r_top is None else p.r_top
        r = np.where(v[:, 2] > 0, top, p.r)[:, None]
        xyz = np.c_[v[:, :2] * r + (p.cx, p.cy), v[:, 2] * (p.z1 - p.z0) + (p.z0 + p.z1) / 2]
        self._add(xyz, f, p.material, p.color)

    def quad(self, x0: float, y0: float, x1: float, y1: float, z: float, up: bool, material: str, color) -> None:
        """A horizontal rectangle facing up (floor) or down (ceiling)."""
        v = np.array([[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z]])
        f = np.array([[0, 1, 2], [0, 2, 3]]) if up else np.array([[0, 2, 1], [0, 3, 2]])
        self._add(v, f, material, color)

    def parts(self, parts: list) -> None:
        """Add furniture parts (:class:`Box`, :class:`Cyl`, :class:`Mesh`)."""
        for p in parts:
            if isinstance(p, Box):
                self.box(p.lo, p.hi, p.material, p.color)
            elif isinstance(p, Cyl):
                self.cylinder(p)
            elif isinstance(p, Mesh):
                self._add(p.vertices, p.faces, p.material, p.color)
            else:
                raise TypeError(f"MeshBuilder.parts: unknown part type {type(p).__name__}")

    def arrays(self, floor: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Concatenated (vertices, faces, face_materials, face_colors).

        With ``floor``, faces lying on the floor plane and facing down (the undersides of things
        standing on it) are dropped: nothing can see them, and every triangle costs render time."""
        v, f, m, c = (np.concatenate(parts) for parts in zip(*self._chunks))
        if floor is not None:
            tri = v[f].astype(np.float64)
            nz = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])[:, 2]
            hidden = (np.abs(tri[:, :, 2] - floor).max(1) < 1e-4) & (nz < 0)
            f, m, c = f[~hidden], m[~hidden], c[~hidden]
        return v, f, m, c


def shared_wall(a: Rect, b: Rect) -> tuple[str, float, float, float] | None:
    """(normal axis, wall coordinate, overlap start, overlap end) of two touching rooms, or None."""
    for normal, (i0, i1, j0, j1) in (("x", (0, 2, 1, 3)), ("y", (1, 3, 0, 2))):
        for s, t in ((a, b), (b, a)):
            if abs(s[i1] - t[i0]) < 1e-6:
                lo, hi = max(s[j0], t[j0]), min(s[j1], t[j1])
                if hi - lo > 1e-6:
                    return normal, s[i1], lo, hi
    return None


def _door_frame(mb: MeshBuilder, door: dict, color) -> None:
    """Casings (two jambs and a head on both wall faces) around a door opening."""
    axis = 0 if door["normal"] == "x" else 1
    coord, mid = door["center"][axis], door["center"][1 - axis]
    w, top = door["width"] / 2, door["top"]
    for sign in (-1, 1):
        n0, n1 = sorted((coord + sign * HALF, coord + sign * (HALF + CASING_PROUD)))
        for s0, s1, z0, z1 in ((mid - w - CASING, mid - w, 0.0, top + CASING), (mid + w, mid + w + CASING, 0.0, top + CASING),
                               (mid - w, mid + w, top, top + CASING)):
            lo, hi = [n0, s0, z0], [n1, s1, z1]
            if axis == 1:
                lo[:2], hi[:2] = [s0, n0], [s1, n1]
            mb.box(lo, hi, "wood", color)
    # the lining over the lintel's underside (the opening's sides are the wall ends themselves)
    lo, hi = [coord - HALF, mid - w, top - 0.01], [coord + HALF, mid + w, top]
    if axis == 1:
        lo[:2], hi[:2] = [mid - w, coord - HALF], [mid + w, coord + HALF]
    mb.box(lo, hi, "wood", color)


def walls(rng, layout: Any, mb: MeshBuilder, paints: list[np.ndarray]) -> list[list[list[float]]]:
    """Wall boxes (with framed door openings) on every room boundary; returns their [lo, hi] corners."""
    rects = [tuple(r["rect"]) for r in layout.rooms]
    outside = tint(rng, "plaster", (200, 196, 188))
    h, x0, y0, x1, y1 = layout.ceiling_height, *layout.outer
    door_at = {tuple(d["rooms"]): d for d in layout.doors}
    segments = []  # (normal, coord, lo, hi, colour on the low side, colour on the high side, door)
    for i, a in enumerate(rects):
        for j in range(i + 1, len(rects)):
            wall = shared_wall(a, rects[j])
            if wall is not None:
                low, high = (i, j) if (a[0] if wall[0] == "x" else a[1]) < wall[1] else (j, i)
                segments.append((*wall, paints[low], paints[high], door_at.get((i, j))))
        for normal, coord, lo, hi, inside_high in (("x", a[0], a[1], a[3], True), ("x", a[2], a[1], a[3], False),
                                                   ("y", a[1], a[0], a[2], True), ("y", a[3], a[0], a[2], False)):
            if coord in ((x0, x1) if normal == "x" else (y0, y1)):
                c = (outside, paints[i]) if inside_high else (paints[i], outside)
                segments.append((normal, coord, lo, hi, *c, None))
    boxes = []
    frame_color = tint(rng, "wood", (236, 232, 222))
    for normal, coord, lo, hi, c_lo, c_hi, door in segments:
        if door is None:
            spans = [(lo - HALF, hi + HALF, 0.0)]
        else:
            mid, w = door["center"][1 if normal == "x" else 0], door["width"] / 2
            spans = [(lo - HALF, mid - w, 0.0), (mid - w, mid + w, door["top"]), (mid + w, hi + HALF, 0.0)]
            _door_frame(mb, door, frame_color)
        axis = 0 if normal == "x" else 1
        for s0, s1, z0 in spans:
            lo3, hi3 = [coord - HALF, s0, z0], [coord + HALF, s1, h]
            if axis == 1:
                lo3[:2], hi3[:2] = [s0, coord - HALF], [s1, coord + HALF]
            mb.box(lo3, hi3, "plaster", c_lo, side_colors=(axis, c_lo, c_hi))
            boxes.append([_r4(lo3), _r4(hi3)])
    return boxes


def windows(rng, layout: Any, mb: MeshBuilder) -> None:
    """Framed glass panes just inside exterior walls of living spaces (never in bathrooms or corridors)."""
    x0, y0, x1, y1 = layout.outer
    top = min(2.1, layout.ceiling_height - 0.2)
    for room in layout.rooms:
        if room["type"] in ("bathroom", "corridor"):
            continue
        a = room["rect"]
        frame = tint(rng, "wood", (240, 240, 236))
        for normal, coord, lo, hi, sign in (("x", a[0], a[1], a[3], 1), ("x", a[2], a[1], a[3], -1),
                                            ("y", a[1], a[0], a[2], 1), ("y", a[3], a[0], a[2], -1)):
            if coord not in ((x0, x1) if normal == "x" else (y0, y1)) or hi - lo < 1.6 or rng.random() > 0.6:
                continue
            w = min(rng.uniform(1.0, 1.8), hi - lo - 0.6)
            c = rng.uniform(lo + 0.3 + w / 2, hi - 0.3 - w / 2)
            face = coord + sign * (HALF + 0.003)  # a hair off the wall face: no coplanar flicker
            n0, n1 = sorted((face, face + sign * 0.02))
            f0, f1 = sorted((face, face + sign * 0.026))  # frame and sill stand 6 mm proud of the pane

            def put(u0, u1, z0, z1, material, color, m0=n0, m1=n1):
                lo3, hi3 = [m0, u0, z0], [m1, u1, z1]
                if normal == "y":
                    lo3[:2], hi3[:2] = lo3[1::-1], hi3[1::-1]
                mb.box(lo3, hi3, material, color)
                return lo3, hi3

            lo3, hi3 = put(c - w / 2, c + w / 2, 0.9, top, "glass", tint(rng, "glass"))
            t = 0.05
            for u0, u1, z0, z1 in ((c - w / 2 - t, c - w / 2, 0.9 - t, top + t), (c + w / 2, c + w / 2 + t, 0.9 - t, top + t),
                                   (c - w / 2, c + w / 2, top, top + t), (c - t / 2, c + t / 2, 0.9, top),
                                   (c - w / 2, c + w / 2, 0.9 + 0.62 * (top - 0.9), 0.9 + 0.62 * (top - 0.9) + 0.04)):
                put(u0, u1, z0, z1, "wood", frame, f0, f1)
            put(c - w / 2 - 0.1, c + w / 2 + 0.1, 0.9 - t - 0.03, 0.9 - t, "wood", frame, f0, f1)  # sill
            layout.windows.append({"room": room["id"], "lo": _r4(lo3), "hi": _r4(hi3)})
