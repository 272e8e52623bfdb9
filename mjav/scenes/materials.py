"""Surface material names shared by scenes (per-triangle labels) and acoustics (absorption tables).

Every scene stores its labels as indices into :data:`MATERIALS`, so the order below is part of the
on-disk format: append new names at the end, never reorder.
"""
from __future__ import annotations

import numpy as np

#: Material names, in their fixed index order.
MATERIALS: tuple[str, ...] = (
    "plaster",
    "concrete",
    "wood_floor",
    "carpet",
    "tile",
    "ceiling_tile",
    "glass",
    "fabric",
    "wood",
    "metal",
    "leather",
    "plant",
    "curtain",
    "rug",
    "acoustic_panel",
)

#: A typical RGB colour per material (uint8), the base that procedural scenes tint per object.
DEFAULT_COLORS: dict[str, tuple[int, int, int]] = {
    "plaster": (226, 222, 212),
    "concrete": (150, 148, 142),
    "wood_floor": (164, 120, 80),
    "carpet": (120, 110, 100),
    "tile": (205, 208, 210),
    "ceiling_tile": (238, 238, 232),
    "glass": (170, 200, 215),
    "fabric": (96, 112, 140),
    "wood": (140, 98, 60),
    "metal": (165, 168, 172),
    "leather": (98, 62, 40),
    "plant": (62, 122, 58),
    "curtain": (200, 190, 170),
    "rug": (150, 60, 50),
    "acoustic_panel": (112, 122, 128),
}


def material_index(name: str) -> int:
    """Index of ``name`` in :data:`MATERIALS`; ValueError listing the known names if absent."""
    try:
        return MATERIALS.index(name)
    except ValueError:
        raise ValueError(f"unknown material {name!r}; known: {', '.join(MATERIALS)}") from None


def default_color(name: str) -> np.ndarray:
    """The default colour of a material as a uint8 RGB array."""
    material_index(name)  # validates the name with a clear message
    return np.array(DEFAULT_COLORS[name], dtype=np.uint8)
