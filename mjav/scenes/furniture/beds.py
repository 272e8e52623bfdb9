"""Beds and bedside furniture: framed beds on legs with mattress, duvet and pillows; nightstands."""
from __future__ import annotations

from mjav.scenes.furniture.decor import book_row, cup, table_lamp
from mjav.scenes.furniture.primitives import Box, Item, legs, rounded_box, shade, tint


def bed(rng) -> Item:
    """A bed: headboard, side rails on legs (the gap under it is in the robot's slab, so blocked),
    a rounded mattress, a duvet hanging over the sides, pillows and a throw at the foot."""
    w = rng.uniform(1.4, 1.8) if rng.random() < 0.7 else rng.uniform(0.9, 1.0)
    d = rng.uniform(2.0, 2.1)
    wood, cloth = tint(rng, "wood"), tint(rng, "fabric")
    parts = [Box((-w / 2, 0.0, 0.0), (w / 2, 0.06, 1.0), "wood", wood),
             Box((-w / 2, 0.06, 0.18), (w / 2, d, 0.3), "wood", shade(wood, -10))]
    parts += legs(-w / 2, w / 2, 0.06, d, 0.18, "wood", wood, size=0.06, inset=0.02)
    parts += [rounded_box((-w / 2 + 0.03, 0.07, 0.3), (w / 2 - 0.03, d - 0.02, 0.52), 0.05, "fabric",
                          tint(rng, "fabric", (235, 232, 225))),
              rounded_box((-w / 2 + 0.0, 0.55, 0.42), (w / 2 - 0.0, d - 0.0, 0.58), 0.05, "fabric", cloth),
              rounded_box((-w / 2 + 0.02, d - 0.45, 0.56), (w / 2 - 0.02, d - 0.1, 0.61), 0.02, "fabric", shade(cloth, -40))]
    pillow = tint(rng, "fabric", (240, 238, 232))
    n = 2 if w > 1.2 else 1
    for i in range(n):
        x = -w / 2 + (i + 0.5) * w / n
        parts.append(rounded_box((x - 0.3 + 0.02, 0.12, 0.52), (x + 0.3 - 0.02, 0.5, 0.68), 0.06, "fabric", pillow))
        parts.append(rounded_box((x - 0.25, 0.2, 0.5), (x + 0.25, 0.32, 0.85), 0.05, "fabric", shade(pillow, -15)))
    return Item("bed", w, d, 1.0, parts)


def nightstand(rng) -> Item:
    """A bedside table with a drawer, a lamp, a book and a glass."""
    c = tint(rng, "wood")
    parts = legs(-0.22, 0.22, 0.0, 0.4, 0.12, "wood", c, size=0.035, inset=0.01)
    parts += [Box((-0.22, 0.0, 0.12), (0.22, 0.4, 0.55), "wood", c),
              Box((-0.2, 0.4, 0.36), (0.2, 0.41, 0.53), "wood", shade(c, 12)),
              Box((-0.04, 0.41, 0.43), (0.04, 0.425, 0.46), "metal", tint(rng, "metal"))]
    parts += table_lamp(rng, -0.07, 0.18, 0.55)
    parts += book_row(rng, 0.06, 0.2, 0.15, 0.35, 0.55, 0.04)[:2]
    parts += cup(rng, 0.14, 0.08, 0.55)
    return Item("nightstand", 0.44, 0.43, 1.07, parts)
