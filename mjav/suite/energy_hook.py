"""The energy model as the task sees it: joules per step, an episode's account, an optional budget.

Each observation is charged as one step of the energy model: the motion that led to it (its
duration and the wheels' work), the sensors that were on for it, and the encoders that read them.
The episode's first observation is charged with no motion; the observation after a final stop,
which no policy reads, with the stop's motion only (no sensor on, no decision, no FLOPs).
"""
from __future__ import annotations

import dataclasses
from typing import Callable, Mapping

from mjav.energy import EnergyModel, EnergyProfile, EpisodeEnergy, StepEnergy, wheel_energy_from_sums
from mjav.energy.model import CORE
from mjav.energy.profile import SensorSpec, Source
from mjav.sensors.registry import SensorEnergy


def reference_encoder_flops(depth_size: int = 128, hidden: int = 512, sensors: tuple[str, ...] = ("depth", "spectrogram"),
                            vector_dim: int = 3, num_actions: int = 4,
                            image_flops: Mapping[str, int] | None = None) -> dict[str, int]:
    """FLOPs of the default policy (``mjav/rl/models.py``: SoundSpaces-style encoders, a GRU, an actor head),
    charged when the trainer or evaluator does not pass the counts of the model it runs (scripted policies).

    ``image_flops``: the reference FLOPs of each image observation the policy encodes (512 features each;
    ``SensorInfo.reference_flops``); without it, those of the ``sensors`` among depth (``depth_size``
    squared) and spectrogram (65 x 26 x 2). ``vector_dim`` is the width of the 1-D observations fed to the
    GRU as they are (pointgoal 2, depth_on 1, energy_budget 1).
    """
    if image_flops is None:
        from mjav.sensors.depth import DEPTH, DepthOptions
        from mjav.sensors.spectrogram import SPECTROGRAM, AudioOptions

        image_flops = {"depth": DEPTH.reference_flops(DepthOptions(depth_size=depth_size)),
                       "spectrogram": SPECTROGRAM.reference_flops(AudioOptions())}
        image_flops = {k: v for k, v in image_flops.items() if k in sensors}
    flops = {k: int(v) for k, v in image_flops.items()}
    gru_in = 512 * len(flops) + vector_dim
    flops[CORE] = 2 * 3 * (gru_in * hidden + hidden * hidden) + 2 * hidden * num_actions
    return flops


def with_fallback(profile: EnergyProfile, sensors: list[str], fallback: Mapping[str, SensorEnergy]) -> EnergyProfile:
    """``profile`` with an entry for each of ``sensors`` it lacks that has registry figures (``fallback``)."""
    extra = {}
    for name in sensors:
        figures = fallback.get(name)
        if name not in profile.sensors and figures is not None:
            source = Source(figures.part, figures.source or "estimate", "the sensor registration's figures")
            extra[name] = SensorSpec(name, figures.part, figures.power_w, figures.off_power_w, figures.wakeup_s,
                                     figures.power_w if figures.wakeup_power_w is None else figures.wakeup_power_w,
                                     (source,))
    return dataclasses.replace(profile, sensors={**profile.sensors, **extra}) if extra else profile


class TaskEnergy:
    """Per-episode energy account of one task in one scene.

    Args:
      profile: the robot's energy profile (restricted to the task's sensors: a blind robot has no camera).
      sensors: the task's sensor names (``pointgoal`` included when the task has GPS).
      encoder_flops: FLOPs per forward pass of each sensor's encoder and of the core (``"core"``).
      budget: joules per episode, or None.
      budget_scope: a sensor's name (the budget covers that sensor and its encoder; default ``"depth"``) or
        ``"total"``.
    """

    def __init__(self, profile: EnergyProfile, sensors: list[str], encoder_flops: Mapping[str, int],
                 budget: float | None = None, budget_scope: str = "depth") -> None:
        if not isinstance(budget_scope, str) or not budget_scope:
            raise ValueError(f"energy_budget_scope must be 'total' or a sensor's name, got {budget_scope!r}")
        if budget is not None and not budget > 0:
            raise ValueError(f"energy_budget must be a positive number of joules, got {budget!r}")
        missing = [s for s in sensors if s not in profile.sensors]
        if missing:
            raise ValueError(f"energy profile {profile.name!r} has no figures for sensors {missing}")
        profile = dataclasses.replace(profile, sensors={k: v for k, v in profile.sensors.items() if k in sensors})
        flops = {k: int(v) for k, v in encoder_flops.items() if k in sensors or k == CORE}
        self.model = EnergyModel(profile, flops)
        self.motor = profile.motion.motor
        self.budget = budget
        self.budget_scope = budget_scope
        self.reset()

    def reset(self) -> None:
        self.model.reset()
        self.episode = EpisodeEnergy(sensors=tuple(self.model.profile.sensors))
        self.last: StepEnergy | None = None
        self.spent = 0.0

    @property
    def remaining(self) -> float:
        """Joules left in the budget (inf without one)."""
        return float("inf") if self.budget is None else max(self.budget - self.spent, 0.0)

    def affordable(self) -> bool:
        """Whether the budget allows switching a gated sensor it covers on now."""
        return self.remaining > 0.0

    def step(self, motion, sensors_on: Mapping[str, bool], decision: bool = True) -> StepEnergy:
        """Charge one observation; ``motion`` is the MotionResult that led to it (None at reset).

        ``decision=False`` for the observation after a final stop, which no policy reads: only the
        stop's motion and standby power are charged (``EnergyModel.step``)."""
        if motion is None:
            duration, mech, loss = 0.0, 0.0, 0.0
        else:
            wheels = wheel_energy_from_sums(motion.wheel_mech_energy, motion.wheel_torque_sq, self.motor)
            duration, mech, loss = motion.duration, wheels.mech_j, wheels.copper_loss_j
        on = {k: bool(v) for k, v in sensors_on.items() if k in self.model.profile.sensors}
        step = self.model.step(duration, on, mech, loss, decision=decision)
        self.episode.add(step)
        self.last = step
        self.spent += self.scoped(step)
        return step

    def scoped(self, step: StepEnergy) -> float:
        """The part of a step's energy that the budget counts."""
        if self.budget_scope == "total":
            return step.total
        return step.per_sensor.get(self.budget_scope, 0.0) + step.per_encoder.get(self.budget_scope, 0.0)

    def covers(self, sensor: str) -> bool:
        """Whether the budget counts ``sensor`` (so a spent budget keeps it off when it is gated)."""
        return self.budget is not None and self.budget_scope in ("total", sensor)

    def metrics(self) -> dict[str, float]:
        out = {k: v for k, v in self.episode.as_dict().items() if not k.endswith("_on_rate")}
        if self.budget is not None:
            out["energy_budget_spent"] = self.spent
        return out


def energy_factory(profile: str | None, sensors: list[str], encoder_flops: Mapping[str, int] | None,
                   budget: float | None, budget_scope: str, image_flops: Mapping[str, int] | None = None,
                   fallback: Mapping[str, SensorEnergy] | None = None, vector_dim: int = 3,
                   num_actions: int = 4) -> Callable:
    """A factory physics -> TaskEnergy (one account per scene's physics, like the sensors).

    A sensor the profile does not list is charged its registration's figures (``fallback``). Without
    ``encoder_flops`` the default policy's counts for these sensors are charged (``reference_encoder_flops``
    from ``image_flops``; ``vector_dim`` and ``num_actions`` size its GRU input and head)."""
    loaded = with_fallback(EnergyProfile.load(profile) if profile else EnergyProfile.default(), sensors,
                           fallback or {})
    flops = dict(encoder_flops) if encoder_flops else reference_encoder_flops(
        sensors=tuple(sensors), vector_dim=vector_dim, num_actions=num_actions, image_flops=image_flops)

    def make(physics) -> TaskEnergy:
        return TaskEnergy(loaded, sensors, flops, budget, budget_scope)

    return make
