"""Procedural furniture and clutter, shipped as code: parametric meshes with per-part materials.

Modules by idea: :mod:`.primitives` (part types, transforms, rounded boxes, leaves, sheets),
:mod:`.seating`, :mod:`.tables`, :mod:`.storage`, :mod:`.beds`, :mod:`.kitchen` (kitchen and
bathroom fittings), :mod:`.decor` (clutter, lamps, plants, rugs, curtains) and :mod:`.placement`
(room plans and furnishing).
"""
from __future__ import annotations

from mjav.scenes.furniture.placement import BUILDERS, DOOR_KEEP, GAP, RES, ROOM_PLANS, furnish_room
from mjav.scenes.furniture.primitives import Box, Cyl, Item, Mesh, footprint, place_parts, tint

__all__ = ["BUILDERS", "DOOR_KEEP", "GAP", "RES", "ROOM_PLANS", "Box", "Cyl", "Item", "Mesh", "footprint",
           "furnish_room", "place_parts", "tint"]
