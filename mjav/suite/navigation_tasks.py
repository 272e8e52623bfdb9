"""Factory functions of the navigation tasks, registered with tags, and the small builders they share.

A factory's signature is its option list (as in dm_control's ``suite/cartpole.py``): it takes the option
groups it uses (:mod:`mjav.suite.options`, and each sensor's own group, e.g. ``DepthOptions``); the
flat ``task_kwargs`` of ``suite.load`` are split into those groups (:func:`mjav.options.split_options`),
so ``pointgoal`` given ``sound=`` fails with pointgoal's own option list. A task's sensors are the
registered sensors (:mod:`mjav.sensors.registry`) whose option groups it takes, in signature order.
"""
from __future__ import annotations

from typing import Any, Callable, Mapping, Sequence

from mjav.errors import TaskOptionError
from mjav.mjcf.build import BuildConfig
from mjav.options import OptionGroup, merged, split_options
from mjav.robot.controller import ControllerConfig
from mjav.scenes.episode_sets import split_seed
from mjav.scenes.episodes import EpisodeParams
from mjav.scenes.sources import SOURCES, scene_refs
from mjav.sensors.depth import DepthOptions
from mjav.sensors.gate import SensorGate
from mjav.sensors.registry import SensorInfo, sensor_for
from mjav.sensors.rgb import RGBOptions
from mjav.sensors.spectrogram import AudioOptions
from mjav.suite.base import Environment
from mjav.suite.episode_source import FixedEpisodes, RandomEpisodes, fixed_episode_set
from mjav.suite.navigation import NUM_MOTIONS, NavigationTask, RewardConfig
from mjav.suite.options import (COMMON_OPTIONS, GATED_OPTIONS, EnergyOptions, EpisodeOptions, GateOptions,
                                RewardOptions, SceneOptions, defaults)
from mjav.suite.physics import NavPhysics, scene_bundle
from mjav.suite.registry import TaggedTasks

#: the registered domains (a live view of :data:`mjav.scenes.sources.SOURCES`: a new source appears at once)
DOMAINS = SOURCES.keys()
TASKS = TaggedTasks()

#: every ungated option with its default (reference paper §3.1 values); a task takes its groups' share
COMMON_DEFAULTS: dict[str, Any] = defaults(COMMON_OPTIONS)
#: the options of the gated tasks' gate
GATED_DEFAULTS: dict[str, Any] = defaults(GATED_OPTIONS)


# ---------------------------------------------------------------------- the builders
def task_sensors(sensors: Sequence[OptionGroup]) -> dict[str, tuple[SensorInfo, OptionGroup]]:
    """Sensor name -> (its registration, its options), for a task's sensor option groups."""
    return {info.name: (info, o) for o in sensors for info in [sensor_for(o)]}


def gates_for(name: str, gate: GateOptions | None, mode: str | None, sensors: Mapping) -> dict[str, SensorGate]:
    """The gate of ``gate.gated_sensor`` (any of the task's sensors), or none for an ungated task."""
    if gate is None or mode is None:
        return {}
    if gate.gated_sensor not in sensors:
        raise TaskOptionError(f"task {name!r}: option gated_sensor={gate.gated_sensor!r} is not allowed; it must be "
                              f"one of the task's sensors {sorted(sensors)}")
    return {gate.gated_sensor: SensorGate(mode, period=gate.depth_period, first_on=gate.first_depth_on)}


def reward_for(reward: RewardOptions, gate: GateOptions | None) -> RewardConfig:
    """The reward constants; the gate's penalty only in gated tasks."""
    return RewardConfig(slack=reward.slack_reward, success_reward=reward.success_reward,
                        depth_penalty=gate.depth_penalty if gate is not None else 0.0,
                        success_distance=reward.success_distance, reward_distance=reward.reward_distance)


def energy_for(energy: EnergyOptions, sensors: Mapping[str, tuple[SensorInfo, OptionGroup]], gps: bool,
               gated: bool, num_actions: int) -> Callable | None:
    """The energy account's factory (None with ``energy_account=False``), charging each sensor's FLOPs."""
    if not energy.energy_account:
        return None
    from mjav.suite.energy_hook import energy_factory

    images = {n: info.reference_flops(o) for n, (info, o) in sensors.items() if info.modality == "image"}
    vectors = sum(int(info.spec(o).shape[0]) for info, o in sensors.values() if info.modality == "vector")
    vector_dim = 2 * gps + gated + (energy.energy_budget is not None) + vectors  # the 1-D observations
    return energy_factory(energy.energy_profile, list(sensors) + (["pointgoal"] if gps else []),
                          energy.encoder_flops, energy.energy_budget, energy.energy_budget_scope,
                          image_flops=images, fallback={n: info.energy for n, (info, _) in sensors.items()},
                          vector_dim=vector_dim, num_actions=num_actions)


def load_scenes(refs: list, episodes: EpisodeOptions) -> dict:
    """Scene name -> bundle (scene, grid, goals) of the scenes ``refs`` (a domain's ``scene_refs``)."""
    params = EpisodeParams(min_geodesic=episodes.min_geodesic, max_geodesic=episodes.max_geodesic,
                           num_goals=episodes.num_goals)
    bundles = {}
    for ref in refs:
        bundle = scene_bundle(ref, episode_params=params)
        bundles[bundle.scene.name] = bundle
    return bundles


def episodes_for(scenes: dict, scene: SceneOptions, episodes: EpisodeOptions) -> RandomEpisodes | FixedEpisodes:
    """Random episodes (training) or a fixed set (evaluation; the split's shipped file)."""
    sampling = episodes.episode_sampling or ("random" if scene.split == "train" else "fixed")
    if sampling == "random":
        return RandomEpisodes(list(scenes), scenes.__getitem__, episodes.seed)
    chosen = fixed_episode_set(list(scenes), scenes.__getitem__, episodes.num_episodes, seed=split_seed(scene.split),
                               path=episodes.episodes_path, split=scene.split)
    return FixedEpisodes(chosen, episodes.episode_offset, episodes.episode_stride)


def physics_configs(env_kw: dict) -> tuple[BuildConfig, ControllerConfig]:
    """The ``environment_kwargs``: the MJCF build and the controller configs (TypeError for other keys)."""
    unknown_env = set(env_kw) - {"build", "controller"}
    if unknown_env:
        raise TypeError(f"unknown environment_kwargs {sorted(unknown_env)}; use 'build' and/or 'controller'")
    return env_kw.get("build", BuildConfig()), env_kw.get("controller", ControllerConfig())


def physics_for(scenes: dict, build: BuildConfig, controller: ControllerConfig) -> Callable[[str], NavPhysics]:
    """scene name -> its NavPhysics, built on first use and kept."""
    cache: dict[str, NavPhysics] = {}

    def get(scene_name: str) -> NavPhysics:
        if scene_name not in cache:
            cache[scene_name] = NavPhysics(scenes[scene_name], build, controller)
        return cache[scene_name]

    return get


def navigation_env(domain: str, name: str, scene: SceneOptions, episodes: EpisodeOptions, reward: RewardOptions,
                   energy: EnergyOptions, sensors: Sequence[OptionGroup], environment_kwargs: dict | None, *,
                   gps: bool = True, gate: GateOptions | None = None, gate_mode: str | None = None,
                   scheduled: bool = False) -> Environment:
    """Assemble sensors, gates, reward, energy, scenes and episodes into an Environment.

    ``gate_mode``: ``"periodic"`` or ``"requested"`` (scheduled tasks) for ``gate.gated_sensor``."""
    build, controller = physics_configs(dict(environment_kwargs or {}))
    by_name = task_sensors(sensors)
    num_actions = NUM_MOTIONS * (2 if scheduled else 1)
    task = NavigationTask(name, {n: info.factory(o) for n, (info, o) in by_name.items()},
                          gates_for(name, gate, gate_mode, by_name), use_gps=gps, scheduled=scheduled,
                          reward=reward_for(reward, gate), max_steps=episodes.max_steps,
                          energy=energy_for(energy, by_name, gps, gate_mode is not None, num_actions),
                          energy_reward_scale=energy.energy_reward_scale)
    # after every option and the energy profile are checked
    scenes = load_scenes(scene_refs(domain, scene.as_kwargs()), episodes)
    return Environment(task, physics_for(scenes, build, controller), episodes_for(scenes, scene, episodes))


# ---------------------------------------------------------------------- the registry's entry points
def task_groups(task_name: str, kw: Mapping[str, Any] | None) -> dict[str, OptionGroup]:
    """``kw`` split into ``task_name``'s option groups by group name (``"scene"``, ``"episodes"``, a
    sensor's ...), each checked (TaskOptionError naming the option); KeyError for an unknown task."""
    if task_name not in TASKS:
        raise KeyError(f"unknown task {task_name!r}; known: {', '.join(TASKS)}")
    return split_options(task_name, TASKS.groups(task_name), dict(kw or {}))


def task_options(task_name: str, kw: dict | None) -> dict[str, Any]:
    """``kw`` merged over ``task_name``'s defaults, every option checked (TaskOptionError naming it);
    what a caller that bakes or spawns workers ahead of the task (the trainer) checks first."""
    return merged(task_groups(task_name, kw).values())


def option_names(task_name: str) -> set[str]:
    """The ``task_kwargs`` names ``task_name`` takes (its option groups' fields)."""
    return {n for g in TASKS.groups(task_name).values() for n in type(g).names()}


def foreign_options(task_name: str, kw: Mapping[str, Any] | None) -> tuple[dict[str, Any], list[str]]:
    """(``kw`` without them, the dropped names): the options of the previous layout's one shared table
    that ``task_name`` does not take. That table accepted them for every task and ignored them where
    they meant nothing (``depth_size`` of the blind task); a config written then is read without them."""
    kw = dict(kw or {})
    takes = option_names(task_name)
    dropped = sorted(k for k in kw if k not in takes and (k in COMMON_DEFAULTS or k in GATED_DEFAULTS))
    return {k: v for k, v in kw.items() if k not in dropped}, dropped


def prepare_task(task_name: str, kw: dict | None, refs: list, progress: bool = True, *,
                 shared_episodes: bool = False) -> None:
    """Run the ``prepare`` hook of each of the task's sensors that has one (the spectrogram's bake) on
    the scenes ``refs``, here, once: the trainer calls it before it starts its env workers.

    ``shared_episodes``: every env plays the one fixed episode set of ``kw`` over ``refs`` (an
    evaluation's strided envs), and the hooks are given its episodes, to prepare only what they need;
    otherwise they are given None and prepare for any episode (random ones, or a fixed set per env)."""
    groups = task_groups(task_name, kw)
    hooks = [(info, o) for o in groups.values() for info in _registered_for(o) if info.prepare is not None]
    if hooks:
        scenes = load_scenes(refs, groups["episodes"])
        episodes = None
        if shared_episodes:
            planned = episodes_for(scenes, groups["scene"], groups["episodes"])
            episodes = planned.episodes if isinstance(planned, FixedEpisodes) else None
        for info, o in hooks:
            info.prepare(o, list(scenes.values()), progress=progress, episodes=episodes)


def _registered_for(options: OptionGroup) -> list[SensorInfo]:
    try:
        return [sensor_for(options)]
    except LookupError:
        return []  # not a sensor's group (scene, episodes, ...)


def make(domain: str, task_name: str, kw: dict, env_kw: dict) -> Environment:
    """Call the registered factory of ``task_name`` with ``kw`` split into its option groups."""
    return TASKS[task_name](domain, **task_groups(task_name, kw), environment_kwargs=env_kw)


# ---------------------------------------------------------------------- the tasks
@TASKS.add("depth", "gps", "reference_table_1")
def pointgoal(domain: str, scene: SceneOptions, episodes: EpisodeOptions, reward: RewardOptions,
              energy: EnergyOptions, depth: DepthOptions, environment_kwargs: dict | None = None) -> Environment:
    """PointGoal: depth + GPS/compass (reference paper Table 1)."""
    return navigation_env(domain, "pointgoal", scene, episodes, reward, energy, [depth], environment_kwargs)


@TASKS.add("audio", "gps", "reference_table_1")
def audiopointgoal_blind(domain: str, scene: SceneOptions, episodes: EpisodeOptions, reward: RewardOptions,
                         energy: EnergyOptions, audio: AudioOptions,
                         environment_kwargs: dict | None = None) -> Environment:
    """AudioPointGoal-Blind: spectrogram + GPS/compass, no depth rendered at all (reference paper Table 1)."""
    return navigation_env(domain, "audiopointgoal_blind", scene, episodes, reward, energy, [audio], environment_kwargs)


@TASKS.add("depth", "audio", "gps", "reference_table_1", "reference_table_2")
def audiopointgoal(domain: str, scene: SceneOptions, episodes: EpisodeOptions, reward: RewardOptions,
                   energy: EnergyOptions, depth: DepthOptions, audio: AudioOptions,
                   environment_kwargs: dict | None = None) -> Environment:
    """AudioPointGoal: depth + spectrogram + GPS/compass (the reference paper's Tables 1 and 2)."""
    return navigation_env(domain, "audiopointgoal", scene, episodes, reward, energy, [depth, audio],
                          environment_kwargs)


@TASKS.add("depth", "audio")
def audiogoal(domain: str, scene: SceneOptions, episodes: EpisodeOptions, reward: RewardOptions,
              energy: EnergyOptions, depth: DepthOptions, audio: AudioOptions,
              environment_kwargs: dict | None = None) -> Environment:
    """AudioGoal: depth + spectrogram, no GPS (SoundSpaces' main task)."""
    return navigation_env(domain, "audiogoal", scene, episodes, reward, energy, [depth, audio], environment_kwargs,
                          gps=False)


@TASKS.add("depth", "audio", "gps", "gated", "reference_table_2")
def audiopointgoal_sparse(domain: str, scene: SceneOptions, episodes: EpisodeOptions, reward: RewardOptions,
                          energy: EnergyOptions, depth: DepthOptions, audio: AudioOptions,
                          gate: GateOptions = GateOptions(depth_period=5),
                          environment_kwargs: dict | None = None) -> Environment:
    """AudioPointGoal-Sparse, naive agent: depth only when ``step % depth_period == 0`` (reference paper T = 2, 5)."""
    return navigation_env(domain, "audiopointgoal_sparse", scene, episodes, reward, energy, [depth, audio],
                          environment_kwargs, gate=gate, gate_mode="periodic")


@TASKS.add("depth", "audio", "gps", "gated", "scheduled", "reference_table_2")
def audiopointgoal_scheduled(domain: str, scene: SceneOptions, episodes: EpisodeOptions, reward: RewardOptions,
                             energy: EnergyOptions, depth: DepthOptions, audio: AudioOptions, gate: GateOptions,
                             environment_kwargs: dict | None = None) -> Environment:
    """AudioPointGoal-Sparse, learned switch: 8 actions, 4-7 = 0-3 + depth on for the next observation.

    Reward as audiopointgoal plus ``depth_penalty`` (-0.3) on each step that turns depth on. The
    first observation of an episode carries depth when ``first_depth_on`` (default True, as the
    reference paper's code did implicitly); it counts in the on-rate either way.
    """
    return navigation_env(domain, "audiopointgoal_scheduled", scene, episodes, reward, energy, [depth, audio],
                          environment_kwargs, gate=gate, gate_mode="requested", scheduled=True)


@TASKS.add("depth", "gps", "gated")
def pointgoal_sparse(domain: str, scene: SceneOptions, episodes: EpisodeOptions, reward: RewardOptions,
                     energy: EnergyOptions, depth: DepthOptions, gate: GateOptions = GateOptions(depth_period=5),
                     environment_kwargs: dict | None = None) -> Environment:
    """PointGoal with periodic depth (no audio): isolates what sparse depth costs a visual agent."""
    return navigation_env(domain, "pointgoal_sparse", scene, episodes, reward, energy, [depth], environment_kwargs,
                          gate=gate, gate_mode="periodic")


@TASKS.add("depth", "gps", "gated", "scheduled")
def pointgoal_scheduled(domain: str, scene: SceneOptions, episodes: EpisodeOptions, reward: RewardOptions,
                        energy: EnergyOptions, depth: DepthOptions, gate: GateOptions,
                        environment_kwargs: dict | None = None) -> Environment:
    """PointGoal with the learned depth switch (8 actions), no audio."""
    return navigation_env(domain, "pointgoal_scheduled", scene, episodes, reward, energy, [depth],
                          environment_kwargs, gate=gate, gate_mode="requested", scheduled=True)



@TASKS.add("rgb", "gps")
def rgb_pointgoal(domain: str, scene: SceneOptions, episodes: EpisodeOptions, reward: RewardOptions,
                  energy: EnergyOptions, rgb: RGBOptions, environment_kwargs: dict | None = None) -> Environment:
    """RGB PointGoal: the robot camera's colour image (64^2 by default) + GPS/compass."""
    return navigation_env(domain, "rgb_pointgoal", scene, episodes, reward, energy, [rgb], environment_kwargs)
