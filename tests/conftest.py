"""Shared fixtures: small hand-built scenes with known geometry, and a private cache folder."""
from __future__ import annotations

import importlib.util
import os
import tempfile
from pathlib import Path

import numpy as np
import pytest

# every test run gets its own cache, so tests never read or pollute the user's cache
os.environ.setdefault("MJAV_CACHE", tempfile.mkdtemp(prefix="mjav-test-cache-"))

from mjav.scenes.scene import Scene, box_mesh  # noqa: E402

SCRIPTS = Path(__file__).resolve().parent.parent / "scripts"


def load_script(name: str):
    """``scripts/<name>.py`` as a module (the scripts are not a package; tests call their functions)."""
    spec = importlib.util.spec_from_file_location(name, SCRIPTS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def boxes_scene(boxes, name: str = "test_scene", height: float = 2.5) -> Scene:
    """A scene from axis-aligned boxes; the first box is the floor slab."""
    verts, faces, mats = [], [], []
    offset = 0
    for i, (lo, hi) in enumerate(boxes):
        v, f = box_mesh(lo, hi)
        verts.append(v)
        faces.append(f + offset)
        mats.append(np.full(len(f), 1 if i == 0 else 0))
        offset += len(v)
    faces_arr = np.concatenate(faces)
    colors = np.full((len(faces_arr), 3), 150, np.uint8)
    return Scene(name, np.concatenate(verts), faces_arr, np.concatenate(mats), ("plaster", "wood_floor"), colors,
                 floor_height=0.0, ceiling_height=height)


def room_boxes(width: float, depth: float, height: float = 2.5, t: float = 0.1):
    """Floor slab and four walls of a width x depth room with its corner at the origin."""
    return [
        ([0, 0, -t], [width, depth, 0]),
        ([-t, 0, 0], [0, depth, height]), ([width, 0, 0], [width + t, depth, height]),
        ([0, -t, 0], [width, 0, height]), ([0, depth, 0], [width, depth + t, height]),
    ]


@pytest.fixture(scope="session")
def open_room() -> Scene:
    """An empty 6 m x 4 m room."""
    return boxes_scene(room_boxes(6.0, 4.0), name="open_room")


@pytest.fixture(scope="session")
def two_rooms() -> Scene:
    """6 m x 4 m split by a wall at x = 3 (0.1 m thick) with a 1 m opening at y in [3, 4]."""
    return boxes_scene(room_boxes(6.0, 4.0) + [([2.95, 0, 0], [3.05, 3.0, 2.5])], name="two_rooms")


def assert_rows_fit_their_headers(readme: str) -> None:
    """Every row of every table has as many cells as its header (else the paper's columns shift)."""
    for table in readme.split("\n\n"):
        rows = [line for line in table.splitlines() if line.startswith("|")]
        if not rows:
            continue
        width = rows[0].count("|")
        for row in rows[1:]:
            assert row.count("|") == width, f"{row!r} has {row.count('|') - 1} cells, its header {width - 1}"
