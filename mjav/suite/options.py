"""The navigation tasks' options as one declarative table: name, default, what is allowed.

:func:`validate_options` checks every option's type and range when a task is built, before any
scene is generated or baked (a typo in ``sound`` used to surface after a 153 s acoustic bake), and
refuses in one line naming the option, its value and what is allowed. Each spec carries a
``group`` (depth, audio, episodes, reward, energy, scene) so the options can later move into small
frozen dataclasses whose ``__post_init__`` runs the same checks.
"""
from __future__ import annotations

import dataclasses
import math
import os
from typing import Any, Callable, Mapping

import numpy as np

from mjav.errors import TaskOptionError


@dataclasses.dataclass(frozen=True)
class OptionSpec:
    """One task option: its default, a predicate on values, and the allowed values in words."""

    name: str
    default: Any
    check: Callable[[Any], bool]
    allowed: str
    group: str


def _is_int(v: Any) -> bool:
    return isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))


def _is_real(v: Any) -> bool:
    return (isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))
            and math.isfinite(float(v)))


def integer(lo: int, hi: int | None = None) -> tuple[Callable[[Any], bool], str]:
    """An int in [lo, hi]."""
    return (lambda v: _is_int(v) and lo <= v and (hi is None or v <= hi),
            f"an integer >= {lo}" + (f" and <= {hi}" if hi is not None else ""))


def real(lo: float | None = None, hi: float | None = None, lo_open: bool = False) -> tuple[Callable, str]:
    """A finite number in (lo or [lo, hi]."""
    def ok(v: Any) -> bool:
        return _is_real(v) and (lo is None or (v > lo if lo_open else v >= lo)) and (hi is None or v <= hi)

    bounds = ([f"{'>' if lo_open else '>='} {lo}"] if lo is not None else []) + ([f"<= {hi}"] if hi is not None else [])
    return ok, "a finite number" + (" " + " and ".join(bounds) if bounds else "")


def choice(*values: Any) -> tuple[Callable[[Any], bool], str]:
    """One of ``values``."""
    return (lambda v: isinstance(v, (str, type(None), bool)) and v in values,
            "one of " + ", ".join(repr(v) for v in values))


def optional(spec: tuple[Callable, str]) -> tuple[Callable[[Any], bool], str]:
    """None or ``spec``."""
    return (lambda v: v is None or spec[0](v)), f"None or {spec[1]}"


def _path_like(v: Any) -> bool:
    return isinstance(v, (str, os.PathLike)) and str(v) != ""


def _scene_ref(v: Any) -> bool:
    from mjav.scenes.scene import Scene

    return _path_like(v) or isinstance(v, Scene)


def _scene_option(v: Any) -> bool:
    if isinstance(v, (list, tuple)):
        return len(v) > 0 and all(_scene_ref(r) for r in v)
    return v is None or _scene_ref(v)


def _sound_option(v: Any) -> bool:
    from mjav.sensors.audio import sound_names

    if isinstance(v, np.ndarray):  # BinauralAudio plays a 1-D float array too
        return v.ndim == 1 and v.size > 0 and np.issubdtype(v.dtype, np.number) and bool(np.isfinite(v).all())
    return isinstance(v, str) and v in sound_names()


def _sound_allowed() -> str:
    from mjav.sensors.audio import sound_names

    return "a shipped sound: " + ", ".join(sound_names()) + " (or a finite 1-D array of 16 kHz samples)"


def _mapping_of_ints(v: Any) -> bool:
    return isinstance(v, Mapping) and all(isinstance(k, str) and _is_int(n) and n >= 0 for k, n in v.items())


def _depth_noise(v: Any) -> bool:
    from mjav.sensors.depth import DepthNoise

    return v is None or isinstance(v, (DepthNoise, Mapping))


# receiver_spacing: the bake grows with 1/spacing^2 (0.5 m: room_0's 67 receivers); below 0.25 m
# (4x the receivers) a bake takes tens of minutes, and 0 put a receiver in every 5 cm grid cell.
_S = OptionSpec
COMMON_OPTIONS: tuple[OptionSpec, ...] = (
    _S("scene", None, _scene_option, "None, a catalog name, a scene folder, a Scene, or a non-empty list of them",
       "scene"),
    _S("split", "train", *choice("train", "val", "test"), "scene"),
    _S("path", None, lambda v: v is None or _path_like(v), "None or a mesh file path", "scene"),
    _S("up_axis", "z", *choice("x", "y", "z", "-x", "-y", "-z"), "scene"),
    _S("scale", 1.0, *real(0.0, lo_open=True), "scene"),
    _S("seed", 0, *integer(0), "episodes"),
    _S("episode_sampling", None, *choice(None, "random", "fixed"), "episodes"),
    _S("num_episodes", 1000, *integer(1), "episodes"),
    _S("episode_offset", 0, *integer(0), "episodes"),
    _S("episode_stride", 1, *integer(1), "episodes"),
    _S("episodes_path", None, lambda v: v is None or _path_like(v), "None or a file path", "episodes"),
    _S("max_steps", 500, *integer(1), "episodes"),
    _S("num_goals", 48, *integer(1), "episodes"),
    _S("min_geodesic", 1.0, *real(0.0), "episodes"),
    _S("max_geodesic", 12.0, *real(0.0, lo_open=True), "episodes"),
    _S("success_distance", 0.2, *real(0.0, lo_open=True), "reward"),
    _S("slack_reward", -0.01, *real(), "reward"),
    _S("success_reward", 10.0, *real(), "reward"),
    _S("depth_size", 128, *integer(1, 2048), "depth"),
    _S("depth_noise", None, _depth_noise, "None, a DepthNoise or a dict of its fields", "depth"),
    # with the episode id it seeds each episode's depth noise, the same in every env
    _S("depth_noise_seed", 0, *integer(0), "depth"),
    _S("energy_profile", None, lambda v: v is None or _path_like(v), "None, a shipped profile name or a YAML path",
       "energy"),
    _S("encoder_flops", None, lambda v: v is None or _mapping_of_ints(v), "None or a dict sensor -> FLOPs (int >= 0)",
       "energy"),
    _S("energy_budget", None, *optional(real(0.0, lo_open=True)), "energy"),
    _S("energy_budget_scope", "depth", *choice("depth", "total"), "energy"),
    _S("energy_reward_scale", 0.0, *real(), "energy"),  # reward += scale * joules: negative prices energy
    _S("sound", "telephone", _sound_option, "", "audio"),
    _S("receiver_spacing", 0.5, *real(0.25, 5.0), "audio"),
    _S("heading_bin_deg", 2.0, *real(0.0, 360.0, lo_open=True), "audio"),
    _S("head", "spherical", *choice("spherical", "kemar", "none", "omni"), "audio"),
    _S("audio_output", "spectrogram", *choice("spectrogram", "waveform"), "audio"),
    _S("audio_seed", 0, *integer(0), "audio"),
    _S("spectrogram_table", "auto", *choice("auto", "bake", "off"), "audio"),
)
GATED_OPTIONS: tuple[OptionSpec, ...] = (
    _S("depth_period", 1, *integer(1), "depth"),
    _S("depth_penalty", -0.3, *real(), "reward"),
    _S("first_depth_on", True, lambda v: isinstance(v, (bool, np.bool_)), "True or False", "depth"),
)


def defaults(specs: tuple[OptionSpec, ...]) -> dict[str, Any]:
    """name -> default of ``specs``."""
    return {s.name: s.default for s in specs}


def validate_options(kw: Mapping[str, Any], specs: tuple[OptionSpec, ...], task: str) -> dict[str, Any]:
    """``kw`` merged over the defaults of ``specs``, after checking every option.

    Raises TaskOptionError (a ValueError and a TypeError) naming the task, the option, its value
    and what is allowed: for unknown names, wrong types, out-of-range values and inconsistent pairs.
    """
    by_name = {s.name: s for s in specs}
    unknown = sorted(set(kw) - set(by_name))
    if unknown:
        raise TaskOptionError(f"task {task!r}: unknown task_kwargs {unknown}; it takes {sorted(by_name)}")
    for name, value in kw.items():
        spec = by_name[name]
        if not spec.check(value):
            allowed = spec.allowed or (_sound_allowed() if name == "sound" else "")
            raise TaskOptionError(f"task {task!r}: option {name}={value!r} is not allowed; it must be {allowed}")
    merged = {**defaults(specs), **kw}
    if merged["max_geodesic"] <= merged["min_geodesic"]:
        raise TaskOptionError(f"task {task!r}: option max_geodesic={merged['max_geodesic']!r} must exceed "
                              f"min_geodesic={merged['min_geodesic']!r}")
    if isinstance(merged["depth_noise"], Mapping):
        from mjav.sensors.depth import DepthNoise

        fields = {f.name for f in dataclasses.fields(DepthNoise)}
        if set(merged["depth_noise"]) - fields:
            raise TaskOptionError(f"task {task!r}: option depth_noise has unknown fields "
                                  f"{sorted(set(merged['depth_noise']) - fields)}; DepthNoise takes {sorted(fields)}")
    return merged
