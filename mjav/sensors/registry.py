"""The sensor registry: one registration per sensor, and everything the task, the energy model and the
policy need to know about it.

A sensor module registers itself at import (``register_sensor(SensorInfo(...))``); the suite's task
module imports the sensors its tasks use, so importing :mod:`mjav.suite` registers them all. A
registration names:

* ``options``: its option group (an :class:`mjav.options.OptionGroup`), taken by the tasks that use it;
* ``make(options, physics)``: a Sensor for one scene's physics (built lazily, one per scene);
* ``spec(options)``: its observation spec, known before any scene is built (the energy model and the
  reference encoder FLOPs are sized from it);
* ``prepare(options, bundles, progress, episodes)``: optional work done once, ahead, in the main process for
  the scene bundles a task will use (the spectrogram's acoustic bake), so env workers only read caches;
  ``episodes`` is the fixed episode list the envs will play, or None when they draw at random;
* the per-episode hook is the sensor's own ``set_episode(episode)`` method, if it has one
  (:class:`mjav.sensors.base.Sensor`), called by the task at every reset;
* ``modality`` (``"image"``: (H, W, C), encoded by a CNN; ``"vector"``: fed as it is) and ``label``
  (its name in the tables' "Sensor Modality" column);
* ``energy``: figures used when an energy profile has no entry for it, and ``encoder``: the default
  policy's CNN for it (layout and input scale), from which its reference FLOPs follow.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import dm_env

#: kernels and strides of the three convolutions of the default policy's CNN (mjav.rl.encoders.conv_stack)
Layout = tuple[tuple[int, int, int], tuple[int, int, int]]
#: output channels of those three convolutions
CONV_CHANNELS = (32, 64, 64)


@dataclass(frozen=True)
class SensorEnergy:
    """A sensor's power figures for profiles that do not list it (``mjav.energy.SensorSpec`` fields)."""

    part: str
    power_w: float
    off_power_w: float = 0.0
    wakeup_s: float = 0.0
    wakeup_power_w: float | None = None  # None: power_w
    source: str = ""  # where the figures come from ("estimate" when no datasheet gives them)


@dataclass(frozen=True)
class EncoderDefaults:
    """The default policy's CNN for an image observation: its layout and the scale applied to its input.

    ``small_layout`` is used instead of ``layout`` when the image is under ``small_below`` pixels on a
    side (the spectrogram's 26 time bins)."""

    layout: Layout
    scale: float = 1.0
    small_layout: Layout | None = None
    small_below: int = 30

    def layout_for(self, shape_chw: tuple[int, ...]) -> Layout:
        """The layout for a (C, H, W) input."""
        small = self.small_layout is not None and min(shape_chw[1:]) < self.small_below
        return self.small_layout if small else self.layout


@dataclass(frozen=True)
class SensorInfo:
    """One registered sensor (see the module docstring for each field)."""

    name: str
    options: type
    make: Callable[[Any, Any], Any]
    spec: Callable[[Any], dm_env.specs.Array]
    modality: str
    label: str
    energy: SensorEnergy | None = None
    encoder: EncoderDefaults | None = None
    prepare: Callable[..., Any] | None = None

    def __post_init__(self) -> None:
        if self.modality not in ("image", "vector"):
            raise ValueError(f"sensor {self.name!r}: modality must be 'image' or 'vector', got {self.modality!r}")
        if self.modality == "image" and self.encoder is None:
            raise ValueError(f"sensor {self.name!r}: an image sensor needs EncoderDefaults for the policy")

    def factory(self, options: Any) -> Callable[[Any], Any]:
        """physics -> Sensor, with these options."""
        return lambda physics: self.make(options, physics)

    def shape_chw(self, options: Any) -> tuple[int, ...]:
        """The observation's shape as the policy sees it: images (C, H, W), the rest flat."""
        shape = tuple(self.spec(options).shape)
        return (shape[2], shape[0], shape[1]) if len(shape) == 3 else shape

    def reference_flops(self, options: Any, out_features: int = 512) -> int:
        """FLOPs (2 per multiply-add) of the default policy's encoder of this observation (0 for vectors)."""
        if self.encoder is None:
            return 0
        shape = self.shape_chw(options)
        kernels, strides = self.encoder.layout_for(shape)
        return conv_stack_flops(shape, list(zip(CONV_CHANNELS, kernels, strides)), out_features)


def conv_stack_flops(in_shape: tuple[int, ...], layers: list[tuple[int, int, int]], out_features: int) -> int:
    """FLOPs (2 per multiply-add) of conv layers (out_channels, kernel, stride) + ReLU and a linear layer."""
    c, h, w = in_shape
    flops = 0
    for out_c, k, s in layers:
        h, w = (h - k) // s + 1, (w - k) // s + 1
        flops += 2 * c * k * k * out_c * h * w
        c = out_c
    return flops + 2 * c * h * w * out_features


SENSORS: dict[str, SensorInfo] = {}


def register_sensor(info: SensorInfo) -> SensorInfo:
    """Add ``info`` under its name (registering the same name twice is a bug, refused)."""
    old = SENSORS.get(info.name)
    if old is not None and old.make is not info.make:
        raise ValueError(f"sensor {info.name!r} is registered twice ({old.make.__module__} and {info.make.__module__})")
    SENSORS[info.name] = info
    return info


def sensor_info(name: str) -> SensorInfo:
    """The registration of sensor ``name``; KeyError listing the registered ones."""
    try:
        return SENSORS[name]
    except KeyError:
        raise KeyError(f"no sensor named {name!r} is registered (registered: {', '.join(SENSORS) or 'none'}; "
                       "import its module, e.g. via mjav.suite)") from None


def sensor_for(options: Any) -> SensorInfo:
    """The registered sensor whose option group ``options`` is an instance of; LookupError if none."""
    found = [info for info in SENSORS.values() if type(options) is info.options]
    if len(found) != 1:
        raise LookupError(f"{type(options).__name__} is the option group of {len(found)} registered sensors "
                          f"({', '.join(i.name for i in found) or 'none'}), not one")
    return found[0]
