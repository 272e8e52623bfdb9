"""Decor and clutter: books, cups, bowls, vases, lamps, plants, rugs, curtains, pictures.

Clutter helpers return parts standing on a surface at height ``z`` inside a local rectangle, so
any item with a top (table, shelf board, counter, nightstand) can be dressed with them.
"""
from __future__ import annotations

import numpy as np

from mjav.scenes.furniture.primitives import Box, Cyl, Item, ellipsoid, folded_sheet, leaf, shade, tint

_BOOK_COLOURS = [(150, 40, 40), (40, 70, 130), (200, 180, 120), (40, 100, 60), (220, 220, 210), (90, 50, 90),
                 (30, 30, 30), (200, 110, 40)]


def book_row(rng, x0: float, x1: float, y0: float, y1: float, z: float, max_h: float) -> list:
    """Books standing side by side from x0 towards x1 (with gaps and a leaning or lying stack)."""
    parts, x = [], x0 + rng.uniform(0.0, 0.06)
    depth = y1 - y0
    while x < x1 - 0.03:
        if rng.random() < 0.12:  # a gap, or a small horizontal stack
            if rng.random() < 0.5 and x + 0.25 < x1:
                zz = z
                for _ in range(int(rng.integers(2, 5))):
                    t = rng.uniform(0.02, 0.05)
                    c = tint(rng, "wood", _BOOK_COLOURS[int(rng.integers(len(_BOOK_COLOURS)))])
                    parts.append(Box((x, y0, zz), (x + rng.uniform(0.16, 0.24), y0 + depth * 0.9, zz + t), "wood", c))
                    zz += t
                x += 0.27
            else:
                x += rng.uniform(0.05, 0.2)
            continue
        t = rng.uniform(0.018, 0.05)
        h = min(max_h, rng.uniform(0.16, 0.3))
        c = tint(rng, "wood", _BOOK_COLOURS[int(rng.integers(len(_BOOK_COLOURS)))])
        parts.append(Box((x, y0, z), (x + t, y0 + depth * rng.uniform(0.7, 0.95), z + h), "wood", c))
        x += t + 0.002
    return parts


def cup(rng, x: float, y: float, z: float) -> list:
    """A mug with a handle standing at ``(x, y)`` on a surface at height ``z``."""
    c = tint(rng, "tile", [(236, 236, 232), (190, 60, 50), (60, 90, 150)][int(rng.integers(3))])
    r = rng.uniform(0.035, 0.045)
    return [Cyl(x, y, r, z, z + rng.uniform(0.08, 0.11), "tile", c, sections=12),
            Box((x + r, y - 0.005, z + 0.02), (x + r + 0.025, y + 0.005, z + 0.07), "tile", c)]


def bowl(rng, x: float, y: float, z: float) -> list:
    """A flared bowl at ``(x, y, z)``, with up to three fruit in it."""
    c = tint(rng, "tile", [(236, 236, 232), (120, 160, 190), (180, 120, 80)][int(rng.integers(3))])
    r = rng.uniform(0.08, 0.14)
    parts = [Cyl(x, y, r * 0.55, z, z + 0.08, "tile", c, sections=16, r_top=r)]
    for _ in range(int(rng.integers(0, 4))):  # fruit
        fx, fy = x + rng.uniform(-0.4, 0.4) * r, y + rng.uniform(-0.4, 0.4) * r
        parts.append(ellipsoid((fx, fy, z + 0.09), (0.035, 0.035, 0.035), "plant",
                               tint(rng, "plant", [(200, 60, 40), (230, 180, 40), (110, 160, 50)][int(rng.integers(3))])))
    return parts


def vase(rng, x: float, y: float, z: float) -> list:
    """A two-part vase at ``(x, y, z)``, half the time with flowers."""
    c = tint(rng, "tile", [(60, 90, 120), (200, 190, 170), (150, 70, 50), (40, 40, 40)][int(rng.integers(4))])
    r, h = rng.uniform(0.04, 0.08), rng.uniform(0.15, 0.32)
    parts = [Cyl(x, y, r, z, z + 0.6 * h, "tile", c, sections=12, r_top=r * 1.2),
             Cyl(x, y, r * 1.2, z + 0.6 * h, z + h, "tile", c, sections=12, r_top=r * 0.5)]
    if rng.random() < 0.5:  # a few stems with flowers
        green = tint(rng, "plant")
        for _ in range(3):
            a = rng.uniform(0, 2 * np.pi)
            parts.append(leaf((x, y, z + h), a, rng.uniform(0.9, 1.3), rng.uniform(0.15, 0.25), 0.02, "plant", green))
    return parts


def picture(rng, x0: float, x1: float, z0: float, z1: float, y: float = 0.0) -> list:
    """A framed picture on the wall at y (thickness 2 cm towards +y)."""
    frame = tint(rng, "wood")
    art = tint(rng, "fabric")
    return [Box((x0, y, z0), (x1, y + 0.02, z1), "wood", frame),
            Box((x0 + 0.04, y + 0.02, z0 + 0.04), (x1 - 0.04, y + 0.025, z1 - 0.04), "fabric", art)]


def surface_clutter(rng, x0: float, x1: float, y0: float, y1: float, z: float, n: int) -> list:
    """Up to ``n`` small objects (cups, bowls, vases, book stacks) spread over a table top."""
    parts, used = [], []
    for _ in range(n * 3):
        if len(used) >= n or x1 - x0 < 0.25 or y1 - y0 < 0.2:
            break
        x, y = rng.uniform(x0 + 0.12, x1 - 0.12), rng.uniform(y0 + 0.1, y1 - 0.1)
        if any(abs(x - a) < 0.22 and abs(y - b) < 0.2 for a, b in used):
            continue
        used.append((x, y))
        kind = rng.random()
        if kind < 0.35:
            parts += cup(rng, x, y, z)
        elif kind < 0.6:
            parts += bowl(rng, x, y, z)
        elif kind < 0.8:
            parts += vase(rng, x, y, z)
        else:
            parts += book_row(rng, x - 0.1, x + 0.1, y - 0.08, y + 0.08, z, 0.05)[:3]
    return parts


def table_lamp(rng, x: float, y: float, z: float) -> list:
    """A lamp with a metal stand and a cloth shade at ``(x, y, z)``."""
    metal, cloth = tint(rng, "metal"), tint(rng, "fabric", (230, 220, 190))
    h = rng.uniform(0.3, 0.42)
    return [Cyl(x, y, 0.07, z, z + 0.02, "metal", metal, sections=12),
            Cyl(x, y, 0.012, z + 0.02, z + h, "metal", metal, sections=8),
            Cyl(x, y, 0.13, z + h - 0.08, z + h + 0.1, "fabric", cloth, sections=16, r_top=0.08)]


def floor_lamp(rng) -> Item:
    """A standing lamp: weighted base, a thin pole (a real obstacle for the base) and a shade."""
    metal, cloth = tint(rng, "metal"), tint(rng, "fabric", (235, 225, 200))
    h = rng.uniform(1.45, 1.7)
    parts = [Cyl(0.0, 0.2, 0.16, 0.0, 0.03, "metal", metal, sections=16),
             Cyl(0.0, 0.2, 0.013, 0.03, h - 0.2, "metal", metal, sections=8),
             Cyl(0.0, 0.2, 0.2, h - 0.25, h, "fabric", cloth, sections=20, r_top=0.13)]
    return Item("floor_lamp", 0.4, 0.4, h, parts)


def plant(rng) -> Item:
    """A potted plant: a tapered pot, soil, stems and a crown of tilted leaves."""
    pr, ph = rng.uniform(0.12, 0.2), rng.uniform(0.25, 0.45)
    top = rng.uniform(0.8, 1.5)
    spread = rng.uniform(pr + 0.08, pr + 0.22)
    r = max(pr, spread)
    pot = tint(rng, "concrete", [(170, 92, 60), (220, 220, 214), (60, 60, 62)][int(rng.integers(3))])
    green = tint(rng, "plant")
    parts = [Cyl(0.0, r, pr * 0.8, 0.0, ph, "concrete", pot, sections=16, r_top=pr),
             Cyl(0.0, r, pr * 0.95, ph - 0.03, ph - 0.01, "concrete", tint(rng, "concrete", (70, 50, 36)), sections=16)]
    n = int(rng.integers(18, 34))
    for i in range(n):
        a = 2 * np.pi * i / n + rng.uniform(-0.2, 0.2)
        zb = ph + rng.uniform(0.0, 0.7) * (top - ph)
        stem_r = rng.uniform(0.0, 0.3) * pr
        base = (stem_r * np.cos(a), r + stem_r * np.sin(a), zb)
        length = min(spread - stem_r, rng.uniform(0.18, 0.35))
        parts.append(leaf(base, a, rng.uniform(0.1, 0.8), length, rng.uniform(0.05, 0.1), "plant", shade(green, int(rng.integers(-25, 25)))))
    parts.append(Cyl(0.0, r, 0.012, ph, top * 0.9, "plant", shade(green, -30), sections=6))
    return Item("plant", 2 * r, 2 * r, top, parts)


def acoustic_panel(rng) -> Item:
    """A fabric-faced 50 mm mineral-wool wall absorber (0.6-1.2 m wide, 0.9-1.2 m tall, 0.9 m up),
    as offices and meeting rooms have beside the ceiling tiles."""
    w, h = float(rng.choice([0.6, 0.9, 1.2])), rng.uniform(0.9, 1.2)
    z0 = rng.uniform(0.85, 1.0)
    parts = [Box((-w / 2, 0.0, z0), (w / 2, 0.05, z0 + h), "acoustic_panel", tint(rng, "acoustic_panel"))]
    return Item("acoustic_panel", w, 0.05, z0 + h, parts)


def rug_parts(rng, x0: float, y0: float, x1: float, y1: float) -> list:
    """A 1 cm rug (below the 5 cm step height, so never an obstacle) with a border."""
    c = tint(rng, "rug")
    return [Box((x0, y0, 0.0), (x1, y1, 0.008), "rug", c),
            Box((x0 + 0.08, y0 + 0.08, 0.008), (x1 - 0.08, y1 - 0.08, 0.011), "rug", shade(c, 35))]


def curtain(rng, width: float, top: float, color=None) -> Item:
    """A pair-half: one gathered curtain panel (``width`` wide) hanging from a rail at ``top``."""
    c = tint(rng, "curtain") if color is None else color
    depth = 0.1
    parts = [folded_sheet(-width / 2, width / 2, 0.01, 0.02, top - 0.05, int(rng.integers(5, 8)), depth - 0.02,
                          "curtain", c),
             Cyl(0.0, depth / 2, 0.012, top - 0.06, top - 0.02, "metal", tint(rng, "metal"), sections=6)]
    return Item("curtain", width, depth, top, parts)
