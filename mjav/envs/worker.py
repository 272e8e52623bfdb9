"""What runs inside each ``MjavVecEnv`` worker process (see ``mjav.envs.vec``); imports no torch itself.

Kept free of torch and rsl-rl so that worker processes stay small and start fast (an audio task's
spectrogram sensor loads torch for its FFTs, :mod:`mjav.sensors.fft`).
"""
from __future__ import annotations

import os
import signal
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from multiprocessing import shared_memory
from typing import Any

import dm_env
import numpy as np


#: what each worker process asks of its libraries: one BLAS/OpenMP thread, and Mesa's llvmpipe rendering
#: in the calling thread (0: no rasteriser threads; by default it starts one per core in every worker)
WORKER_THREAD_VARS = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
                      "LP_NUM_THREADS": "0"}


def one_thread_per_worker() -> None:
    """Ask the libraries of worker processes started from now on for one thread each (``WORKER_THREAD_VARS``).

    N workers on N cores, each spreading small matrix products over every core, measured 10-100x
    slower products. Without llvmpipe's own threads a 128^2 depth frame took (``python -m mjav.bench``,
    2-core Xeon, 2026-12-16, BENCHMARKS.md): one worker 3.36-3.39 -> 2.46-2.49 ms, two workers on a quiet
    host 2.26-2.36 -> 2.17-2.39 (no change), two workers beside a training 2.57-2.67 -> 2.09-2.23; the
    frames are bit-identical. Call before the first worker starts (it imports numpy); a variable the
    user has set is kept.
    """
    for var, value in WORKER_THREAD_VARS.items():
        os.environ.setdefault(var, value)


@dataclass(frozen=True)
class SuiteEnvFactory:
    """Picklable factory of ``mjav.suite`` environments; env ``i`` gets scene ``scenes[i % len(scenes)]``."""

    task: str
    scenes: tuple[str, ...] | None = None
    split: str = "train"
    domain: str = "apartment"
    task_kwargs: dict[str, Any] = field(default_factory=dict)
    environment_kwargs: dict[str, Any] | None = None
    #: evaluation: env i visits fixed episodes i, i + stride, ... so the envs share the set exactly once
    episode_stride: int | None = None

    def scene_for(self, index: int) -> str | None:
        """The scene of env ``index`` (None: the suite's default)."""
        return self.scenes[index % len(self.scenes)] if self.scenes else None

    def __call__(self, index: int, seed: int) -> dm_env.Environment:
        """Build env ``index`` with ``seed``."""
        from mjav import suite

        kwargs = {**self.task_kwargs, "split": self.split, "seed": int(seed)}
        if self.episode_stride is not None:
            kwargs.update(episode_sampling="fixed", episode_offset=index, episode_stride=self.episode_stride)
        scene = self.scene_for(index)
        if self.episode_stride is not None and self.scenes:
            # evaluation: every env holds the same fixed set over all the scenes (one scene per env
            # would give each env its own set, so strided indices would repeat and skip episodes)
            kwargs["scene"] = list(self.scenes)
        elif scene is not None:
            kwargs["scene"] = scene
        return suite.load(
            domain_name=self.domain, task_name=self.task, task_kwargs=kwargs, environment_kwargs=self.environment_kwargs
        )


def as_chw(value: Any) -> np.ndarray:
    """Observation as float32, images moved from (H, W, C) to (C, H, W) for the CNNs."""
    arr = np.asarray(value, dtype=np.float32)
    return arr.transpose(2, 0, 1) if arr.ndim == 3 else arr.reshape(-1) if arr.ndim == 0 else arr


def observation_specs(env: Any) -> dict:
    """``{"obs": {key: shape as the policy sees it (as_chw)}, "num_actions": n}`` of a suite env."""
    obs = {k: as_chw(np.zeros(s.shape, np.float32)).shape for k, s in env.observation_spec().items()}
    action = env.action_spec()
    if not hasattr(action, "num_values"):
        raise TypeError(f"MjavVecEnv needs a DiscreteArray action spec, got {action!r}")
    return {"obs": obs, "num_actions": int(action.num_values)}


def _energy(env: Any, key: str) -> float:
    metrics = env.metrics()
    if key not in metrics:
        raise KeyError(f"track_energy={key!r} is not among env.metrics() keys {sorted(metrics)}")
    return float(metrics[key])


class _Envs:
    """The worker's environments, with the bookkeeping needed for error reports and energy deltas."""

    def __init__(self, factory: Callable, indices: list[int], track_energy: str | None) -> None:
        self.factory, self.indices, self.track_energy = factory, indices, track_energy
        self.envs: list[Any] = []
        self.episodes = [0] * len(indices)  # episodes started per env, for error reports
        self.energy = [0.0] * len(indices)
        self.context = (indices[0], "construct")  # (env index, phase) of the call in progress
        self.views: dict[str, np.ndarray] = {}
        self.shm: list[shared_memory.SharedMemory] = []

    def attach(self, layout: dict[str, tuple[str, tuple[int, ...]]]) -> None:
        # Attach the trainer's shared observation arrays; the trainer owns (and unlinks) them.
        for key, (name, shape) in layout.items():
            shm = shared_memory.SharedMemory(name=name)
            self.shm.append(shm)
            self.views[key] = np.ndarray(shape, dtype=np.float32, buffer=shm.buf)

    def build(self, seeds: list[int]) -> None:
        for index, seed in zip(self.indices, seeds):
            self.context = (index, "construct")
            self.envs.append(self.factory(index, seed))

    def _episode(self, index: int) -> Any:
        k = self.indices.index(index)
        return getattr(self.envs[k], "episode", None) if k < len(self.envs) else None

    def scene(self, index: int) -> str | None:
        """The scene of env ``index``: its running episode's, else the factory's choice."""
        scene = getattr(self._episode(index), "scene", None)
        if scene is None and hasattr(self.factory, "scene_for"):
            scene = self.factory.scene_for(index)
        return scene

    def episode_id(self, index: int) -> str:
        """The running episode's id (``env.episode.episode_id``), else its count in this env."""
        own = getattr(self._episode(index), "episode_id", None)
        count = self.episodes[self.indices.index(index)]
        return f"{own}" if own is not None else f"#{max(count - 1, 0)} of env {index}"

    def write(self, k: int, observation: dict) -> None:
        row = self.indices[k]
        for key, view in self.views.items():
            view[row] = as_chw(observation[key])

    def reset_one(self, k: int) -> None:
        self.context = (self.indices[k], "reset")
        ts = self.envs[k].reset()
        self.episodes[k] += 1
        self.write(k, ts.observation)
        if self.track_energy:
            self.energy[k] = _energy(self.envs[k], self.track_energy)

    def step(self, actions: np.ndarray, active: np.ndarray | None = None) -> dict:
        """Step each env by its action; an env with ``active[k]`` False is left as it is (reward 0, not done,
        its observation rows unchanged)."""
        n = len(self.envs)
        out = {"rewards": np.zeros(n, np.float32), "dones": np.zeros(n, np.int64), "time_outs": np.zeros(n, np.float32),
               "finished": [], "step_energy": np.zeros(n, np.float32)}
        for k, env in enumerate(self.envs):
            if active is not None and not active[k]:
                continue
            self.context = (self.indices[k], "step")
            ts = env.step(int(actions[k]))
            out["rewards"][k] = float(ts.reward or 0.0)
            if self.track_energy:
                now = _energy(env, self.track_energy)
                out["step_energy"][k], self.energy[k] = now - self.energy[k], now
            if ts.last():
                out["dones"][k] = 1
                out["time_outs"][k] = float(ts.discount is not None and ts.discount > 0.0)  # dm_env: 1.0 = truncated
                metrics = {key: _plain(v) for key, v in env.metrics().items()}
                episode = getattr(env, "episode", None)  # which episode finished: evaluation counts each once
                ids = {"episode_id": episode.episode_id, "scene": episode.scene} if episode is not None else {}
                out["finished"].append({"env": self.indices[k], **ids, **metrics})
                self.reset_one(k)
            else:
                self.write(k, ts.observation)
        return out

    def close(self) -> None:
        for env in self.envs:
            try:
                env.close()
            except Exception:  # noqa: BLE001 - closing is best effort on the way out
                pass
        self.views = {}
        for shm in self.shm:
            shm.close()


def _plain(value: Any) -> Any:
    """Metrics as plain Python values (picklable, JSON-friendly)."""
    if isinstance(value, np.ndarray):
        return value.item() if value.size == 1 else value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value


def worker_main(conn: Any, factory: Callable, indices: list[int], seeds: list[int], track_energy: str | None) -> None:
    """Serve commands (buffers, reset, step, close) for the envs ``indices`` until told to close."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the trainer's to handle; it then closes us
    envs = _Envs(factory, indices, track_energy)
    try:
        envs.build(seeds)
        conn.send(("ok", observation_specs(envs.envs[0])))
        while True:
            try:
                command, data = conn.recv()
            except (EOFError, OSError):
                break  # the trainer went away
            if command == "close":
                conn.send(("ok", None))
                break
            if command == "buffers":
                envs.attach(data)
                conn.send(("ok", None))
            elif command == "reset":
                for k in range(len(envs.envs)):
                    envs.reset_one(k)
                conn.send(("ok", None))
            elif command == "step":
                conn.send(("ok", envs.step(*data)))  # (actions, active mask or None)
            else:
                raise ValueError(f"unknown worker command {command!r}")
    except Exception as exc:  # noqa: BLE001 - every failure is reported to the trainer
        index, phase = envs.context
        try:
            scene, episode = envs.scene(index), envs.episode_id(index)
        except Exception:  # noqa: BLE001 - the report must go out even if describing the env fails
            scene, episode = None, "unknown"
        try:
            conn.send(("error", {"index": index, "phase": phase, "scene": scene, "episode": episode,
                                 "error": f"{type(exc).__name__}: {exc}", "traceback": traceback.format_exc()}))
        except (BrokenPipeError, OSError):
            pass
    finally:
        envs.close()
        conn.close()
