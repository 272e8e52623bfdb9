"""Audio helpers of the suite: baking the audio tasks' scenes ahead (the trainer's and the benchmark's
pre-bake), and the old import paths of the spectrogram sensor.

``SpectrogramSensor``, ``scene_acoustics`` and ``TABLE_MODES`` live in :mod:`mjav.sensors.spectrogram`
(the sensor's registration, with its options ``AudioOptions`` and its ``prepare`` hook); they are
re-exported here for code that imports them from ``mjav.suite.audio``.
"""
from __future__ import annotations

from typing import Callable

from mjav.sensors.spectrogram import TABLE_MODES, AudioOptions, SpectrogramSensor, prepare_bundles, scene_acoustics

__all__ = ["TABLE_MODES", "SpectrogramSensor", "prepare_audio", "scene_acoustics",
           "spectrogram_factory"]


def spectrogram_factory(kw: dict) -> Callable:
    """Factory physics -> SpectrogramSensor from flat task kwargs (unknown keys ignored, defaults filled)."""
    options = AudioOptions(**{k: v for k, v in kw.items() if k in AudioOptions.names()})
    return lambda physics: SpectrogramSensor(physics, options.sound, options.audio_output, options.receiver_spacing,
                                             options.heading_bin_deg, options.head, options.audio_seed,
                                             options.spectrogram_table)


def prepare_audio(scenes, progress: bool = True, spacing: float = 0.5, num_goals: int = 48,
                  table: dict | None = None, num_workers: int = 2) -> list:
    """Bake every scene's acoustics ahead (catalog names, folders or Scenes); with ``table``
    (``sound``, ``head``, ``heading_bin_deg``, ``seed``) also its spectrogram table, verified in full
    (rebuilt if corrupt). Returns the tables (empty without ``table``)."""
    from mjav.scenes.episodes import EpisodeParams
    from mjav.suite.physics import scene_bundle

    t = table or {}
    options = AudioOptions(receiver_spacing=spacing, sound=t.get("sound", "telephone"),
                           head=t.get("head", "spherical"), heading_bin_deg=t.get("heading_bin_deg", 2.0),
                           audio_seed=t.get("seed", 0), spectrogram_table="bake" if table is not None else "auto")
    bundles = (scene_bundle(ref, episode_params=EpisodeParams(num_goals=num_goals)) for ref in scenes)
    return prepare_bundles(options, bundles, progress=progress, num_workers=num_workers)
