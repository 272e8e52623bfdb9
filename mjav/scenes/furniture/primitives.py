"""Parts of procedural furniture: boxes, cylinders and free-form meshes in an item's local frame.

Every item is built in a local frame: footprint ``x in [-w/2, w/2]``, ``y in [0, d]``, back at
``y = 0`` (the wall side), front towards ``+y``, floor at ``z = 0``. Placement rotates an item by
a multiple of 90 degrees about z, so boxes stay axis-aligned and footprints stay rectangles.
Besides boxes and cylinders there are :class:`Mesh` parts (rounded cushions, lamp shades, leaves,
folded curtains): the shapes that give a depth frame the structure of a real room.
"""
from __future__ import annotations

from functools import lru_cache
from typing import NamedTuple

import numpy as np
import trimesh

from mjav.scenes.materials import DEFAULT_COLORS


class Box(NamedTuple):
    """An axis-aligned box from corner ``lo`` to ``hi``."""

    lo: tuple[float, float, float]
    hi: tuple[float, float, float]
    material: str
    color: np.ndarray


class Cyl(NamedTuple):
    """A vertical cylinder (or, with ``r_top``, a frustum) of ``sections`` sides."""

    cx: float
    cy: float
    r: float
    z0: float
    z1: float
    material: str
    color: np.ndarray
    sections: int = 16
    r_top: float | None = None


class Mesh(NamedTuple):
    """A free-form closed triangle mesh (vertices in the item frame)."""

    vertices: np.ndarray  # (V, 3)
    faces: np.ndarray  # (F, 3)
    material: str
    color: np.ndarray


class Item(NamedTuple):
    """A built piece: its kind, local footprint (w along x, d along y), height and parts."""

    kind: str
    w: float  # local x extent
    d: float  # local y extent
    h: float
    parts: list


# ---------------------------------------------------------------------------------- colours
_PALETTES: dict[str, list[tuple[int, int, int]]] = {
    "fabric": [(96, 112, 140), (140, 62, 60), (72, 112, 82), (182, 172, 150), (62, 62, 72), (150, 120, 90)],
    "leather": [(98, 62, 40), (42, 36, 32), (132, 92, 62)],
    "wood": [(140, 98, 60), (182, 142, 96), (92, 62, 36), (202, 172, 132)],
    "metal": [(165, 168, 172), (60, 62, 66), (200, 200, 196)],
    "curtain": [(200, 190, 170), (120, 130, 150), (150, 80, 70), (90, 110, 90), (220, 215, 205)],
    "rug": [(150, 60, 50), (70, 80, 120), (180, 170, 150), (90, 90, 90), (120, 100, 70)],
}


def tint(rng: np.random.Generator, material: str, base: tuple[int, int, int] | None = None) -> np.ndarray:
    """A per-object colour: a palette (or default) colour of ``material`` with seeded jitter."""
    if base is None:
        palette = _PALETTES.get(material, [DEFAULT_COLORS[material]])
        base = palette[int(rng.integers(len(palette)))]
    c = np.asarray(base, float) * rng.uniform(0.88, 1.1) + rng.integers(-10, 11, 3)
    return np.clip(np.round(c), 0, 255).astype(np.uint8)


def shade(color: np.ndarray, delta: int) -> np.ndarray:
    """``color`` lighter (delta > 0) or darker by ``delta`` per channel."""
    return np.clip(np.asarray(color, int) + delta, 0, 255).astype(np.uint8)


# ---------------------------------------------------------------------------------- transforms
def rot(k: int, x: float, y: float) -> tuple[float, float]:
    """Rotate (x, y) by k * 90° counter-clockwise."""
    for _ in range(k % 4):
        x, y = -y, x
    return x, y


def place_parts(parts: list, k: int, tx: float, ty: float, tz: float = 0.0) -> list:
    """Parts rotated by k * 90° about z and translated by (tx, ty, tz); boxes stay axis-aligned."""
    out = []
    for p in parts:
        if isinstance(p, Box):
            ax, ay = rot(k, p.lo[0], p.lo[1])
            bx, by = rot(k, p.hi[0], p.hi[1])
            lo = (min(ax, bx) + tx, min(ay, by) + ty, p.lo[2] + tz)
            hi = (max(ax, bx) + tx, max(ay, by) + ty, p.hi[2] + tz)
            out.append(Box(lo, hi, p.material, p.color))
        elif isinstance(p, Cyl):
            cx, cy = rot(k, p.cx, p.cy)
            out.append(p._replace(cx=cx + tx, cy=cy + ty, z0=p.z0 + tz, z1=p.z1 + tz))
        else:
            v = np.array(p.vertices, np.float64)
            for _ in range(k % 4):
                v[:, 0], v[:, 1] = -v[:, 1].copy(), v[:, 0].copy()
            out.append(p._replace(vertices=v + (tx, ty, tz)))
    return out


def footprint(w: float, d: float, k: int, tx: float, ty: float) -> tuple[float, float, float, float]:
    """World rectangle (x0, y0, x1, y1) of a local footprint [-w/2, w/2] x [0, d] after placement."""
    (ax, ay), (bx, by) = rot(k, -w / 2, 0.0), rot(k, w / 2, d)
    return (min(ax, bx) + tx, min(ay, by) + ty, max(ax, bx) + tx, max(ay, by) + ty)


def parts_top(parts: list) -> float:
    """The highest z any part reaches."""
    top = 0.0
    for p in parts:
        top = max(top, p.hi[2] if isinstance(p, Box) else p.z1 if isinstance(p, Cyl) else float(np.max(p.vertices[:, 2])))
    return top


# ---------------------------------------------------------------------------------- shapes
@lru_cache(maxsize=8)
def _unit_sphere(nu: int, nv: int) -> tuple[np.ndarray, np.ndarray]:
    s = trimesh.creation.uv_sphere(radius=1.0, count=[nu, nv])
    return np.asarray(s.vertices), np.asarray(s.faces)


def rounded_box(lo, hi, radius: float, material: str, color, res: int = 8) -> Mesh:
    """A box with rounded edges (a cushion, mattress or arm): the Minkowski sum of a box and a sphere.

    ``res`` x ``res`` sphere samples; 8 gives 192 triangles (the scene mesh keeps them; the MJCF
    build decimates the rendered copy to its triangle budget)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    r = min(radius, *(0.5 * (hi - lo) - 1e-4))
    v, f = _unit_sphere(res, res)
    c, half = (lo + hi) / 2, (hi - lo) / 2 - r
    return Mesh(c + np.sign(np.round(v, 9)) * half + r * v, f, material, color)


def ellipsoid(center, radii, material: str, color, res: int = 6) -> Mesh:
    """An axis-aligned ellipsoid (pillows, fruit, leaves, foliage clumps)."""
    v, f = _unit_sphere(res, res)
    return Mesh(np.asarray(center, float) + v * np.asarray(radii, float), f, material, color)


def leaf(base, angle: float, tilt: float, length: float, width: float, material: str, color) -> Mesh:
    """A thin leaf from ``base`` pointing at azimuth ``angle``, raised by ``tilt``: a flat octahedron
    (8 triangles; at 128 x 128 a leaf covers a few pixels, so a rounder shape would only cost time)."""
    v = np.array([[0.0, 0.0, 0.0], [length, 0.0, 0.0], [0.45 * length, width / 2, 0.0],
                  [0.45 * length, -width / 2, 0.0], [0.45 * length, 0.0, 0.006], [0.45 * length, 0.0, -0.006]])
    f = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [0, 5, 2], [2, 5, 1], [1, 5, 3], [3, 5, 0]])
    ct, st, ca, sa = np.cos(tilt), np.sin(tilt), np.cos(angle), np.sin(angle)
    x, z = v[:, 0] * ct - v[:, 2] * st, v[:, 0] * st + v[:, 2] * ct
    out = np.stack([x * ca - v[:, 1] * sa, x * sa + v[:, 1] * ca, z], 1) + np.asarray(base, float)
    return Mesh(out, f, material, color)


def folded_sheet(x0: float, x1: float, y: float, z0: float, z1: float, folds: int, depth: float,
                 material: str, color, thickness: float = 0.01) -> Mesh:
    """A hanging sheet (a curtain) folded in a zigzag along x at distance ``y`` to ``y + depth``.

    Closed (a front and a back surface ``thickness`` apart, joined at the edges), so rays and the
    renderer see it from both sides."""
    xs = np.linspace(x0, x1, 2 * folds + 1)
    ys = y + np.where(np.arange(len(xs)) % 2 == 1, depth - thickness, 0.0)
    n = len(xs)
    front = [(x, yy + thickness, z) for z in (z0, z1) for x, yy in zip(xs, ys)]
    back = [(x, yy, z) for z in (z0, z1) for x, yy in zip(xs, ys)]
    v = np.array(front + back, float)
    faces = []
    for i in range(n - 1):  # front (faces +y), back (faces -y)
        a, b, c, d = i, i + 1, n + i + 1, n + i
        faces += [(a, b, c), (a, c, d)]
        a, b, c, d = 2 * n + i, 2 * n + i + 1, 3 * n + i + 1, 3 * n + i
        faces += [(a, c, b), (a, d, c)]
    for s in range(n - 1):  # bottom and top rims
        faces += [(s, 2 * n + s, 2 * n + s + 1), (s, 2 * n + s + 1, s + 1)]
        faces += [(n + s, n + s + 1, 3 * n + s + 1), (n + s, 3 * n + s + 1, 3 * n + s)]
    for e in (0, n - 1):  # side edges
        faces += [(e, n + e, 3 * n + e), (e, 3 * n + e, 2 * n + e)]
    return Mesh(v, np.array(faces, np.int64), material, color)


def legs(x0: float, x1: float, y0: float, y1: float, z1: float, material: str, color, size: float = 0.04,
         round_legs: bool = False, inset: float = 0.03) -> list:
    """Four legs under a rectangle, inset from its corners (square, or round with 8 sides)."""
    out = []
    for sx in (x0 + inset, x1 - inset - size):
        for sy in (y0 + inset, y1 - inset - size):
            if round_legs:
                out.append(Cyl(sx + size / 2, sy + size / 2, size / 2, 0.0, z1, material, color, sections=8))
            else:
                out.append(Box((sx, sy, 0.0), (sx + size, sy + size, z1), material, color))
    return out


def picture(rng) -> Item:
    """A framed picture hung on a wall (2 cm deep, 1.2-1.9 m up: above sideboards and beds)."""
    w = rng.uniform(0.4, 1.0)
    z0 = rng.uniform(1.2, 1.45)
    z1 = z0 + rng.uniform(0.35, 0.6)
    frame, art = tint(rng, "wood"), tint(rng, "fabric")
    parts = [Box((-w / 2, 0.0, z0), (w / 2, 0.02, z1), "wood", frame),
             Box((-w / 2 + 0.04, 0.02, z0 + 0.04), (w / 2 - 0.04, 0.025, z1 - 0.04), "fabric", art)]
    return Item("picture", w, 0.025, z1, parts)
