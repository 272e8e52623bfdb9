"""Navigation tasks: PointGoal, AudioPointGoal(-Blind, -Sparse, -Scheduled) and AudioGoal.

One Task class covers them all; the suite's factory functions differ only in which sensors exist,
how the depth gate works and how many actions there are (reference paper §3.1).

Reward (the reference paper's eq. 1): ``d_{t-1} - d_t + slack`` with geodesic d, ``+success_reward`` when the agent
stops within ``success_distance`` of the goal, ``+depth_penalty`` on each step whose action turns
depth on (scheduled task; not when an energy budget refused the frame, but on the final stop's request
too: the reference paper charges the choice, and "stop and turn on depth" is one of its eight actions).
The episode ends on stop (terminal) or after ``max_steps`` (truncated).

The observation after a final stop is never read by an agent (the episode is over; trainers reset):
no sensor is computed for it (its arrays are zeros, ``pointgoal`` included), it is not counted in
the on-rates and only the stop's motion is charged to the energy account (its depth request still
costs the penalty: the agent chose it).
"""
from __future__ import annotations

import collections
import time
from dataclasses import dataclass
from typing import Callable, Mapping

import dm_env
import numpy as np

from mjav.errors import EpisodeError
from mjav.robot.controller import MotionResult
from mjav.scenes.episodes import Episode
from mjav.sensors.base import blank_observation
from mjav.sensors.gate import SensorGate
from mjav.suite.base import Task, validate_action
from mjav.suite.metrics import EpisodeMetrics

STOP, FORWARD, TURN_LEFT, TURN_RIGHT = 0, 1, 2, 3
NUM_MOTIONS = 4
#: the motions' names, by index (STOP, FORWARD, TURN_LEFT, TURN_RIGHT)
MOTION_NAMES = ("stop", "forward", "left", "right")


def action_name(action: int) -> str:
    """Readable name of a navigation action: its motion, with "+depth" for a depth request (action >= 4)."""
    return MOTION_NAMES[action % NUM_MOTIONS] + ("+depth" if action >= NUM_MOTIONS else "")


def stop_actions(num_actions: int) -> tuple[int, ...]:
    """The actions of a task with ``num_actions`` actions that end the episode: those whose motion
    (``action % NUM_MOTIONS``, as ``before_step`` reads it) is STOP; in a scheduled task that is stop
    and stop with a depth request."""
    return tuple(a for a in range(num_actions) if a % NUM_MOTIONS == STOP)


@dataclass(frozen=True)
class RewardConfig:
    """Reward constants (reference paper §3.1 values)."""

    slack: float = -0.01
    success_reward: float = 10.0
    depth_penalty: float = -0.3
    # reference paper §3.1 counts success when stop is called within 0.2 m (its reward text says 2 m; by
    # default one distance serves both so reward and metric agree; reward_distance=2.0 gives the text's)
    success_distance: float = 0.2
    #: stopping within this distance earns ``success_reward`` (None: ``success_distance``)
    reward_distance: float | None = None


class NavigationTask(Task):
    """Reach the goal with a chosen set of sensors.

    Args:
      sensors: name -> factory(physics) -> Sensor, e.g. ``{"depth": ..., "spectrogram": ...}``.
        Sensors are built lazily per scene (a renderer belongs to one model).
      gates: name -> SensorGate for gated sensors; a gated sensor adds an ``<name>_on`` observation.
      use_gps: include ``pointgoal`` (goal in the robot frame).
      scheduled: eight actions, 4-7 being 0-3 with the sensor of the ``"requested"`` gate (depth in
        the shipped tasks) requested for the next observation.
      energy: factory physics -> TaskEnergy; with a budget, a gated sensor the budget covers cannot
        switch on once it is spent and an ``energy_budget`` observation tells the remaining joules.
      energy_reward_scale: reward per joule of the budget's scope (e.g. -0.1), added every step.
    """

    def __init__(self, name: str, sensors: Mapping[str, Callable], gates: Mapping[str, SensorGate] | None = None,
                 use_gps: bool = True, scheduled: bool = False, reward: RewardConfig | None = None,
                 max_steps: int = 500, forward_step: float | None = None, turn_angle: float | None = None,
                 energy: Callable | None = None, energy_reward_scale: float = 0.0) -> None:
        self.name = name
        self._factories = dict(sensors)
        self.gates = dict(gates or {})
        unknown = set(self.gates) - set(self._factories)
        if unknown:
            raise ValueError(f"task {name!r}: gates for sensors it does not have: {sorted(unknown)}")
        #: the sensor the agent switches on with actions 4-7 (scheduled tasks)
        self.switched = next((n for n, g in self.gates.items() if g.mode == "requested"), None)
        if scheduled and self.switched is None:
            raise ValueError(f"task {name!r}: a scheduled task needs a sensor with a 'requested' gate")
        self.use_gps = use_gps
        self.scheduled = scheduled
        self.reward_config = reward or RewardConfig()
        self.max_steps = int(max_steps)
        self._forward_step, self._turn_angle = forward_step, turn_angle
        self._energy_factory = energy
        self.energy_reward_scale = float(energy_reward_scale)
        self._sensors_by_physics: dict[int, dict] = {}
        self._energy_by_physics: dict[int, object] = {}
        self.num_actions = 2 * NUM_MOTIONS if scheduled else NUM_MOTIONS
        self.episode: Episode | None = None
        self._metrics = EpisodeMetrics()
        self.timings: collections.defaultdict = collections.defaultdict(float)  # s per sensor / phase

    # ------------------------------------------------------------------ per-scene sensors
    def sensors(self, physics) -> dict:
        """This scene's sensor instances, built on first use."""
        key = id(physics)
        if key not in self._sensors_by_physics:
            self._sensors_by_physics[key] = {n: f(physics) for n, f in self._factories.items()}
        return self._sensors_by_physics[key]

    def _energy(self, physics):
        if self._energy_factory is None:
            return None
        key = id(physics)
        if key not in self._energy_by_physics:
            self._energy_by_physics[key] = self._energy_factory(physics)
        return self._energy_by_physics[key]

    # ------------------------------------------------------------------ specs
    def action_spec(self, physics) -> dm_env.specs.DiscreteArray:
        return dm_env.specs.DiscreteArray(self.num_actions, name="action")

    def observation_spec(self, physics) -> collections.OrderedDict:
        spec = collections.OrderedDict()
        for name, sensor in self.sensors(physics).items():
            spec[name] = sensor.observation_spec()
        if self.use_gps:
            spec["pointgoal"] = dm_env.specs.Array((2,), np.float32, name="pointgoal")
        for name in self.gates:
            spec[f"{name}_on"] = dm_env.specs.BoundedArray((1,), np.float32, 0.0, 1.0, name=f"{name}_on")
        energy = self._energy(physics)
        if energy is not None and energy.budget is not None:
            spec["energy_budget"] = dm_env.specs.Array((1,), np.float32, name="energy_budget")
        return spec

    # ------------------------------------------------------------------ episode
    def initialize_episode(self, physics, episode: Episode) -> None:
        self.episode = episode
        physics.set_robot_pose(episode.start_position[0], episode.start_position[1], episode.start_yaw)
        for sensor in self.sensors(physics).values():
            if hasattr(sensor, "set_episode"):
                sensor.set_episode(episode)
        self._goal = np.asarray(episode.goal_position, np.float64)
        self._distance = physics.navgrid.geodesic_distance(physics.robot_position(), self._goal)
        self._metrics = EpisodeMetrics(geodesic_start=episode.geodesic_distance, distance_to_goal=self._distance,
                                       success_distance=self.reward_config.success_distance)
        self._requested = {name: False for name in self.gates}
        self._granted_request = False  # the last action's request was granted (penalty due)
        self._reward = 0.0
        self._stopped = False
        self._step = 0
        self._last_motion = None
        self._energy_now = self._energy(physics)
        if self._energy_now is not None:
            self._energy_now.reset()

    def before_step(self, action, physics) -> None:
        a = validate_action(action, self.num_actions, self.name)
        motion, request_depth = a % NUM_MOTIONS, a >= NUM_MOTIONS
        if self.scheduled:
            self._requested[self.switched] = request_depth
        fwd = physics.controller.cfg.forward_step if self._forward_step is None else self._forward_step
        turn = np.deg2rad(physics.controller.cfg.turn_angle if self._turn_angle is None else self._turn_angle)
        result: MotionResult = physics.move(
            fwd if motion == FORWARD else 0.0,
            turn if motion == TURN_LEFT else -turn if motion == TURN_RIGHT else 0.0)
        self._last_motion = result
        self._step += 1
        previous = self._distance
        self._distance = physics.navgrid.geodesic_distance(physics.robot_position(), self._goal)
        if not np.isfinite(self._distance):  # a bug, not a state: say where instead of a NaN reward
            raise EpisodeError(f"episode {self.episode.episode_id}: no geodesic path from the robot at "
                               f"{physics.robot_pose()} to the goal {tuple(self._goal)}")
        rc = self.reward_config
        reward = previous - self._distance + rc.slack  # + depth_penalty in get_reward once granted
        self._stopped = motion == STOP
        success = self._stopped and self._distance <= rc.success_distance
        rewarded = success if rc.reward_distance is None else self._stopped and self._distance <= rc.reward_distance
        if rewarded:
            reward += rc.success_reward
        self._reward = reward
        self._metrics.record_step(result, self._distance, success=success,
                                  requested=self._requested if self.scheduled else None)

    def get_observation(self, physics) -> collections.OrderedDict:
        obs = collections.OrderedDict()
        on_flags, granted = {}, {}
        energy = self._energy_now
        affordable = energy is None or energy.affordable()  # a spent budget keeps what it covers off
        final = self._stopped  # the observation after a final stop: nobody reads it
        for name, sensor in self.sensors(physics).items():
            gate = self.gates.get(name)
            granted[name] = True if gate is None else gate.is_on(self._step, self._requested.get(name, False),
                                                                 affordable or not energy.covers(name))
            on = granted[name] and not final
            t0 = time.perf_counter()
            obs[name] = sensor.observe(physics) if on else blank_observation(sensor.observation_spec())
            self.timings[name] += time.perf_counter() - t0
            on_flags[name] = on
        if self.use_gps:
            obs["pointgoal"] = (np.zeros(2, np.float32) if final else physics.goal_in_robot_frame(self._goal))
        for name in self.gates:
            obs[f"{name}_on"] = np.array([1.0 if on_flags[name] else 0.0], np.float32)
        # the penalty is due when the gate granted the request (not when the budget refused it), rendered or,
        # after the final stop, not: unpriced, "stop and request" was a free second stop action, and it held
        # 0.015 of the scheduled agent's 0.023 stop probability per step far from the goal (docs/campaign.md)
        self._granted_request = (self.scheduled and self._step > 0 and self._requested[self.switched]
                                 and granted[self.switched])
        if not final:
            self._metrics.record_observation(on_flags)
        if energy is not None:
            on_flags.setdefault("pointgoal", self.use_gps and not final)
            energy.step(self._last_motion, on_flags, decision=not final)
            if energy.budget is not None:
                obs["energy_budget"] = np.array([energy.remaining], np.float32)
        return obs

    def get_reward(self, physics) -> float:
        reward = self._reward + (self.reward_config.depth_penalty if self._granted_request else 0.0)
        if self.energy_reward_scale and self._energy_now is not None and self._energy_now.last is not None:
            return reward + self.energy_reward_scale * self._energy_now.scoped(self._energy_now.last)
        return reward

    def get_termination(self, physics) -> float | None:
        if self._stopped:
            return 0.0
        if self._step >= self.max_steps:
            return 1.0
        return None

    def metrics(self) -> dict[str, float]:
        out = self._metrics.as_dict()
        if self._energy_now is not None:
            out.update(self._energy_now.metrics())
        return out

    def step_energy(self):
        """The last observation's StepEnergy (None before the first), for rewards or constraints."""
        return None if self._energy_now is None else self._energy_now.last

    def close(self) -> None:
        for sensors in self._sensors_by_physics.values():
            for sensor in sensors.values():
                if hasattr(sensor, "close"):
                    sensor.close()
        self._sensors_by_physics.clear()
