"""The points a scene is baked at, and its bake: the one definition for the audio sensor and ``mjav-bake``.

Source ``i`` is the scene's goal candidate ``i`` (``Episode.goal_index``), at ``source_height``
above the floor; receivers (the robot's ears) are the navigable lattice at ``spacing``, at
``ear_height``. The sensor (``mjav.sensors.spectrogram``), the trainer's pre-bake and ``mjav-bake``
(``mjav.cli.bake_main``) all bake through :func:`scene_acoustics`, so they name the same cache folder.
Only scenes-level modules are imported here (the navigation grid and the goal candidates).
"""
from __future__ import annotations

from typing import Iterable, Protocol

import numpy as np

from mjav.acoustics.bake import AcousticParams, bake
from mjav.acoustics.response import AcousticBake
from mjav.scenes.episodes import goal_candidates
from mjav.scenes.navgrid import NavGrid
from mjav.scenes.scene import Scene


class NavigableScene(Protocol):
    """A scene with its navigation grid and goal candidates (``mjav.suite.physics.SceneBundle`` is one)."""

    scene: Scene
    navgrid: NavGrid
    goals: np.ndarray


def scene_points(scene: Scene, spacing: float = 0.5, params: AcousticParams | None = None, *,
                 grid: NavGrid | None = None, goals: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(S, 3) sources and (R, 3) receivers of ``scene``: its goal candidates and its navgrid lattice.

    ``grid`` and ``goals`` (a scene bundle's ``navgrid`` and ``goals``) are built with their default
    parameters when not given, which are the suite's defaults (``NavGridParams()``, 48 goals).
    """
    params = params or AcousticParams()
    grid = NavGrid.build(scene) if grid is None else grid
    rec_xy = grid.sample_points(spacing)
    src_xy = goal_candidates(grid) if goals is None else goals
    z0 = scene.floor_height
    return (np.c_[src_xy, np.full(len(src_xy), z0 + params.source_height)],
            np.c_[rec_xy, np.full(len(rec_xy), z0 + params.ear_height)])


def scene_acoustics(bundle: NavigableScene, spacing: float = 0.5, params: AcousticParams | None = None,
                    progress: bool = True, num_workers: int = 2, ahead: Iterable[int] | None = None) -> AcousticBake:
    """The (cached) acoustic bake of a scene bundle: its goal candidates x its receiver lattice.

    The goal candidates of ``ahead`` (all: None) are baked now if missing, in parallel; any other when
    an episode first plays it (``mjav.acoustics.bake.bake``)."""
    params = params or AcousticParams()
    sources, ears = scene_points(bundle.scene, spacing, params, grid=bundle.navgrid, goals=bundle.goals)
    # the bake's workers are plain subprocesses (mjav.parallel), so a daemonic env worker, a notebook
    # or an unguarded script bakes in parallel too
    return bake(bundle.scene, sources, ears, params, progress=progress, num_workers=num_workers, ahead=ahead)
