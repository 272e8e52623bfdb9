"""Seating: sofas and armchairs with cushions, arms and legs; dining and office chairs."""
from __future__ import annotations

import numpy as np

from mjav.scenes.furniture.primitives import Box, Cyl, Item, legs, rounded_box, shade, tint


def sofa(rng, wide: bool = True) -> Item:
    """A sofa (or armchair): frame on short legs, rounded arms, seat and back cushions, throw pillows."""
    w = rng.uniform(1.6, 2.2) if wide else rng.uniform(0.8, 0.95)
    d = rng.uniform(0.85, 0.95)
    mat = "leather" if rng.random() < 0.35 else "fabric"
    c = tint(rng, mat)
    wood = tint(rng, "wood", (60, 42, 30))
    a, z0 = 0.16, 0.1  # arm width, frame bottom (gap under the sofa, in the robot's slab)
    parts = legs(-w / 2, w / 2, 0.0, d, z0, "wood", wood, size=0.045, inset=0.04)
    parts += [rounded_box((-w / 2 + 0.02, 0.0, z0), (w / 2 - 0.02, d, 0.3), 0.03, mat, shade(c, -15)),  # base frame
              rounded_box((-w / 2 + 0.02, 0.0, 0.3), (w / 2 - 0.02, 0.2, 0.82), 0.06, mat, c),  # back rest
              rounded_box((-w / 2, 0.0, z0), (-w / 2 + a, d, 0.64), 0.06, mat, c),
              rounded_box((w / 2 - a, 0.0, z0), (w / 2, d, 0.64), 0.06, mat, c)]
    n = 1 if not wide else (2 if w < 1.9 else 3)
    span = (w - 2 * a) / n
    for i in range(n):
        x0 = -w / 2 + a + i * span
        parts.append(rounded_box((x0 + 0.01, 0.2, 0.3), (x0 + span - 0.01, d - 0.02, 0.45), 0.05, mat, shade(c, 8)))
        parts.append(rounded_box((x0 + 0.02, 0.18, 0.45), (x0 + span - 0.02, 0.34, 0.8), 0.07, mat, shade(c, 4)))
    if wide:  # throw pillows at the ends, leaning on the back cushions
        pc = tint(rng, "fabric")
        for sx in (-1, 1):
            x = sx * (w / 2 - a - 0.25)
            parts.append(rounded_box((x - 0.2, 0.34, 0.45), (x + 0.2, 0.46, 0.8), 0.05, "fabric", pc))
    return Item("sofa" if wide else "armchair", w, d, 0.82, parts)


def armchair(rng) -> Item:
    """A one-seat sofa."""
    return sofa(rng, wide=False)


def chair(rng, seat_mat: str = "wood", col=None, padded: bool = False) -> list:
    """A 0.44 m chair facing +y, back at y = 0: four legs, seat (a cushion if padded), slatted back."""
    col = tint(rng, "wood") if col is None else col
    parts = legs(-0.22, 0.22, 0.0, 0.44, 0.44, "wood", col, size=0.035, inset=0.01)
    parts.append(Box((-0.22, 0.0, 0.44), (0.22, 0.44, 0.47), "wood", col))
    if padded or seat_mat == "fabric":
        parts.append(rounded_box((-0.2, 0.03, 0.47), (0.2, 0.42, 0.52), 0.02, "fabric", tint(rng, "fabric")))
    for x in (-0.21, 0.185):  # back posts and rails
        parts.append(Box((x, 0.01, 0.47), (x + 0.025, 0.045, 0.92), "wood", col))
    for z in (0.62, 0.86):
        parts.append(Box((-0.185, 0.015, z), (0.185, 0.04, z + 0.05), "wood", col))
    for x in (-0.09, 0.0, 0.09):
        parts.append(Box((x - 0.01, 0.02, 0.67), (x + 0.01, 0.035, 0.86), "wood", col))
    return parts


def office_chair(rng) -> list:
    """A swivel chair facing +y: five-star base on casters, gas column, seat and back cushions, arms."""
    fab, met = tint(rng, "fabric", (50, 52, 58)), tint(rng, "metal", (40, 40, 44))
    cx, cy = 0.0, 0.26
    parts = [Cyl(cx, cy, 0.03, 0.06, 0.45, "metal", met, sections=10)]
    for i in range(5):
        a = 2 * np.pi * i / 5
        ex, ey = cx + 0.27 * np.cos(a), cy + 0.27 * np.sin(a)
        mx, my = (cx + ex) / 2, (cy + ey) / 2
        hx, hy = max(abs(ex - cx) / 2, 0.015), max(abs(ey - cy) / 2, 0.015)
        parts.append(Box((mx - hx, my - hy, 0.05), (mx + hx, my + hy, 0.08), "metal", met))
        parts.append(Cyl(ex, ey, 0.025, 0.0, 0.05, "metal", met, sections=8))
    parts += [rounded_box((-0.25, 0.02, 0.45), (0.25, 0.5, 0.53), 0.03, "fabric", fab),
              rounded_box((-0.22, 0.0, 0.58), (0.22, 0.07, 1.05), 0.03, "fabric", fab),
              Box((-0.03, 0.0, 0.45), (0.03, 0.03, 0.6), "metal", met)]
    for sx in (-0.25, 0.22):
        parts += [Box((sx, 0.2, 0.53), (sx + 0.03, 0.23, 0.68), "metal", met),
                  Box((sx - 0.01, 0.12, 0.68), (sx + 0.04, 0.38, 0.71), "fabric", fab)]
    return parts
