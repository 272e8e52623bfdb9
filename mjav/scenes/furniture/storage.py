"""Storage: book shelves full of books and ornaments, consoles, wardrobes, cabinets, TV units."""
from __future__ import annotations

from mjav.scenes.furniture.decor import book_row, picture, surface_clutter, vase
from mjav.scenes.furniture.primitives import Box, Cyl, Item, shade, tint


def shelf(rng, narrow: bool = False) -> Item:
    """An open shelf unit (or a low console): sides, back, boards, each board dressed with books."""
    w = rng.uniform(0.8, 1.2) if narrow else rng.uniform(0.8, 1.4)
    d, h = (0.3, 0.85) if narrow else (0.35, rng.uniform(1.6, 2.0))
    c, t = tint(rng, "wood"), 0.025
    parts = [Box((-w / 2, 0.0, 0.0), (-w / 2 + t, d, h), "wood", c),
             Box((w / 2 - t, 0.0, 0.0), (w / 2, d, h), "wood", c),
             Box((-w / 2 + t, 0.0, 0.0), (w / 2 - t, t, h), "wood", shade(c, -18))]
    n = 2 if narrow else int(rng.integers(4, 6))
    pitch = (h - t) / n
    for i in range(n + 1):
        z = i * pitch
        parts.append(Box((-w / 2 + t, t, z), (w / 2 - t, d, z + t), "wood", c))
        if i == n:
            parts += surface_clutter(rng, -w / 2, w / 2, 0.0, d, z + t, 2)
            continue
        if narrow and i == 0:
            continue
        z_top = z + t
        if rng.random() < 0.8:  # mostly books, sometimes a vase at one end
            x_end = w / 2 - t - (0.2 if rng.random() < 0.4 else 0.0)
            parts += book_row(rng, -w / 2 + t, x_end, t + 0.01, d - 0.01, z_top, pitch - t - 0.03)
            if x_end < w / 2 - t - 0.1:
                parts += vase(rng, w / 2 - t - 0.1, d / 2, z_top)
        else:
            parts += surface_clutter(rng, -w / 2 + t, w / 2 - t, 0.0, d, z_top, 3)
    return Item("console" if narrow else "shelf", w, d, h + 0.35, parts)


def console(rng) -> Item:
    """A narrow shelf (a console table against a wall)."""
    return shelf(rng, narrow=True)


def wardrobe(rng) -> Item:
    """A wardrobe: carcass on a plinth, two or three doors with gaps and handles, a cornice."""
    w, d, h = rng.uniform(1.0, 2.0), 0.6, rng.uniform(1.9, 2.1)
    c = tint(rng, "wood")
    met = tint(rng, "metal")
    parts = [Box((-w / 2, 0.0, 0.0), (w / 2, d - 0.03, h), "wood", shade(c, -12)),
             Box((-w / 2 + 0.03, d - 0.05, 0.0), (w / 2 - 0.03, d - 0.03, 0.08), "wood", shade(c, -40)),
             Box((-w / 2 - 0.01, 0.0, h - 0.04), (w / 2 + 0.01, d, h), "wood", c)]
    n = 2 if w < 1.4 else 3
    dw = (w - 0.02) / n
    for i in range(n):
        x0 = -w / 2 + 0.01 + i * dw
        parts.append(Box((x0 + 0.004, d - 0.03, 0.1), (x0 + dw - 0.004, d - 0.008, h - 0.05), "wood",
                         shade(c, 6 * (i % 2))))
        hx = x0 + (dw - 0.06 if i % 2 == 0 else 0.04)
        parts.append(Box((hx, d - 0.008, 0.9), (hx + 0.02, d, 1.2), "metal", met))
    return Item("wardrobe", w, d, h, parts)


def cabinet(rng) -> Item:
    """A metal filing cabinet: drawers with handles, box files on top."""
    w, d, h = rng.uniform(0.8, 1.2), 0.45, rng.uniform(1.0, 1.3)
    c = tint(rng, "metal")
    parts = [Box((-w / 2, 0.0, 0.0), (w / 2, d - 0.02, h), "metal", c)]
    n = 3 if h < 1.15 else 4
    for i in range(n):
        z0 = 0.03 + i * (h - 0.04) / n
        z1 = z0 + (h - 0.04) / n - 0.01
        parts.append(Box((-w / 2 + 0.02, d - 0.02, z0), (w / 2 - 0.02, d, z1), "metal", shade(c, 10)))
        parts.append(Box((-0.08, d, (z0 + z1) / 2), (0.08, d + 0.015, (z0 + z1) / 2 + 0.02), "metal", shade(c, -40)))
    parts += book_row(rng, -w / 2 + 0.05, w / 2 - 0.05, 0.05, d - 0.05, h, 0.3)
    return Item("cabinet", w, d + 0.015, h + 0.3, parts)


def tv_stand(rng) -> Item:
    """A low media unit with open compartments, a TV on a foot, speakers and a picture above."""
    w, d = rng.uniform(1.2, 1.8), rng.uniform(0.4, 0.45)
    c = tint(rng, "wood")
    dark = tint(rng, "metal", (28, 30, 34))
    tw = w * rng.uniform(0.55, 0.75)
    th = tw * 0.58
    parts = [Box((-w / 2, 0.0, 0.08), (w / 2, d, 0.1), "wood", c), Box((-w / 2, 0.0, 0.48), (w / 2, d, 0.5), "wood", c),
             Box((-w / 2, 0.0, 0.08), (-w / 2 + 0.02, d, 0.48), "wood", c),
             Box((w / 2 - 0.02, 0.0, 0.08), (w / 2, d, 0.48), "wood", c),
             Box((-0.01, 0.0, 0.1), (0.01, d, 0.48), "wood", c), Box((-w / 2, 0.0, 0.1), (w / 2, 0.02, 0.48), "wood", c)]
    for sx in (-w / 2 + 0.04, w / 2 - 0.08):
        parts.append(Box((sx, 0.05, 0.0), (sx + 0.04, d - 0.05, 0.08), "wood", shade(c, -30)))
    parts += [Box((-0.15, 0.12, 0.5), (0.15, 0.28, 0.52), "metal", dark), Box((-0.03, 0.15, 0.52), (0.03, 0.18, 0.6), "metal", dark),
              Box((-tw / 2, 0.14, 0.58), (tw / 2, 0.18, 0.58 + th), "glass", dark)]
    for sx in (-w / 2 + 0.06, w / 2 - 0.18):  # speakers, a console box on the lower deck
        parts.append(Box((sx, 0.1, 0.5), (sx + 0.12, 0.3, 0.8), "metal", dark))
    parts.append(Box((-w / 2 + 0.1, 0.06, 0.1), (-0.1, 0.34, 0.18), "metal", dark))
    parts += book_row(rng, 0.05, w / 2 - 0.05, 0.03, d - 0.05, 0.1, 0.3)
    if 0.58 + th + 0.75 < 2.3:
        parts += picture(rng, -0.35, 0.35, 0.58 + th + 0.2, 0.58 + th + 0.65)
    return Item("tv_stand", w, d, 0.58 + th, parts)


def coat_rack(rng) -> Item:
    """A hall stand: a thin pole on a round foot with hooks and two or three coats."""
    met = tint(rng, "metal")
    parts = [Cyl(0.0, 0.25, 0.2, 0.0, 0.03, "metal", met, sections=16),
             Cyl(0.0, 0.25, 0.018, 0.03, 1.75, "metal", met, sections=8)]
    for i in range(4):
        dx, dy = [(0.12, 0.0), (-0.12, 0.0), (0.0, 0.12), (0.0, -0.12)][i]
        parts.append(Box((min(0, dx) - 0.01, 0.25 + min(0, dy) - 0.01, 1.65), (max(0, dx) + 0.01, 0.25 + max(0, dy) + 0.01, 1.67),
                         "metal", met))
    from mjav.scenes.furniture.primitives import rounded_box

    parts.append(rounded_box((-0.22, 0.3, 0.75), (0.22, 0.42, 1.62), 0.05, "fabric", tint(rng, "fabric")))
    # one or two more coats (hooks at the front and at a side), all within the stand's footprint
    extra = [((-0.2, 0.02, 0.8), (0.2, 0.14, 1.62)), ((-0.22, 0.06, 0.9), (-0.1, 0.46, 1.62))]
    for lo, hi in extra[:int(rng.integers(1, 3))]:
        parts.append(rounded_box(lo, hi, 0.05, "fabric", tint(rng, "fabric")))
    return Item("coat_rack", 0.44, 0.5, 1.75, parts)
