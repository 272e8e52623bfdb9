"""The spectrogram sensor of the audio tasks: a scene's acoustic bake, heard by the robot's head.

Sound sources are the scene's goal candidates (``Episode.goal_index`` is the source index), and
receivers the navigable lattice, so one bake per scene serves every episode. Bakes are cached by
content, one file per source; the registration's ``prepare`` bakes ahead (the trainer calls it in its main
process before it starts the environment workers, so they only read the cache instead of each baking
the same scene; an evaluation's fixed episodes bake only their own sources), and a sensor bakes a
source nobody baked ahead when an episode first plays it.
The binaural engine (:mod:`mjav.sensors.audio`) is imported only when heard.
"""
from __future__ import annotations

import weakref
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Sequence

import dm_env
import numpy as np

from mjav.acoustics.points import scene_acoustics  # 37 ms after mjav.suite: the tracer's code only
from mjav.options import OptionGroup, choice, integer, option, real
from mjav.paths import ASSETS_DIR
from mjav.sensors.registry import EncoderDefaults, SensorEnergy, SensorInfo, register_sensor

if TYPE_CHECKING:
    from mjav.sensors.audio import BinauralAudio

#: spectrogram_table options: use a baked table if there is one, bake it when missing, never use one
TABLE_MODES = ("auto", "bake", "off")


class SpectrogramSensor:
    """Binaural spectrogram (65, 26, 2) — or the raw waveform (2, 16000) — at the robot's pose, of ``sound``
    played at the episode's goal."""

    def __init__(self, physics, sound: str = "telephone", output: str = "spectrogram", spacing: float = 0.5,
                 heading_bin_deg: float = 2.0, head: str = "spherical", seed: int = 0, table: str = "auto") -> None:
        if output not in ("spectrogram", "waveform"):
            raise ValueError(f"audio_output must be 'spectrogram' or 'waveform', got {output!r}")
        if table not in TABLE_MODES:
            raise ValueError(f"spectrogram_table must be one of {TABLE_MODES}, got {table!r}")
        self.name = "spectrogram"
        self.output = output
        self.table_mode = table
        # nothing baked ahead here: an episode's source is baked (in this process) when first heard, unless
        # the prepare hook (or mjav-bake) baked it before
        self._shared = _scene_audio(scene_acoustics(physics.bundle, spacing, ahead=()), sound, head,
                                    heading_bin_deg, seed, table)
        self._sound, self._sound_key = sound, None
        self.source = 0
        self._play()  # the sound's table is attached (or baked, with table="bake") at construction

    @property
    def audio(self) -> BinauralAudio:
        """The scene's binaural engine, playing this sensor's sound. The sensors of one process share one
        engine per scene (its bake, renderer and caches; the observations are pure functions of sound,
        source, receiver and heading bin), and switch its sound when theirs differs."""
        return self._play()

    def _play(self) -> BinauralAudio:
        audio = self._shared.audio
        if audio.sound_key != self._sound_key:
            audio.set_sound(self._sound)
            self._sound_key = audio.sound_key
            self._attach_table(audio)
        return audio

    def _attach_table(self, audio) -> None:
        if self.output != "spectrogram" or self.table_mode == "off":
            return
        tables = self._shared.tables
        if audio.sound_key not in tables:
            from mjav.sensors.spectrogram_table import spectrogram_table

            tables[audio.sound_key] = spectrogram_table(audio, build=self.table_mode == "bake", progress=False)
        audio.table = tables[audio.sound_key]

    def set_episode(self, episode) -> None:
        # the goal is the episode's; the sound is the sensor's own option in every episode (an episode's
        # ``sound`` field records its sampler's, "telephone" in every shipped set: following it made
        # ``sound="alarm"`` play the telephone from the first reset on)
        self.source = int(episode.goal_index)

    def observation_spec(self) -> dm_env.specs.Array:
        return _spec(self.output)

    def observe(self, physics) -> np.ndarray:
        x, y, yaw = physics.robot_pose()
        audio = self._play()
        if self.output == "spectrogram":
            return audio.spectrogram(self.source, (x, y), yaw)
        return audio.waveform(self.source, (x, y), yaw)


class _SceneAudio:
    """One scene's binaural engine and its spectrogram tables by sound key, shared by a process's sensors."""

    def __init__(self, audio) -> None:
        self.audio, self.tables = audio, {}


#: the engines of this process by (bake, head, heading bin, seed, table mode), while a sensor uses them
#: (a sensor with tables off never reads one another attached); an entry holds its bake, so the bake's
#: id is not reused while the entry lives
_SHARED: weakref.WeakValueDictionary = weakref.WeakValueDictionary()


def _scene_audio(bake, sound, head: str, heading_bin_deg: float, seed: int, table: str) -> _SceneAudio:
    from mjav.sensors.audio import BinauralAudio

    key = (id(bake), head, float(heading_bin_deg), int(seed), table)
    entry = _SHARED.get(key)
    if entry is None or entry.audio.bake is not bake:
        entry = _SHARED[key] = _SceneAudio(BinauralAudio(bake, sound, head=head, heading_bin_deg=heading_bin_deg,
                                                         seed=seed))
    return entry


def _spec(output: str) -> dm_env.specs.Array:
    shape = (65, 26, 2) if output == "spectrogram" else (2, 16000)
    return dm_env.specs.Array(shape, np.float32, name="spectrogram")


# ---------------------------------------------------------------------- registration
def _sound_names() -> list[str]:
    return sorted(p.stem for p in (ASSETS_DIR / "sounds").glob("*.wav"))  # as mjav.sensors.audio.sound_names


def _sound_option(v: Any) -> bool:
    if isinstance(v, np.ndarray):  # BinauralAudio plays a 1-D float array too
        return v.ndim == 1 and v.size > 0 and np.issubdtype(v.dtype, np.number) and bool(np.isfinite(v).all())
    return isinstance(v, str) and v in _sound_names()


def _sound_allowed() -> str:
    return "a shipped sound: " + ", ".join(_sound_names()) + " (or a finite 1-D array of 16 kHz samples)"


@dataclass(frozen=True)
class AudioOptions(OptionGroup):
    """Options of the spectrogram sensor: the sound, the bake's receiver lattice, the head, the output."""

    group = "audio"
    sound: Any = option("telephone", (_sound_option, _sound_allowed))
    # the bake grows with 1/spacing^2 (0.5 m: room_0's 67 receivers); below 0.25 m (4x the receivers) a
    # bake takes tens of minutes, and 0 put a receiver in every 5 cm grid cell
    receiver_spacing: float = option(0.5, real(0.25, 5.0))
    heading_bin_deg: float = option(2.0, real(0.0, 360.0, lo_open=True))
    head: str = option("spherical", choice("spherical", "kemar", "none", "omni"))
    audio_output: str = option("spectrogram", choice("spectrogram", "waveform"))
    audio_seed: int = option(0, integer(0))
    spectrogram_table: str = option("auto", choice(*TABLE_MODES))

    def table_key(self) -> dict | None:
        """What the spectrogram table of these options is keyed by, when ``spectrogram_table="bake"``
        asks to bake it ahead (a table is only used for the spectrogram of a shipped sound)."""
        if self.spectrogram_table == "bake" and self.audio_output == "spectrogram" and isinstance(self.sound, str):
            return {"sound": self.sound, "head": self.head, "heading_bin_deg": self.heading_bin_deg,
                    "seed": self.audio_seed}
        return None


def _make(o: AudioOptions, physics) -> SpectrogramSensor:
    return SpectrogramSensor(physics, o.sound, o.audio_output, o.receiver_spacing, o.heading_bin_deg, o.head,
                             o.audio_seed, o.spectrogram_table)


def prepare_bundles(o: AudioOptions, bundles: list, progress: bool = True, num_workers: int = 2,
                    episodes: Sequence[Any] | None = None) -> list:
    """Bake every bundle's acoustics ahead (the sources of ``episodes`` only, when given: a fixed set)
    and, when ``o`` asks for it, its spectrogram table (every source), verified in full (rebuilt if
    corrupt). Returns the tables (empty unless ``spectrogram_table="bake"``)."""
    from mjav.sensors.audio import BinauralAudio
    from mjav.sensors.spectrogram_table import spectrogram_table

    table, tables = o.table_key(), []
    for bundle in bundles:
        ahead = None
        if episodes is not None and table is None:
            ahead = sorted({int(e.goal_index) for e in episodes if e.scene == bundle.scene.name})
        acoustics = scene_acoustics(bundle, o.receiver_spacing, progress=progress, num_workers=num_workers,
                                    ahead=ahead)
        if table is not None:
            audio = BinauralAudio(acoustics, table["sound"], head=table["head"],
                                  heading_bin_deg=table["heading_bin_deg"], seed=table["seed"], cache_size=1)
            tables.append(spectrogram_table(audio, build=True, verify="full", num_workers=num_workers,
                                            progress=progress))
    return tables


SPECTROGRAM = register_sensor(SensorInfo(
    name="spectrogram", options=AudioOptions, make=_make, spec=lambda o: _spec(o.audio_output),
    modality="image", label="Audio", prepare=prepare_bundles,
    energy=SensorEnergy("2x TDK InvenSense ICS-43434 I2S MEMS microphones at 3.3 V", 0.003234, 0.0000792, 0.0015,
                        None, "the jetson_orin_nano profile's figures (assets/energy/jetson_orin_nano.yaml)"),
    # the small layout for inputs under 30 bins on a side (the 26 time bins), the large one otherwise
    encoder=EncoderDefaults(layout=((8, 4, 3), (4, 2, 1)), small_layout=((5, 3, 3), (2, 2, 1))),
))
