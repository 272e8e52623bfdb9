"""Tables with legs and clutter: coffee tables, dining and meeting sets, desks with a chair."""
from __future__ import annotations

from mjav.scenes.furniture.decor import book_row, bowl, surface_clutter, table_lamp
from mjav.scenes.furniture.primitives import Box, Cyl, Item, legs, place_parts, shade, tint
from mjav.scenes.furniture.seating import chair, office_chair


def legged_table(w, d, h, y0, top_mat, top_col, leg_mat, leg_col, leg=0.05, apron=True, round_legs=False) -> list:
    """A top slab, an apron under it and four legs; footprint x in [-w/2, w/2], y in [y0, y0 + d]."""
    parts = [Box((-w / 2, y0, h - 0.035), (w / 2, y0 + d, h), top_mat, top_col)]
    parts += legs(-w / 2, w / 2, y0, y0 + d, h - 0.035, leg_mat, leg_col, size=leg, round_legs=round_legs)
    if apron:
        a = 0.03 + leg
        parts += [Box((-w / 2 + a, y0 + 0.035, h - 0.11), (w / 2 - a, y0 + 0.055, h - 0.035), top_mat, shade(top_col, -20)),
                  Box((-w / 2 + a, y0 + d - 0.055, h - 0.11), (w / 2 - a, y0 + d - 0.035, h - 0.035), top_mat,
                      shade(top_col, -20))]
    return parts


def coffee_table(rng) -> Item:
    """A low table with a lower shelf carrying magazines, and a bowl and books on top."""
    w, d = rng.uniform(0.9, 1.2), rng.uniform(0.5, 0.65)
    c = tint(rng, "wood")
    top_mat = "glass" if rng.random() < 0.25 else "wood"
    parts = legged_table(w, d, 0.42, 0.0, top_mat, tint(rng, top_mat) if top_mat == "glass" else c, "wood", c, apron=False)
    parts.append(Box((-w / 2 + 0.08, 0.08, 0.12), (w / 2 - 0.08, d - 0.08, 0.14), "wood", shade(c, -10)))
    parts += book_row(rng, -w / 2 + 0.12, -w / 2 + 0.5, 0.12, d - 0.12, 0.14, 0.04)[:4]
    parts += bowl(rng, w / 4, d / 2, 0.42)
    parts += surface_clutter(rng, -w / 2, 0.0, 0.0, d, 0.42, 2)
    return Item("coffee_table", w, d, 0.6, parts)


def dining_set(rng, meeting: bool = False) -> Item:
    """A table with chairs on both long sides and things on it; the footprint includes the chairs."""
    w = rng.uniform(2.0, 3.0) if meeting else rng.uniform(1.2, 1.8)
    d = rng.uniform(0.95, 1.2) if meeting else rng.uniform(0.8, 0.95)
    c = tint(rng, "wood")
    pull = 0.55 if meeting else 0.42  # chair depth beyond the table edge (swivel chairs' bases are wider)
    leg_mat, leg_col = ("metal", tint(rng, "metal")) if meeting else ("wood", c)
    parts = legged_table(w, d, 0.75, pull, "wood", c, leg_mat, leg_col, round_legs=meeting)
    n = max(1, int(w // 0.65))
    chair_col = tint(rng, "wood")
    padded = meeting or rng.random() < 0.8  # most dining chairs have a seat pad
    for i in range(n):
        x = -w / 2 + (i + 0.5) * w / n
        south = office_chair(rng) if meeting else chair(rng, "wood", chair_col, padded)
        north = office_chair(rng) if meeting else chair(rng, "wood", chair_col, padded)
        parts += place_parts(south, 0, x, 0.01 if meeting else 0.0)  # facing the table
        parts += place_parts(north, 2, x, d + 2 * pull - (0.01 if meeting else 0.0))
    if meeting:
        for i in range(n):
            x = -w / 2 + (i + 0.5) * w / n
            parts += [Box((x - 0.15, pull + 0.1, 0.75), (x + 0.15, pull + 0.12, 0.752), "wood", (235, 235, 230)),
                      Cyl(x + 0.2, pull + 0.2, 0.035, 0.75, 0.87, "glass", tint(rng, "glass"), sections=10)]
    else:
        parts += bowl(rng, 0.0, pull + d / 2, 0.75)
        parts += surface_clutter(rng, -w / 2, w / 2, pull, pull + d, 0.75, 3)
    return Item("meeting_set" if meeting else "dining_set", w, d + 2 * pull, 0.92, parts)


def meeting_set(rng) -> Item:
    """A long meeting table on metal legs with chairs on both long sides."""
    return dining_set(rng, meeting=True)


def desk_unit(rng) -> Item:
    """A desk (legs, a drawer pedestal, monitor, keyboard, lamp, books) and an office chair facing it."""
    w, d = rng.uniform(1.0, 1.6), 0.7
    top, met = tint(rng, "wood"), tint(rng, "metal")
    parts = legged_table(w, d, 0.74, 0.0, "wood", top, "metal", met, leg=0.04, apron=False)
    parts.append(Box((w / 2 - 0.45, 0.05, 0.05), (w / 2 - 0.06, d - 0.08, 0.66), "wood", shade(top, -15)))  # pedestal
    for z in (0.25, 0.45):
        parts.append(Box((w / 2 - 0.3, d - 0.085, z), (w / 2 - 0.2, d - 0.075, z + 0.02), "metal", met))
    dark = tint(rng, "metal", (30, 30, 34))
    parts += [Box((-0.06, 0.1, 0.74), (0.06, 0.2, 0.75), "metal", dark),  # monitor foot, neck, screen
              Box((-0.02, 0.12, 0.75), (0.02, 0.15, 0.95), "metal", dark),
              Box((-0.3, 0.15, 0.9), (0.3, 0.17, 1.25), "glass", dark),
              Box((-0.22, 0.3, 0.74), (0.22, 0.44, 0.755), "metal", dark),
              Box((0.3, 0.33, 0.74), (0.36, 0.43, 0.76), "metal", dark)]
    parts += table_lamp(rng, -w / 2 + 0.15, 0.15, 0.74)
    parts += book_row(rng, -w / 2 + 0.28, -w / 2 + 0.5, 0.05, 0.25, 0.74, 0.25)
    parts += place_parts(office_chair(rng), 2, 0.0, d + 0.55)  # chair back away from the desk
    return Item("desk_unit", w, d + 0.55, 1.25, parts)
