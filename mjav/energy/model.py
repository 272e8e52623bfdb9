"""Energy per step and per episode, in joules: sensing + compute + motion, with per-sensor parts.

Per step of simulated duration ``t = duration_s + profile.decision_period_s``:

* sensing: each sensor's ``power_w * t`` while on, ``off_power_w * t`` while off, plus its
  wake-up energy on a step where it is switched on after being off;
* compute: ``idle_power_w * t`` plus ``joules_per_flop *`` the FLOPs run this step: the ``core``
  (recurrent trunk and heads, always run) and the encoder of each sensor that is on (a switched-off
  sensor's encoder is skipped);
* motion: ``(wheel mechanical work / drivetrain efficiency + copper loss) / driver efficiency``
  plus ``base_power_w * t``.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from mjav.energy.errors import EnergyInputError
from mjav.energy.profile import EnergyProfile

CORE = "core"  # key of ``encoder_flops`` for the part of the policy that runs every step


@dataclass(frozen=True)
class StepEnergy:
    """Energy of one step [J], by component and by sensor."""

    duration_s: float
    sensing: float
    compute: float
    motion: float
    per_sensor: Mapping[str, float]  # sensing energy of each sensor, wake-up included
    per_encoder: Mapping[str, float]  # FLOP energy of each sensor's encoder (0 when it is off)
    sensors_on: Mapping[str, bool]
    woke: tuple[str, ...] = ()  # sensors switched on this step after being off

    @property
    def total(self) -> float:
        """sensing + compute + motion."""
        return self.sensing + self.compute + self.motion


@dataclass
class EpisodeEnergy:
    """Sums of an episode's steps; ``as_dict()`` gives the metrics logged per episode."""

    sensors: tuple[str, ...] = ()
    steps: int = 0
    duration_s: float = 0.0
    sensing: float = 0.0
    compute: float = 0.0
    motion: float = 0.0
    per_sensor: dict[str, float] = field(default_factory=dict)
    per_encoder: dict[str, float] = field(default_factory=dict)
    on_steps: dict[str, int] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in self.sensors:
            self.per_sensor.setdefault(name, 0.0)
            self.per_encoder.setdefault(name, 0.0)
            self.on_steps.setdefault(name, 0)

    def add(self, step: StepEnergy) -> None:
        """Add one step."""
        self.steps += 1
        self.duration_s += step.duration_s
        self.sensing += step.sensing
        self.compute += step.compute
        self.motion += step.motion
        for name, joules in step.per_sensor.items():
            self.per_sensor[name] = self.per_sensor.get(name, 0.0) + joules
        for name, joules in step.per_encoder.items():
            self.per_encoder[name] = self.per_encoder.get(name, 0.0) + joules
        for name, on in step.sensors_on.items():
            self.on_steps[name] = self.on_steps.get(name, 0) + int(on)

    @property
    def total(self) -> float:
        """sensing + compute + motion [J]."""
        return self.sensing + self.compute + self.motion

    @property
    def mean_power_w(self) -> float:
        """Total energy over simulated time [W] (0 for an empty episode)."""
        return self.total / self.duration_s if self.duration_s > 0 else 0.0

    def as_dict(self) -> dict[str, float]:
        """``energy_joules``, ``energy_sensing|compute|motion``, ``energy_<sensor>`` and ``<sensor>_on_rate``.

        ``energy_<sensor>`` is what that sensor costs: its sensing energy plus its encoder's FLOPs.
        """
        out = {"energy_joules": self.total, "energy_sensing": self.sensing, "energy_compute": self.compute,
               "energy_motion": self.motion}
        for name in self.per_sensor:
            out[f"energy_{name}"] = self.per_sensor[name] + self.per_encoder.get(name, 0.0)
        for name, n in self.on_steps.items():
            out[f"{name}_on_rate"] = n / self.steps if self.steps else 0.0
        return out


class EnergyModel:
    """Turns what happened in a step (duration, sensors on, wheel work) into joules for a profile."""

    def __init__(self, profile: EnergyProfile, encoder_flops: Mapping[str, int] | None = None):
        """``encoder_flops`` maps sensor names (and ``"core"``) to FLOPs per forward pass (``count_flops``)."""
        self.profile = profile
        flops = dict(encoder_flops or {})
        known = set(profile.sensors) | {CORE}
        for name, value in flops.items():
            if name not in known:
                raise EnergyInputError(f"encoder_flops: unknown name {name!r} (profile {profile.name!r} has "
                                       f"{', '.join(sorted(known))})")
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise EnergyInputError(f"encoder_flops[{name!r}] must be an int >= 0, got {value!r}")
        self.encoder_flops = flops
        self._prev_on: dict[str, bool] = {}
        self.reset()

    def reset(self, sensors_on: Mapping[str, bool] | None = None) -> None:
        """Start an episode; ``sensors_on`` is the state before its first step (default: all off)."""
        self._prev_on = self._resolve(sensors_on, default=False)

    def episode(self, sensors_on: Mapping[str, bool] | None = None) -> EpisodeEnergy:
        """``reset()`` and a fresh accumulator for the new episode."""
        self.reset(sensors_on)
        return EpisodeEnergy(sensors=tuple(self.profile.sensors))

    def step(self, duration_s: float, sensors_on: Mapping[str, bool] | None = None,
             wheel_mech_energy_j: float = 0.0, wheel_copper_loss_j: float = 0.0, *,
             decision: bool = True) -> StepEnergy:
        """Energy of one step of simulated ``duration_s`` (the action's; the decision period is added).

        Sensors missing from ``sensors_on`` are on (list only the ones the agent switches).
        Wheel energies come from ``wheel_energy`` / ``WheelEnergyMeter.result`` (0 for a stop).
        ``decision=False`` charges a step whose observation no policy reads (the one after a final
        stop): no decision period, no core or encoder FLOPs, only the motion and standby power.
        """
        for label, value in (("duration_s", duration_s), ("wheel_mech_energy_j", wheel_mech_energy_j),
                             ("wheel_copper_loss_j", wheel_copper_loss_j)):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
                    or value < 0:
                raise EnergyInputError(f"EnergyModel.step: {label} must be a finite number >= 0, got {value!r}")
        p = self.profile
        t = float(duration_s) + (p.decision_period_s if decision else 0.0)
        on = self._resolve(sensors_on, default=True)
        jpf = p.compute.joules_per_flop
        per_sensor, per_encoder, woke = {}, {}, []
        for name, spec in p.sensors.items():
            joules = (spec.power_w if on[name] else spec.off_power_w) * t
            if on[name] and not self._prev_on[name]:
                joules += spec.wakeup_energy_j
                woke.append(name)
            per_sensor[name] = joules
            per_encoder[name] = self.encoder_flops.get(name, 0) * jpf if on[name] and decision else 0.0
        core = self.encoder_flops.get(CORE, 0) * jpf if decision else 0.0
        compute = p.compute.idle_power_w * t + core + sum(per_encoder.values())
        m = p.motion
        motion = (wheel_mech_energy_j / m.drivetrain_efficiency + wheel_copper_loss_j) / m.driver_efficiency \
            + m.base_power_w * t
        self._prev_on = on
        return StepEnergy(duration_s=t, sensing=sum(per_sensor.values()), compute=compute, motion=motion,
                          per_sensor=per_sensor, per_encoder=per_encoder, sensors_on=on, woke=tuple(woke))

    def _resolve(self, sensors_on: Mapping[str, bool] | None, default: bool) -> dict[str, bool]:
        given = dict(sensors_on or {})
        unknown = [k for k in given if k not in self.profile.sensors]
        if unknown:
            raise EnergyInputError(f"sensors_on: unknown sensor {unknown[0]!r} (profile {self.profile.name!r} has "
                                   f"{', '.join(self.profile.sensors)})")
        out = {}
        for name in self.profile.sensors:
            value = given.get(name, default)
            if not (isinstance(value, (bool, np.bool_)) or (isinstance(value, (int, np.integer)) and value in (0, 1))):
                raise EnergyInputError(f"sensors_on[{name!r}] must be a bool, got {value!r}")
            out[name] = bool(value)
        return out

