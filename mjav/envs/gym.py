"""Gymnasium wrapper of the ``mjav.suite`` tasks, and their registered ids.

``gymnasium.make("mjav/AudioPointGoal-v0", scene=..., split="val", seed=3)`` builds the task through
``mjav.suite.load``; observations are a ``Dict`` of float32 ``Box`` spaces with the suite's layouts
(images stay (H, W, C)), actions are ``Discrete(num_values)``, and ``info`` carries ``env.metrics()``.
dm_env's last step maps to ``terminated`` (discount 0) or ``truncated`` (discount > 0, the time limit).
"""
from __future__ import annotations

import re
from typing import Any

import dm_env
import gymnasium
import numpy as np
from dm_env import specs

from mjav.errors import InvalidActionError
from mjav import suite

# task-name words spelled as in the ids (pointgoal -> PointGoal); other words are capitalised
_ID_WORDS = re.compile(r"audio|point|goal|[a-z0-9]+?(?=audio|point|goal|$)")


def gym_id(task: str) -> str:
    """The Gymnasium id of a suite task: ``audiopointgoal_sparse`` -> ``mjav/AudioPointGoalSparse-v0``."""
    words = [w for part in task.split("_") for w in _ID_WORDS.findall(part)]
    return "mjav/" + "".join(w.capitalize() for w in words) + "-v0"


#: Suite task name -> Gymnasium id, one per task of the suite's registry.
TASK_IDS: dict[str, str] = {task: gym_id(task) for task in dict.fromkeys(t for _, t in suite.ALL_TASKS)}


def space_from_spec(spec: specs.Array) -> gymnasium.spaces.Space:
    """The Gymnasium space of a dm_env array spec (float32 Box, or Discrete for a DiscreteArray)."""
    if isinstance(spec, specs.DiscreteArray):
        return gymnasium.spaces.Discrete(int(spec.num_values))
    if isinstance(spec, specs.BoundedArray):
        low = np.broadcast_to(np.asarray(spec.minimum, np.float32), spec.shape)
        high = np.broadcast_to(np.asarray(spec.maximum, np.float32), spec.shape)
        return gymnasium.spaces.Box(low=low, high=high, shape=spec.shape, dtype=np.float32)
    return gymnasium.spaces.Box(low=-np.inf, high=np.inf, shape=spec.shape, dtype=np.float32)


class MjavGymEnv(gymnasium.Env):
    """One ``mjav.suite`` task as a Gymnasium environment."""

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(
        self,
        task: str = "pointgoal",
        scene: str | None = None,
        split: str = "train",
        seed: int = 0,
        domain: str = "apartment",
        task_kwargs: dict[str, Any] | None = None,
        environment_kwargs: dict[str, Any] | None = None,
    ) -> None:
        """Build the suite task; ``task_kwargs`` are extra task options (e.g. ``depth_period``)."""
        self._load_args = dict(domain=domain, task=task, scene=scene, split=split,
                               task_kwargs=dict(task_kwargs or {}), environment_kwargs=environment_kwargs)
        self._seed = int(seed)
        self._env = self._build(self._seed)
        self._started = False  # whether an episode has been drawn from this build's stream
        self.observation_space = gymnasium.spaces.Dict(
            {k: space_from_spec(s) for k, s in self._env.observation_spec().items()}
        )
        self.action_space = space_from_spec(self._env.action_spec())
        if not isinstance(self.action_space, gymnasium.spaces.Discrete):
            raise TypeError(f"task {task!r} has a non-discrete action spec {self._env.action_spec()!r}")

    def _build(self, seed: int) -> dm_env.Environment:
        a = self._load_args
        kwargs = {**a["task_kwargs"], "split": a["split"], "seed": seed}
        if a["scene"] is not None:
            kwargs["scene"] = a["scene"]
        return suite.load(domain_name=a["domain"], task_name=a["task"], task_kwargs=kwargs,
                          environment_kwargs=a["environment_kwargs"])

    @property
    def dm_env(self) -> dm_env.Environment:
        """The wrapped dm_env environment."""
        return self._env

    def _obs(self, ts: dm_env.TimeStep) -> dict[str, np.ndarray]:
        # fresh writable arrays: the suite may hand out read-only cached ones (a spectrogram table's
        # entry repeats while the robot stands still), and Gymnasium users own what they are given
        return {k: np.array(ts.observation[k], dtype=np.float32) for k in self.observation_space.spaces}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[dict, dict]:
        """Start an episode. ``reset(seed=s)`` restarts everything from ``s`` (the episode stream and
        the per-episode randomness: the task is rebuilt with seed ``s``, about 0.1 s for a cached scene),
        so it gives the same episode and first observation every time; ``reset()`` continues the stream."""
        super().reset(seed=seed)
        # rebuilt unless this is the untouched env that was just built with this very seed
        if seed is not None and (int(seed) != self._seed or self._started):
            self._env.close()
            self._seed = int(seed)
            self._env = self._build(self._seed)
        self._started = True
        ts = self._env.reset()
        return self._obs(ts), dict(self._env.metrics())

    def step(self, action: Any) -> tuple[dict, float, bool, bool, dict]:
        """Apply a discrete action; returns (obs, reward, terminated, truncated, info=metrics)."""
        if isinstance(action, np.ndarray) and action.shape in ((), (1,)):
            action = action.reshape(()).item()
        valid = isinstance(action, (int, np.integer)) and not isinstance(action, bool)
        if not valid or not 0 <= int(action) < self.action_space.n:
            raise InvalidActionError(f"action {action!r} is outside {self.action_space}")
        ts = self._env.step(int(action))
        last = ts.last()
        truncated = bool(last and ts.discount is not None and ts.discount > 0.0)
        return self._obs(ts), float(ts.reward or 0.0), bool(last and not truncated), truncated, dict(self._env.metrics())

    def close(self) -> None:
        """Release the simulator."""
        self._env.close()


def register_envs() -> None:
    """Register one Gymnasium id per suite task (``TASK_IDS``; idempotent)."""
    for task, env_id in TASK_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point="mjav.envs.gym:MjavGymEnv", kwargs={"task": task})
