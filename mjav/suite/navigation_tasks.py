"""Factory functions of the navigation tasks, registered with tags, and the common env builder."""
from __future__ import annotations

from typing import Any, Callable

from mjav.mjcf.build import BuildConfig
from mjav.robot.controller import ControllerConfig
from mjav.scenes.episode_sets import split_seed
from mjav.scenes.episodes import EpisodeParams
from mjav.scenes.sources import SOURCES, scene_refs
from mjav.sensors.depth import DepthNoise, DepthSensor
from mjav.sensors.gate import SensorGate
from mjav.suite.base import Environment
from mjav.suite.episode_source import FixedEpisodes, RandomEpisodes, fixed_episode_set
from mjav.suite.navigation import NUM_MOTIONS, NavigationTask, RewardConfig
from mjav.suite.physics import NavPhysics, scene_bundle
from mjav.suite.options import COMMON_OPTIONS, GATED_OPTIONS, defaults, validate_options
from mjav.suite.registry import TaggedTasks

#: the registered domains (a live view of :data:`mjav.scenes.sources.SOURCES`: a new source appears at once)
DOMAINS = SOURCES.keys()
TASKS = TaggedTasks()

#: task kwargs every task accepts, with defaults (reference paper §3.1 values); types and ranges in
#: :mod:`mjav.suite.options`
COMMON_DEFAULTS: dict[str, Any] = defaults(COMMON_OPTIONS)
#: task kwargs of the gated tasks
GATED_DEFAULTS: dict[str, Any] = defaults(GATED_OPTIONS)


def _depth_factory(size: int, noise: DepthNoise | dict | None, seed: int) -> Callable:
    if isinstance(noise, dict):
        noise = DepthNoise(**noise)

    def make(physics):
        return DepthSensor(physics.model, size, size, noise=noise, seed=seed)

    return make


def _audio_factory(kw: dict) -> Callable:
    from mjav.suite.audio import spectrogram_factory  # the acoustic engine is only loaded when heard

    return spectrogram_factory(kw)


def _scene_refs(domain: str, kw: dict) -> list:
    """The domain's scene references for the (checked) task options: the scene-source registry's answer."""
    return scene_refs(domain, kw)


def build_environment(domain: str, kw: dict, env_kw: dict, *, name: str, depth: bool, audio: bool,
                      gps: bool = True, gate_mode: str | None = None, scheduled: bool = False) -> Environment:
    """Assemble sensors, task, episode source and per-scene physics into an Environment."""
    # every option is checked before any scene is generated, gridded or baked
    kw = validate_options(kw, COMMON_OPTIONS + (GATED_OPTIONS if gate_mode else ()), name)
    unknown_env = set(env_kw) - {"build", "controller"}
    if unknown_env:
        raise TypeError(f"unknown environment_kwargs {sorted(unknown_env)}; use 'build' and/or 'controller'")
    sensors: dict[str, Callable] = {}
    if depth:
        sensors["depth"] = _depth_factory(kw["depth_size"], kw["depth_noise"], kw["depth_noise_seed"])
    if audio:
        sensors["spectrogram"] = _audio_factory(kw)
    gates = {}
    if gate_mode is not None:
        gates["depth"] = SensorGate(gate_mode, period=kw["depth_period"], first_on=kw["first_depth_on"])
    reward = RewardConfig(slack=kw["slack_reward"], success_reward=kw["success_reward"],
                          depth_penalty=kw.get("depth_penalty", 0.0), success_distance=kw["success_distance"])
    from mjav.suite.energy_hook import energy_factory

    vector_dim = 2 * gps + (gate_mode is not None) + (kw["energy_budget"] is not None)  # the 1-D observations
    energy = energy_factory(kw["energy_profile"], list(sensors) + (["pointgoal"] if gps else []),
                            kw["encoder_flops"], kw["depth_size"], kw["energy_budget"], kw["energy_budget_scope"],
                            vector_dim=vector_dim, num_actions=NUM_MOTIONS * (2 if scheduled else 1))
    refs = _scene_refs(domain, kw)
    scenes = {}  # name -> bundle
    episode_params = EpisodeParams(min_geodesic=kw["min_geodesic"], max_geodesic=kw["max_geodesic"],
                                   num_goals=kw["num_goals"])
    for ref in refs:
        bundle = scene_bundle(ref, episode_params=episode_params)
        scenes[bundle.scene.name] = bundle
    build = env_kw.get("build", BuildConfig())
    controller = env_kw.get("controller", ControllerConfig())
    physics_cache: dict[str, NavPhysics] = {}

    def physics_for(scene_name: str) -> NavPhysics:
        if scene_name not in physics_cache:
            physics_cache[scene_name] = NavPhysics(scenes[scene_name], build, controller)
        return physics_cache[scene_name]

    task = NavigationTask(name, sensors, gates, use_gps=gps, scheduled=scheduled, reward=reward,
                          max_steps=kw["max_steps"], energy=energy, energy_reward_scale=kw["energy_reward_scale"])
    sampling = kw["episode_sampling"] or ("random" if kw["split"] == "train" else "fixed")
    bundle_for = scenes.__getitem__
    if sampling == "random":
        source = RandomEpisodes(list(scenes), bundle_for, kw["seed"])
    elif sampling == "fixed":
        episodes = fixed_episode_set(list(scenes), bundle_for, kw["num_episodes"], seed=split_seed(kw["split"]),
                                     path=kw["episodes_path"], split=kw["split"])
        source = FixedEpisodes(episodes, kw["episode_offset"], kw["episode_stride"])
    else:
        raise ValueError(f"episode_sampling must be 'random' or 'fixed', got {sampling!r}")
    return Environment(task, physics_for, source)


def task_options(task_name: str, kw: dict | None) -> dict[str, Any]:
    """``kw`` merged over ``task_name``'s defaults, every option checked (TaskOptionError naming it);
    what a caller that bakes or spawns workers ahead of the task (the trainer) checks first."""
    if task_name not in TASKS:
        raise KeyError(f"unknown task {task_name!r}; known: {', '.join(TASKS)}")
    gated = task_name in TASKS.tagged("gated")
    kw = dict(kw or {})
    if gated and task_name.endswith("_sparse"):
        kw = {"depth_period": 5, **kw}  # as the sparse factories set it
    return validate_options(kw, COMMON_OPTIONS + (GATED_OPTIONS if gated else ()), task_name)


def make(domain: str, task_name: str, kw: dict, env_kw: dict) -> Environment:
    """Call the registered factory of ``task_name``."""
    return TASKS[task_name](domain, kw, env_kw)


# ---------------------------------------------------------------------- the tasks
@TASKS.add("depth", "gps", "reference_table_1")
def pointgoal(domain: str, kw: dict, env_kw: dict) -> Environment:
    """PointGoal: depth + GPS/compass (reference paper Table 1)."""
    return build_environment(domain, kw, env_kw, name="pointgoal", depth=True, audio=False)


@TASKS.add("audio", "gps", "reference_table_1")
def audiopointgoal_blind(domain: str, kw: dict, env_kw: dict) -> Environment:
    """AudioPointGoal-Blind: spectrogram + GPS/compass, no depth rendered at all (reference paper Table 1)."""
    return build_environment(domain, kw, env_kw, name="audiopointgoal_blind", depth=False, audio=True)


@TASKS.add("depth", "audio", "gps", "reference_table_1", "reference_table_2")
def audiopointgoal(domain: str, kw: dict, env_kw: dict) -> Environment:
    """AudioPointGoal: depth + spectrogram + GPS/compass (the reference paper's Tables 1 and 2)."""
    return build_environment(domain, kw, env_kw, name="audiopointgoal", depth=True, audio=True)


@TASKS.add("depth", "audio")
def audiogoal(domain: str, kw: dict, env_kw: dict) -> Environment:
    """AudioGoal: depth + spectrogram, no GPS (SoundSpaces' main task)."""
    return build_environment(domain, kw, env_kw, name="audiogoal", depth=True, audio=True, gps=False)


@TASKS.add("depth", "audio", "gps", "gated", "reference_table_2")
def audiopointgoal_sparse(domain: str, kw: dict, env_kw: dict) -> Environment:
    """AudioPointGoal-Sparse, naive agent: depth only when ``step % depth_period == 0`` (seed T = 2, 5)."""
    kw = {"depth_period": 5, **kw}
    return build_environment(domain, kw, env_kw, name="audiopointgoal_sparse", depth=True, audio=True,
                             gate_mode="periodic")


@TASKS.add("depth", "audio", "gps", "gated", "scheduled", "reference_table_2")
def audiopointgoal_scheduled(domain: str, kw: dict, env_kw: dict) -> Environment:
    """AudioPointGoal-Sparse, learned switch: 8 actions, 4-7 = 0-3 + depth on for the next observation.

    Reward as audiopointgoal plus ``depth_penalty`` (-0.3) on each step that turns depth on. The
    first observation of an episode carries depth when ``first_depth_on`` (default True, as the
    reference paper's code did implicitly); it counts in the on-rate either way.
    """
    return build_environment(domain, kw, env_kw, name="audiopointgoal_scheduled", depth=True, audio=True,
                             gate_mode="requested", scheduled=True)


@TASKS.add("depth", "gps", "gated")
def pointgoal_sparse(domain: str, kw: dict, env_kw: dict) -> Environment:
    """PointGoal with periodic depth (no audio): isolates what sparse depth costs a visual agent."""
    kw = {"depth_period": 5, **kw}
    return build_environment(domain, kw, env_kw, name="pointgoal_sparse", depth=True, audio=False,
                             gate_mode="periodic")


@TASKS.add("depth", "gps", "gated", "scheduled")
def pointgoal_scheduled(domain: str, kw: dict, env_kw: dict) -> Environment:
    """PointGoal with the learned depth switch (8 actions), no audio."""
    return build_environment(domain, kw, env_kw, name="pointgoal_scheduled", depth=True, audio=False,
                             gate_mode="requested", scheduled=True)
