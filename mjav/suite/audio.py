"""The spectrogram sensor of the audio tasks: a scene's acoustic bake, heard by the robot's head.

Sound sources are the scene's goal candidates (``Episode.goal_index`` is the source index), and
receivers the navigable lattice, so one bake per scene serves every episode. Bakes are cached by
content; :func:`prepare_audio` bakes ahead (the trainer calls it in its main process before it starts
the environment workers, so they only read the cache instead of each baking the same scene).
"""
from __future__ import annotations

from typing import Callable

import dm_env
import numpy as np

from mjav.acoustics.points import scene_acoustics
from mjav.sensors.audio import BinauralAudio
from mjav.suite.options import COMMON_OPTIONS, defaults


#: spectrogram_table options: use a baked table if there is one, bake it when missing, never use one
TABLE_MODES = ("auto", "bake", "off")


class SpectrogramSensor:
    """Binaural spectrogram (65, 26, 2) — or the raw waveform (2, 16000) — at the robot's pose."""

    def __init__(self, physics, sound: str = "telephone", output: str = "spectrogram", spacing: float = 0.5,
                 heading_bin_deg: float = 2.0, head: str = "spherical", seed: int = 0, table: str = "auto") -> None:
        if output not in ("spectrogram", "waveform"):
            raise ValueError(f"audio_output must be 'spectrogram' or 'waveform', got {output!r}")
        if table not in TABLE_MODES:
            raise ValueError(f"spectrogram_table must be one of {TABLE_MODES}, got {table!r}")
        self.name = "spectrogram"
        self.output = output
        self.table_mode = table
        self.audio = BinauralAudio(scene_acoustics(physics.bundle, spacing), sound, head=head,
                                   heading_bin_deg=heading_bin_deg, seed=seed)
        self._sound = sound
        self._tables: dict[str, object] = {}  # sound key -> its table or None
        self._attach_table()
        self.source = 0

    def _attach_table(self) -> None:
        if self.output != "spectrogram" or self.table_mode == "off":
            return
        key = self.audio.sound_key
        if key not in self._tables:
            from mjav.sensors.spectrogram_table import spectrogram_table

            self._tables[key] = spectrogram_table(self.audio, build=self.table_mode == "bake", progress=False)
        self.audio.table = self._tables[key]

    def set_episode(self, episode) -> None:
        self.source = int(episode.goal_index)
        if episode.sound != self._sound:
            self.audio.set_sound(episode.sound)
            self._sound = episode.sound
            self._attach_table()

    def observation_spec(self) -> dm_env.specs.Array:
        shape = (65, 26, 2) if self.output == "spectrogram" else (2, 16000)
        return dm_env.specs.Array(shape, np.float32, name="spectrogram")

    def observe(self, physics) -> np.ndarray:
        x, y, yaw = physics.robot_pose()
        if self.output == "spectrogram":
            return self.audio.spectrogram(self.source, (x, y), yaw)
        return self.audio.waveform(self.source, (x, y), yaw)


def spectrogram_factory(kw: dict) -> Callable:
    """Factory physics -> SpectrogramSensor from task kwargs (already merged with their defaults)."""

    def make(physics) -> SpectrogramSensor:
        return SpectrogramSensor(physics, kw["sound"], kw["audio_output"], kw["receiver_spacing"],
                                 kw["heading_bin_deg"], kw["head"], kw["audio_seed"], kw["spectrogram_table"])

    return make


def prepare_audio(scenes, progress: bool = True, spacing: float = 0.5, num_goals: int = 48,
                  table: dict | None = None, num_workers: int = 2) -> list:
    """Bake every scene's acoustics ahead (catalog names, folders or Scenes); with ``table``
    (``sound``, ``head``, ``heading_bin_deg``, ``seed``) also its spectrogram table, verified in full
    (rebuilt if corrupt). Returns the tables (empty without ``table``)."""
    from mjav.scenes.episodes import EpisodeParams
    from mjav.sensors.spectrogram_table import spectrogram_table
    from mjav.suite.physics import scene_bundle

    tables = []
    for ref in scenes:
        acoustics = scene_acoustics(scene_bundle(ref, episode_params=EpisodeParams(num_goals=num_goals)), spacing,
                                    progress=progress)
        if table is not None:
            audio = BinauralAudio(acoustics, table.get("sound", "telephone"), head=table.get("head", "spherical"),
                                  heading_bin_deg=table.get("heading_bin_deg", 2.0), seed=table.get("seed", 0),
                                  cache_size=1)
            tables.append(spectrogram_table(audio, build=True, verify="full", num_workers=num_workers,
                                            progress=progress))
    return tables


def prepare_task_audio(scenes, task_kwargs: dict | None = None, progress: bool = True) -> list:
    """Bake ahead what an audio task with ``task_kwargs`` reads in ``scenes``: the acoustics, and with
    ``spectrogram_table="bake"`` the spectrogram table (the trainer and the benchmark call it once in
    their main process, so their env workers read the cache instead of each baking the same scene)."""
    kw = {**defaults(COMMON_OPTIONS), **(task_kwargs or {})}  # the tasks' COMMON_DEFAULTS
    table = None
    if kw["spectrogram_table"] == "bake" and kw["audio_output"] == "spectrogram" and isinstance(kw["sound"], str):
        table = {"sound": kw["sound"], "head": kw["head"], "heading_bin_deg": kw["heading_bin_deg"], "seed": kw["audio_seed"]}
    return prepare_audio(scenes, progress=progress, spacing=kw["receiver_spacing"], num_goals=kw["num_goals"],
                         table=table)
