"""Kitchen and bathroom fittings: counters with appliances, fridges, toilets, basins, baths."""
from __future__ import annotations

from mjav.scenes.furniture.decor import bowl, cup, vase
from mjav.scenes.furniture.primitives import Box, Cyl, Item, rounded_box, shade, tint

WHITE = (236, 236, 232)


def counter(rng, max_w: float = 3.0) -> Item:
    """A run of base cabinets (doors, handles, plinth), a worktop with hob, sink and tap, a kettle,
    a microwave, and wall cabinets above a tiled splashback."""
    w = min(rng.uniform(1.8, 3.2), max_w)
    top_mat = "tile" if rng.random() < 0.5 else "wood"
    cab, top, met = tint(rng, "wood"), tint(rng, top_mat), tint(rng, "metal")
    dark = tint(rng, "metal", (35, 35, 38))
    parts = [Box((-w / 2, 0.0, 0.0), (w / 2, 0.52, 0.86), "wood", shade(cab, -15)),
             Box((-w / 2, 0.52, 0.0), (w / 2, 0.54, 0.1), "wood", shade(cab, -45)),
             Box((-w / 2, 0.0, 0.86), (w / 2, 0.62, 0.9), top_mat, top),
             Box((-w / 2, 0.0, 0.9), (w / 2, 0.012, 1.45), "tile", tint(rng, "tile"))]
    n = max(2, int(w / 0.6))
    dw = w / n
    for i in range(n):
        x0 = -w / 2 + i * dw
        parts.append(Box((x0 + 0.003, 0.52, 0.1), (x0 + dw - 0.003, 0.56, 0.84), "wood", cab))
        parts.append(Box((x0 + dw / 2 - 0.08, 0.56, 0.76), (x0 + dw / 2 + 0.08, 0.575, 0.78), "metal", met))
        parts.append(Box((x0 + 0.003, 0.0, 1.45), (x0 + dw - 0.003, 0.35, 2.1), "wood", cab))
        parts.append(Box((x0 + dw / 2 - 0.01, 0.35, 1.5), (x0 + dw / 2 + 0.01, 0.365, 1.62), "metal", met))
    hx = -w / 2 + 0.45  # hob with four burners
    parts.append(Box((hx - 0.3, 0.06, 0.9), (hx + 0.3, 0.56, 0.91), "glass", dark))
    for dx, dy in ((-0.14, 0.17), (0.14, 0.17), (-0.14, 0.42), (0.14, 0.42)):
        parts.append(Cyl(hx + dx, dy, 0.08, 0.91, 0.915, "metal", shade(dark, 30), sections=16))
    parts.append(Box((hx - 0.3, 0.0, 1.55), (hx + 0.3, 0.35, 1.7), "metal", met))  # hood under the cabinets
    sx = w / 2 - 0.5  # sink basin (rim, bowl floor) and a tap
    parts += [Box((sx - 0.3, 0.08, 0.9), (sx + 0.3, 0.12, 0.93), "metal", met),
              Box((sx - 0.3, 0.5, 0.9), (sx + 0.3, 0.54, 0.93), "metal", met),
              Box((sx - 0.3, 0.12, 0.9), (sx - 0.26, 0.5, 0.93), "metal", met),
              Box((sx + 0.26, 0.12, 0.9), (sx + 0.3, 0.5, 0.93), "metal", met),
              Cyl(sx, 0.05, 0.015, 0.9, 1.15, "metal", met, sections=8),
              Box((sx - 0.012, 0.05, 1.12), (sx + 0.012, 0.22, 1.145), "metal", met)]
    mid = (hx + 0.3 + sx - 0.3) / 2
    if sx - hx > 1.2:  # a microwave and a kettle between hob and sink
        parts += [Box((mid - 0.25, 0.05, 0.9), (mid + 0.2, 0.42, 1.18), "metal", tint(rng, "metal")),
                  Box((mid - 0.2, 0.42, 0.95), (mid + 0.05, 0.43, 1.13), "glass", dark)]
        parts.append(Cyl(mid + 0.35, 0.2, 0.08, 0.9, 1.12, "metal", met, sections=14, r_top=0.06))
    parts += bowl(rng, w / 2 - 0.15, 0.35, 0.9) if w > 2.2 else cup(rng, w / 2 - 0.12, 0.3, 0.9)
    parts += vase(rng, -w / 2 + 0.1, 0.1, 0.9)
    return Item("counter", w, 0.62, 2.1, parts)


def fridge(rng) -> Item:
    """A fridge-freezer: body, two doors with a gap and long handles, magnets."""
    w, h = rng.uniform(0.6, 0.75), rng.uniform(1.7, 1.9)
    c = tint(rng, "metal", WHITE if rng.random() < 0.5 else (190, 192, 195))
    parts = [rounded_box((-w / 2, 0.0, 0.0), (w / 2, 0.6, h), 0.03, "metal", shade(c, -10)),
             Box((-w / 2 + 0.01, 0.6, 0.05), (w / 2 - 0.01, 0.63, 0.6), "metal", c),
             Box((-w / 2 + 0.01, 0.6, 0.61), (w / 2 - 0.01, 0.63, h - 0.02), "metal", c)]
    for z0, z1 in ((0.35, 0.55), (0.7, 1.2)):
        parts.append(Box((w / 2 - 0.07, 0.63, z0), (w / 2 - 0.05, 0.65, z1), "metal", shade(c, -60)))
    return Item("fridge", w, 0.65, h, parts)


def toilet(rng) -> Item:
    """A toilet: cistern, pedestal, bowl, seat and lid; a roll holder beside it."""
    white = tint(rng, "tile", WHITE)
    parts = [rounded_box((-0.19, 0.0, 0.42), (0.19, 0.18, 0.82), 0.03, "tile", white),
             Cyl(0.0, 0.36, 0.13, 0.0, 0.3, "tile", white, sections=16, r_top=0.16),
             Cyl(0.0, 0.42, 0.19, 0.3, 0.4, "tile", white, sections=20),
             Cyl(0.0, 0.42, 0.19, 0.4, 0.43, "tile", shade(white, -8), sections=20),
             Box((-0.06, 0.14, 0.3), (0.06, 0.24, 0.42), "tile", white)]
    return Item("toilet", 0.4, 0.62, 0.82, parts)


def sink(rng) -> Item:
    """A vanity: cabinet with doors, basin, tap, mirror with a frame, a towel on a rail, a soap cup."""
    wood = tint(rng, "wood")
    white = tint(rng, "tile", WHITE)
    met = tint(rng, "metal")
    parts = [Box((-0.3, 0.0, 0.12), (0.3, 0.43, 0.78), "wood", shade(wood, -10)),
             Box((-0.29, 0.43, 0.14), (-0.005, 0.45, 0.76), "wood", wood),
             Box((0.005, 0.43, 0.14), (0.29, 0.45, 0.76), "wood", wood),
             Cyl(0.0, 0.25, 0.2, 0.78, 0.9, "tile", white, sections=20, r_top=0.22),
             Cyl(0.0, 0.06, 0.015, 0.9, 1.05, "metal", met, sections=8),
             Box((-0.012, 0.06, 1.02), (0.012, 0.17, 1.04), "metal", met),
             Box((-0.3, 0.0, 1.15), (0.3, 0.02, 1.95), "metal", met),
             Box((-0.28, 0.02, 1.17), (0.28, 0.025, 1.93), "glass", tint(rng, "glass"))]
    parts += cup(rng, 0.2, 0.1, 0.9)
    return Item("sink", 0.6, 0.45, 1.95, parts)


def bath(rng) -> Item:
    """A bathtub (rounded rim, tap, a towel over the edge) or a shower tray with glass and a curtain."""
    white = tint(rng, "tile", WHITE)
    met = tint(rng, "metal")
    towel = tint(rng, "fabric", (220, 220, 215))
    if rng.random() < 0.55:
        w, d, h, t = rng.uniform(1.5, 1.7), rng.uniform(0.7, 0.75), 0.55, 0.07
        rims = [((-w / 2, 0.0), (w / 2, t)), ((-w / 2, d - t), (w / 2, d)),
                ((-w / 2, t), (-w / 2 + t, d - t)), ((w / 2 - t, t), (w / 2, d - t))]
        parts = [Box((-w / 2, 0.0, 0.0), (w / 2, d, 0.12), "tile", white)]
        parts += [rounded_box((*a, 0.12), (*b, h), 0.02, "tile", white) for a, b in rims]
        parts += [Cyl(-w / 2 + 0.2, 0.035, 0.02, h, h + 0.2, "metal", met, sections=8),
                  rounded_box((0.1, d - 0.02, 0.2), (0.55, d + 0.03, h + 0.03), 0.01, "fabric", towel)]
        if rng.random() < 0.6:  # a shower over the tub: a rail and its curtain, drawn back to one end
            from mjav.scenes.furniture.primitives import folded_sheet

            parts += [Cyl(-w / 2 + 0.3, 0.05, 0.012, h, 1.95, "metal", met, sections=8),
                      Box((-w / 2, d - 0.05, 1.98), (w / 2, d - 0.03, 2.0), "metal", met),
                      folded_sheet(-w / 2 + 0.02, -w / 2 + 0.02 + w * rng.uniform(0.35, 0.6), d - 0.12, h + 0.05, 1.97,
                                   int(rng.integers(4, 7)), 0.08, "curtain", tint(rng, "curtain"))]
            return Item("bathtub", w, d + 0.03, 2.0, parts)
        return Item("bathtub", w, d + 0.03, h + 0.2, parts)
    s = rng.uniform(0.8, 0.95)
    glass = tint(rng, "glass")
    parts = [Box((-s / 2, 0.0, 0.0), (s / 2, s, 0.08), "tile", white),
             Box((-s / 2, s - 0.01, 0.08), (s / 2 - 0.45, s, 2.0), "glass", glass),
             Box((-s / 2, 0.0, 0.08), (-s / 2 + 0.01, s - 0.01, 2.0), "glass", glass),
             Cyl(s / 2 - 0.15, 0.05, 0.012, 0.9, 1.95, "metal", met, sections=8),
             Cyl(s / 2 - 0.15, 0.12, 0.08, 1.9, 1.93, "metal", met, sections=12)]
    from mjav.scenes.furniture.primitives import folded_sheet

    parts.append(folded_sheet(s / 2 - 0.45, s / 2, s - 0.09, 0.1, 1.95, 4, 0.08, "curtain", tint(rng, "curtain")))
    return Item("shower", s, s, 2.0, parts)


def towel_rail(rng) -> Item:
    """A heated towel rail with towels hanging on it (soft material on bathroom walls)."""
    met = tint(rng, "metal")
    parts = [Box((-0.27, 0.0, 0.3), (-0.25, 0.06, 1.3), "metal", met), Box((0.25, 0.0, 0.3), (0.27, 0.06, 1.3), "metal", met)]
    for z in (0.5, 0.8, 1.1):
        parts.append(Box((-0.25, 0.03, z), (0.25, 0.05, z + 0.02), "metal", met))
    parts.append(rounded_box((-0.23, 0.05, 0.55), (0.23, 0.12, 1.14), 0.02, "fabric", tint(rng, "fabric")))
    # a bath sheet folded over the top bar and a hand towel on the middle one, as a used rail holds
    parts.append(rounded_box((-0.24, 0.0, 0.8), (0.24, 0.1, 1.16), 0.02, "fabric", tint(rng, "fabric")))
    parts.append(rounded_box((-0.15, 0.06, 0.45), (0.15, 0.14, 0.84), 0.02, "fabric", tint(rng, "fabric")))
    return Item("towel_rail", 0.54, 0.14, 1.3, parts)
