"""The navigation tasks' option groups: scene, episodes, reward, energy and gate.

Each group is a small frozen dataclass (:class:`mjav.options.OptionGroup`) whose ``__post_init__``
checks every option's type and range, so a task is refused before any scene is generated or baked (a
typo in ``sound`` used to surface after a 153 s acoustic bake), in one line naming the task, the option,
its value and what is allowed. The sensors' own groups live with their sensors (``DepthOptions`` in
:mod:`mjav.sensors.depth`, ``AudioOptions`` in :mod:`mjav.sensors.spectrogram`, ...). A task factory
takes the groups it uses as parameters (``mjav.suite.navigation_tasks``), so its signature is its
option list and a key none of them takes fails with that task's own list.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

from mjav.errors import TaskOptionError
from mjav.options import OptionGroup, OptionSpec, _is_int, choice, flag, integer, option, optional, path_like, real
from mjav.sensors.depth import DepthOptions
from mjav.sensors.spectrogram import AudioOptions

__all__ = ["COMMON_OPTIONS", "EnergyOptions", "EpisodeOptions", "GATED_OPTIONS", "GateOptions", "OptionSpec",
           "RewardOptions", "SceneOptions", "defaults"]


def _scene_ref(v: Any) -> bool:
    from mjav.scenes.scene import Scene

    return path_like(v) or isinstance(v, Scene)


def _scene_option(v: Any) -> bool:
    if isinstance(v, (list, tuple)):
        return len(v) > 0 and all(_scene_ref(r) for r in v)
    return v is None or _scene_ref(v)


def _mapping_of_ints(v: Any) -> bool:
    return isinstance(v, Mapping) and all(isinstance(k, str) and _is_int(n) and n >= 0 for k, n in v.items())


_PATH = (lambda v: v is None or path_like(v))


@dataclass(frozen=True)
class SceneOptions(OptionGroup):
    """Which scenes: a catalog split, named scenes, or an imported mesh (the ``scan`` domain)."""

    group = "scene"
    scene: Any = option(None, (_scene_option, "None, a catalog name, a scene folder, a Scene, or a non-empty list of them"))
    split: str = option("train", choice("train", "val", "test"))
    path: Any = option(None, (_PATH, "None or a mesh file path"))
    up_axis: str = option("z", choice("x", "y", "z", "-x", "-y", "-z"))
    scale: float = option(1.0, real(0.0, lo_open=True))


@dataclass(frozen=True)
class EpisodeOptions(OptionGroup):
    """How episodes are drawn (random or a fixed set), their goals and their length."""

    group = "episodes"
    seed: int = option(0, integer(0))
    episode_sampling: str | None = option(None, choice(None, "random", "fixed"))
    num_episodes: int = option(1000, integer(1))
    episode_offset: int = option(0, integer(0))
    episode_stride: int = option(1, integer(1))
    episodes_path: Any = option(None, (_PATH, "None or a file path"))
    max_steps: int = option(500, integer(1))
    num_goals: int = option(48, integer(1))
    min_geodesic: float = option(1.0, real(0.0))
    max_geodesic: float = option(12.0, real(0.0, lo_open=True))

    def check_together(self) -> None:
        if self.max_geodesic <= self.min_geodesic:
            raise TaskOptionError(f"option max_geodesic={self.max_geodesic!r} must exceed "
                                  f"min_geodesic={self.min_geodesic!r}")


@dataclass(frozen=True)
class RewardOptions(OptionGroup):
    """Reward constants (reference paper §3.1 values)."""

    group = "reward"
    success_distance: float = option(0.2, real(0.0, lo_open=True))
    slack_reward: float = option(-0.01, real())
    success_reward: float = option(10.0, real())
    #: stopping within this distance earns ``success_reward`` (None: ``success_distance``, so reward and
    #: metric agree); the reference paper's reward text gives 2 m, its metric 0.2 m
    reward_distance: float | None = option(None, optional(real(0.0, lo_open=True)))


@dataclass(frozen=True)
class EnergyOptions(OptionGroup):
    """The energy account: profile, encoder FLOPs, an optional budget and an energy price in the reward.

    The account is built unless ``energy_account=False`` (every task reports energy by default: the
    Gymnasium info, the scripted baselines, the notebooks and ``mjav-eval`` read it); a budget or an
    energy reward with ``energy_account=False`` is refused. ``energy_budget_scope`` is ``"total"`` or
    the sensor whose camera/microphone energy and encoder FLOPs the budget counts (default depth).
    """

    group = "energy"
    energy_account: bool = option(True, flag())
    energy_profile: Any = option(None, (_PATH, "None, a shipped profile name or a YAML path"))
    encoder_flops: Mapping[str, int] | None = option(
        None, (lambda v: v is None or _mapping_of_ints(v), "None or a dict sensor -> FLOPs (int >= 0)"))
    energy_budget: float | None = option(None, optional(real(0.0, lo_open=True)))
    energy_budget_scope: str = option("depth", (lambda v: isinstance(v, str) and v != "",
                                                "'total' or a sensor's name (e.g. 'depth')"))
    energy_reward_scale: float = option(0.0, real())  # reward += scale * joules: negative prices energy

    def check_together(self) -> None:
        if not self.energy_account:
            asked = [n for n, v in (("energy_budget", self.energy_budget), ("energy_reward_scale",
                                    self.energy_reward_scale or None), ("energy_profile", self.energy_profile))
                     if v is not None]
            if asked:
                raise TaskOptionError(f"option energy_account=False cannot be given with {asked[0]}: "
                                      "that option needs the energy account")


@dataclass(frozen=True)
class GateOptions(OptionGroup):
    """A gated sensor (``gated_sensor``, default depth): its period (periodic gate), whether the first
    observation carries it (requested gate) and the reward for turning it on (scheduled tasks).

    The names say depth, the default gated sensor, as every config and checkpoint carries them."""

    group = "gate"
    gated_sensor: str = option("depth", (lambda v: isinstance(v, str) and v != "", "a sensor's name"))
    depth_period: int = option(1, integer(1))
    depth_penalty: float = option(-0.3, real())
    first_depth_on: bool = option(True, flag())


def defaults(specs: tuple[OptionSpec, ...]) -> dict[str, Any]:
    """name -> default of ``specs``."""
    return {s.name: s.default for s in specs}


#: every option an ungated task may take (what a task takes is its factory's groups)
COMMON_OPTIONS: tuple[OptionSpec, ...] = (SceneOptions.specs() + EpisodeOptions.specs() + RewardOptions.specs()
                                          + DepthOptions.specs() + EnergyOptions.specs() + AudioOptions.specs())
#: the options of a gate
GATED_OPTIONS: tuple[OptionSpec, ...] = GateOptions.specs()
