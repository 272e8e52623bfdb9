"""A campaign agent's learning curve, ``curve.csv``: one row per val evaluation during training.

The campaign appends a row every ``--curve-every`` frames (:func:`write_curve`); the tables and the SPL
figure read them (:func:`read_curve`). Rows that measured weights which are gone (a run folder lost with
its machine, a damaged newest checkpoint) move to ``curve_lost.csv`` (:func:`set_aside_points_beyond`), so
that a curve never mixes two runs.
"""
from __future__ import annotations

import csv
import time
from pathlib import Path
from typing import Any

from mjav.cache import atomic_file

CURVE_FIELDS = ("frames", "success", "spl", "depth_request_rate", "depth_on_rate", "energy_joules",
                "energy_sensing", "energy_compute", "energy_motion", "episodes", "seconds")
#: ``curve_lost.csv``: the points of weights that are gone, and when they were set aside
LOST_CURVE_FIELDS = CURVE_FIELDS + ("set_aside",)


def read_curve(path: Path) -> list[dict[str, Any]]:
    """The rows of a ``curve.csv`` (empty if there is none)."""
    try:
        with open(path, newline="") as f:
            return list(csv.DictReader(f))
    except FileNotFoundError:
        return []


def write_curve(path: Path, rows: list[dict[str, Any]], fields: tuple[str, ...] = CURVE_FIELDS) -> None:
    """Write ``rows`` (sorted by frames, stably) as a curve file, atomically."""
    rows = sorted(rows, key=lambda r: int(r["frames"]))
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_file(path) as tmp, open(tmp, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fields, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)


def set_aside_points_beyond(frames: int, curves: tuple[Path, ...], aside: Path) -> list[int]:
    """Move the rows beyond ``frames`` of each file in ``curves`` to ``aside`` (with the time they were set
    aside, after what it already holds); returns their frames, each once, ascending."""
    lost: list[dict[str, Any]] = []
    for path in curves:
        rows = read_curve(path)
        if any(int(r["frames"]) > frames for r in rows):
            lost += [r for r in rows if int(r["frames"]) > frames and r not in lost]
            write_curve(path, [r for r in rows if int(r["frames"]) <= frames])
    if lost:
        stamp = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
        write_curve(aside, read_curve(aside) + [{**r, "set_aside": stamp} for r in lost], LOST_CURVE_FIELDS)
    return sorted({int(r["frames"]) for r in lost})
