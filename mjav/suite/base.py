"""dm_control-style Task base class and the dm_env Environment that runs a task on NavPhysics."""
from __future__ import annotations

import collections
import time as _time
from typing import Any, Callable

import dm_env
import numpy as np

from mjav.errors import InvalidActionError
from mjav.scenes.episodes import Episode


class Task:
    """A task defines the episode's observations, reward and termination (dm_control's shape)."""

    name = "task"

    def initialize_episode(self, physics, episode: Episode) -> None:
        """Place the robot and reset per-episode state."""
        raise NotImplementedError

    def before_step(self, action: int, physics) -> None:
        """Apply the action to the physics (execute the motion)."""
        raise NotImplementedError

    def get_observation(self, physics) -> collections.OrderedDict:
        raise NotImplementedError

    def get_reward(self, physics) -> float:
        raise NotImplementedError

    def get_termination(self, physics) -> float | None:
        """None while running; the discount (0.0 terminal, 1.0 truncated) when the episode ends."""
        raise NotImplementedError

    def observation_spec(self, physics) -> collections.OrderedDict:
        raise NotImplementedError

    def action_spec(self, physics) -> dm_env.specs.DiscreteArray:
        raise NotImplementedError

    def metrics(self) -> dict[str, float]:
        return {}


def validate_action(action: Any, num_actions: int, task_name: str) -> int:
    """Turn an int-like action into an int, or raise InvalidActionError saying what was wrong."""
    a = np.asarray(action)
    if a.size != 1:
        raise InvalidActionError(f"task {task_name!r}: expected one integer action in [0, {num_actions - 1}], "
                                 f"got an array of shape {a.shape}")
    value = a.reshape(()).item()
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InvalidActionError(f"task {task_name!r}: action must be an integer, got {value!r}")
    if isinstance(value, float) and (not np.isfinite(value) or value != int(value)):
        raise InvalidActionError(f"task {task_name!r}: action must be an integer in [0, {num_actions - 1}], "
                                 f"got {value!r}")
    value = int(value)
    if not 0 <= value < num_actions:
        raise InvalidActionError(f"task {task_name!r}: action {value} is out of range [0, {num_actions - 1}]")
    return value


class Environment(dm_env.Environment):
    """Runs a Task over episodes; switches scenes between episodes when the episode source asks.

    Args:
      task: the Task.
      physics_for: callable scene name -> NavPhysics (built and cached by the caller).
      next_episode: callable () -> Episode, the episode source.
    """

    def __init__(self, task: Task, physics_for: Callable[[str], Any], next_episode: Callable[[], Episode]) -> None:
        self._task = task
        self._physics_for = physics_for
        self._next_episode = next_episode
        self._episode: Episode | None = None
        self._pending: Episode | None = None  # drawn early when a spec was asked before reset()
        self._physics = None
        self._reset_next_step = True
        self.timings = collections.defaultdict(float)  # seconds spent per phase, for benchmarks

    @property
    def task(self) -> Task:
        return self._task

    @property
    def physics(self):
        """The current scene's NavPhysics (built on first use)."""
        if self._physics is None:
            self._pending = self._next_episode()
            self._physics = self._physics_for(self._pending.scene)
        return self._physics

    @property
    def episode(self) -> Episode | None:
        return self._episode

    def reset(self) -> dm_env.TimeStep:
        episode, self._pending = (self._pending or self._next_episode()), None
        self._episode = episode
        self._physics = self._physics_for(episode.scene)
        self._task.initialize_episode(self._physics, episode)
        self._reset_next_step = False
        return dm_env.restart(self._observe())

    def step(self, action) -> dm_env.TimeStep:
        if self._reset_next_step:
            return self.reset()
        t0 = _time.perf_counter()
        self._task.before_step(action, self._physics)
        t1 = _time.perf_counter()
        obs = self._observe()
        reward = float(self._task.get_reward(self._physics))
        discount = self._task.get_termination(self._physics)
        self.timings["physics"] += t1 - t0
        self.timings["steps"] += 1
        if discount is None:
            return dm_env.transition(reward, obs)
        self._reset_next_step = True
        if discount == 0.0:
            return dm_env.termination(reward, obs)
        return dm_env.truncation(reward, obs, discount)

    def _observe(self) -> collections.OrderedDict:
        return self._task.get_observation(self._physics)

    def observation_spec(self):
        return self._task.observation_spec(self.physics)

    def action_spec(self):
        return self._task.action_spec(self.physics)

    def metrics(self) -> dict[str, float]:
        """The running (or just finished) episode's metrics; RuntimeError before the first reset()."""
        if self._episode is None:
            raise RuntimeError(f"task {getattr(self._task, 'name', type(self._task).__name__)!r}: metrics() before the "
                               "first reset(): there is no episode yet; call reset() first")
        return self._task.metrics()

    def close(self) -> None:
        close = getattr(self._task, "close", None)
        if close is not None:
            close()
