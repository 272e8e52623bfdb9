"""An rsl-rl ``VecEnv`` over dm_env environments that run in worker processes.

Each worker process holds one or more environments. Observations travel through shared memory (one
float32 (num_envs, ...) array per observation key, images as (C, H, W)); pipes carry only actions,
rewards, flags and per-episode metrics. Finished episodes are reset in the worker, so the observation
returned for a finished environment is the first one of its next episode (rsl-rl's convention).

Environment ``i`` is built by ``env_factory(i, base_seed + i)``; the factory must be picklable (a top-level
function, a ``functools.partial`` of one, or ``SuiteEnvFactory``). Workers start from a forkserver by
default (fast to start and to exit; the factory's module is preloaded once), else by spawn. A worker that raises sends its traceback
and the parent re-raises it as ``EnvWorkerError`` naming the env, scene and episode; a worker that dies or
hangs is detected by polling with a liveness check and a timeout, never by blocking forever.

Timeouts: building and the first reset get ``start_timeout`` (900 s: scene builds and acoustic bakes
run there). A step's allowance is derived from what was measured (``step_timeout=None``, the default):
STEP_TIMEOUT_FACTOR (20) x the slowest step so far, RESET_TIMEOUT_FACTOR (5) x that first reset, and at
least ``min_step_timeout`` (30 s). The reset counts because episodes end and reset inside ``step``, all of a
worker's envs at once when they truncate together, and the first reset also carries the first-use costs:
so the first steps, before such a step has been timed, are not cut short. A number fixes the allowance.
"""
from __future__ import annotations

import contextlib
import multiprocessing as mp
import multiprocessing.connection as mp_connection
import os
import sys
import time
import weakref
from collections.abc import Callable, Iterator
from typing import Any

import dm_env
import numpy as np
import torch
from multiprocessing import shared_memory
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from mjav.envs.worker import SuiteEnvFactory, one_thread_per_worker, worker_main
from mjav.errors import InvalidActionError, MjavError

EnvFactory = Callable[[int, int], dm_env.Environment]
#: A step is given this many times the slowest step (or the first reset) measured before it is reported hung.
STEP_TIMEOUT_FACTOR = 20.0
#: ... and this many times the first reset of all envs (a step may reset all of a worker's envs at once).
RESET_TIMEOUT_FACTOR = 5.0


class EnvWorkerError(MjavError, RuntimeError):
    """An environment worker raised, died or stopped answering."""

    #: the exit status of a command line stopped by one (EX_TEMPFAIL): restartable, unlike a config error (1),
    #: since the worker may have been killed from outside (the OOM killer) and a resumed run continues
    exit_code = 75


class MjavVecEnv(VecEnv):
    """``num_envs`` environments in ``num_workers`` processes, stepped in lock-step."""

    def __init__(
        self,
        env_factory: EnvFactory,
        num_envs: int | None = None,
        num_workers: int | None = None,
        base_seed: int = 0,
        device: str | torch.device = "cpu",
        max_episode_length: int = 500,
        start_method: str | None = None,
        step_timeout: float | None = None,
        start_timeout: float = 900.0,
        min_step_timeout: float = 30.0,
        track_energy: str | None = None,
        cfg: dict | None = None,
    ) -> None:
        """Start the workers, build and reset every env (``start_timeout`` covers scene building).

        ``step_timeout`` None derives each step's allowance from the measured step and reset times (module
        docstring); a number fixes it.

        ``track_energy`` names a cumulative ``env.metrics()`` entry (e.g. ``"energy_joules"``) whose increase
        each step is returned as ``extras["step_energy"]`` (N,), for energy-constrained training.
        """
        cores = os.cpu_count() or 1
        for option, value in (("num_envs", num_envs), ("num_workers", num_workers)):
            # checked against None, not truthiness: num_envs=0 used to mean "one per core"
            if value is not None and (isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1):
                raise ValueError(f"MjavVecEnv: {option}={value!r} is not allowed; it must be an integer >= 1 "
                                 "(or None: one per CPU core)")
        self.num_envs = int(cores if num_envs is None else num_envs)
        workers = int(min(cores if num_workers is None else num_workers, self.num_envs))
        self.device = torch.device(device)
        self.max_episode_length = int(max_episode_length)
        self.episode_length_buf = torch.zeros(self.num_envs, dtype=torch.long, device=self.device)
        self._fixed_step_timeout = None if step_timeout is None else float(step_timeout)
        self.min_step_timeout, self.track_energy = float(min_step_timeout), track_energy
        self._slowest_step = self._reset_seconds = 0.0
        self.base_seed = int(base_seed)
        self.cfg = dict(cfg or {}, num_envs=self.num_envs, num_workers=workers, base_seed=self.base_seed)
        self._factory = env_factory
        self._closed = False
        self._procs: list[mp.process.BaseProcess] = []
        self._shm: list[shared_memory.SharedMemory] = []
        self._conns: list[mp_connection.Connection] = []
        self._slices = [s for s in np.array_split(np.arange(self.num_envs), workers)]
        # Closes the workers if the env is garbage-collected or the interpreter exits without close().
        self._finalizer = weakref.finalize(self, _shutdown, self._conns, self._procs, self._shm, 1.0)
        ctx = _context(start_method, env_factory)
        self._rerun_main = _main_rerun_reason(env_factory)
        try:
            for indices in self._slices:
                parent, child = ctx.Pipe()
                seeds = [self.base_seed + int(i) for i in indices]
                proc = ctx.Process(
                    target=worker_main, args=(child, env_factory, indices.tolist(), seeds, self.track_energy),
                    daemon=False,  # an env may start processes of its own (the acoustic bake does)
                )
                with _main_module_kept_out(self._rerun_main is None):
                    proc.start()
                child.close()
                self._procs.append(proc)
                self._conns.append(parent)
            specs = self._gather(start_timeout, "start")
            self._check_specs(specs)
            layout = {}
            self._buffers: dict[str, np.ndarray] = {}
            for key, shape in self.obs_shapes.items():
                full = (self.num_envs, *shape)
                shm = shared_memory.SharedMemory(create=True, size=max(4 * int(np.prod(full)), 1))
                self._shm.append(shm)
                self._buffers[key] = np.ndarray(full, dtype=np.float32, buffer=shm.buf)
                layout[key] = (shm.name, full)
            self._broadcast(lambda w: ("buffers", layout))
            self._gather(start_timeout, "start")
            started = time.monotonic()
            self._broadcast(lambda w: ("reset", None))
            self._gather(start_timeout, "reset")
            self._reset_seconds = time.monotonic() - started
        except BaseException:
            self.close()
            raise
        self._obs = self._read_obs()

    # ----------------------------------------------------------------------------------------- protocol
    def _broadcast(self, message: Callable[[int], tuple]) -> None:
        for w, conn in enumerate(self._conns):
            try:
                conn.send(message(w))
            except (BrokenPipeError, OSError):
                self._raise(w, None, "it closed its pipe")

    @property
    def step_timeout(self) -> float:
        """Seconds the next step may take before its worker is reported hung (see the module docstring)."""
        if self._fixed_step_timeout is not None:
            return self._fixed_step_timeout
        return max(self.min_step_timeout, STEP_TIMEOUT_FACTOR * self._slowest_step,
                   RESET_TIMEOUT_FACTOR * self._reset_seconds)

    def _timeout_basis(self) -> str:
        if self._fixed_step_timeout is not None:
            return "the fixed step_timeout"
        return (f"{STEP_TIMEOUT_FACTOR:.0f}x the slowest step ({self._slowest_step:.3g} s), {RESET_TIMEOUT_FACTOR:.0f}x "
                f"the first reset ({self._reset_seconds:.3g} s), at least {self.min_step_timeout:.0f} s; "
                "set step_timeout to change it")

    def _gather(self, timeout: float, phase: str, basis: str = "") -> list[Any]:
        """Collect one reply per worker, polling so that a dead or hung worker raises instead of blocking."""
        results: list[Any] = [None] * len(self._conns)
        pending = dict(enumerate(self._conns))
        deadline = time.monotonic() + timeout
        while pending:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                w = next(iter(pending))
                self._raise(w, None, f"no reply within {timeout:.0f} s during {phase}" + (f" ({basis})" if basis else ""))
            ready = mp_connection.wait(list(pending.values()), timeout=min(1.0, remaining))
            for w, conn in list(pending.items()):
                if conn in ready:
                    try:
                        status, payload = conn.recv()
                    except (EOFError, OSError):
                        self._procs[w].join(timeout=2.0)
                        hint = ""
                        if phase == "start" and self._rerun_main:
                            hint = (f"; the worker re-ran {self._rerun_main}: start the envs under "
                                    f"`if __name__ == \"__main__\":` in that script (its traceback is above)")
                        self._raise(w, None, f"its pipe closed during {phase} (exit code {self._procs[w].exitcode}){hint}")
                    if status == "error":
                        self._raise(w, payload, "it raised")
                    results[w] = payload
                    del pending[w]
                elif not self._procs[w].is_alive():
                    self._raise(w, None, f"it died with exit code {self._procs[w].exitcode} during {phase}")
        return results

    def _raise(self, w: int, payload: dict | None, why: str) -> None:
        envs = f"envs {self._slices[w][0]}-{self._slices[w][-1]}"
        if payload is None:
            message = f"env worker {w} ({envs}) failed: {why}"
        else:
            message = (
                f"env {payload['index']} (scene {payload['scene']!r}, episode {payload['episode']}) raised in worker "
                f"{w} during {payload['phase']}: {payload['error']}\n--- worker traceback ---\n{payload['traceback']}"
            )
        self.close(grace=1.0)
        raise EnvWorkerError(message)

    def _check_specs(self, specs: list[dict]) -> None:
        first = specs[0]
        for w, spec in enumerate(specs[1:], start=1):
            if spec != first:
                raise EnvWorkerError(f"env worker {w} has observation/action specs {spec}, worker 0 has {first}")
        self.obs_shapes: dict[str, tuple[int, ...]] = {k: tuple(v) for k, v in first["obs"].items()}
        self.num_actions = int(first["num_actions"])

    def _read_obs(self) -> TensorDict:
        # A copy: the shared buffers are overwritten by the next step while storage still holds these.
        return TensorDict(
            {k: torch.tensor(v, device=self.device) for k, v in self._buffers.items()}, batch_size=[self.num_envs], device=self.device
        )

    # ----------------------------------------------------------------------------------------- VecEnv API
    def get_observations(self) -> TensorDict:
        """Current observations: images (N, C, H, W), vectors (N, D), all float32."""
        return self._obs

    def action_indices(self, actions: torch.Tensor | np.ndarray) -> np.ndarray:
        """Integer actions (N,) from indices (N,) / (N, 1) or one-hot rows (N, num_actions)."""
        a = torch.as_tensor(actions).detach().cpu()
        if a.ndim == 2 and a.shape[1] == self.num_actions and self.num_actions > 1:
            a = a.argmax(dim=1)
        elif a.ndim == 2 and a.shape[1] == 1:
            a = a[:, 0]
        if a.ndim != 1 or a.shape[0] != self.num_envs:
            raise InvalidActionError(
                f"actions must have shape ({self.num_envs},), ({self.num_envs}, 1) or ({self.num_envs}, "
                f"{self.num_actions}), got {tuple(a.shape)}"
            )
        if a.is_floating_point() and (not torch.isfinite(a).all() or (a != a.round()).any()):
            raise InvalidActionError(f"action indices must be whole numbers, got {a.tolist()}")
        idx = a.long().numpy()
        bad = np.flatnonzero((idx < 0) | (idx >= self.num_actions))
        if bad.size:
            raise InvalidActionError(f"action {idx[bad[0]]} of env {bad[0]} is outside [0, {self.num_actions})")
        return idx

    def step(self, actions: torch.Tensor, active: torch.Tensor | np.ndarray | None = None,
             ) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        """Step every env; returns (obs, rewards (N,), dones (N,) long, extras with time_outs and log).

        ``active`` (N,) bool: only those envs step; the others keep their state and observation (reward 0,
        not done) and cost nothing. An evaluation holds the envs that have played their share of the fixed
        episodes, where they used to play on uncounted (17% of the env steps of a 1,000-episode test run
        and 29% of a 100-episode val run of the 2M audio-visual agent with 16 envs).
        """
        if self._closed:
            raise EnvWorkerError("step() on a closed MjavVecEnv")
        idx = self.action_indices(actions)
        mask = None if active is None else np.asarray(torch.as_tensor(active).cpu(), dtype=bool).reshape(-1)
        if mask is not None and mask.shape != (self.num_envs,):
            raise ValueError(f"MjavVecEnv.step: active has {mask.shape[0]} entries for {self.num_envs} envs")
        started = time.monotonic()
        self._broadcast(lambda w: ("step", (idx[self._slices[w]], None if mask is None else mask[self._slices[w]])))
        results = self._gather(self.step_timeout, "step", self._timeout_basis())
        self._slowest_step = max(self._slowest_step, time.monotonic() - started)
        rewards = np.concatenate([r["rewards"] for r in results])
        dones = np.concatenate([r["dones"] for r in results])
        time_outs = np.concatenate([r["time_outs"] for r in results])
        finished = [ep for r in results for ep in r["finished"]]
        self._obs = self._read_obs()
        done_t = torch.as_tensor(dones, dtype=torch.long, device=self.device)
        self.episode_length_buf += 1 if mask is None else torch.as_tensor(mask, device=self.device).long()
        self.episode_length_buf[done_t.bool()] = 0
        extras: dict[str, Any] = {
            "time_outs": torch.as_tensor(time_outs, dtype=torch.float32, device=self.device),
            "log": episode_log(finished),
            "finished": finished,
        }
        if self.track_energy:
            extras["step_energy"] = torch.as_tensor(
                np.concatenate([r["step_energy"] for r in results]), dtype=torch.float32, device=self.device
            )
        return self._obs, torch.as_tensor(rewards, dtype=torch.float32, device=self.device), done_t, extras

    def close(self, grace: float = 5.0) -> None:
        """Stop every worker (politely, then by force after ``grace`` s) and reap it; safe to call twice."""
        if self._closed:
            return
        self._closed = True
        self._buffers = {}  # views into the shared memory freed below
        self._finalizer.detach()
        _shutdown(self._conns, self._procs, self._shm, grace)
        self._shm = []

    @property
    def worker_pids(self) -> list[int | None]:
        """Process ids of the workers (for monitoring and tests)."""
        return [p.pid for p in self._procs]

    def __enter__(self) -> MjavVecEnv:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _shutdown(conns: list, procs: list, shms: list, grace: float = 5.0) -> None:
    """Ask the workers to close, terminate/kill the ones that do not, reap them all, free the shared memory."""
    for conn in conns:
        try:
            conn.send(("close", None))
        except (BrokenPipeError, OSError):
            pass
    deadline = time.monotonic() + grace
    for proc in procs:
        proc.join(timeout=max(deadline - time.monotonic(), 0.0))
        if proc.is_alive():
            proc.terminate()
            proc.join(timeout=2.0)
        if proc.is_alive():
            proc.kill()
            proc.join()
    for conn in conns:
        conn.close()
    for shm in shms:  # the workers have exited (or were killed): free the segments
        shm.close()
        shm.unlink()


def _main_rerun_reason(factory: EnvFactory) -> str | None:
    """Why the workers must re-run the program's main module (None: they need nothing from it).

    multiprocessing's spawn and forkserver children re-run the parent's main script before unpickling
    their target, so a script without an ``if __name__ == "__main__":`` guard would start envs again in
    every worker, which fails there. Workers re-run it only when they need something defined by it:
    the env factory itself, or a scene source the script registered (``program_sources``).
    """
    from mjav.scenes.sources import program_sources

    main = sys.modules.get("__main__")
    where = getattr(main, "__file__", None) or getattr(getattr(main, "__spec__", None), "name", None) or "__main__"
    target = getattr(factory, "func", factory)
    if (getattr(target, "__module__", None) or type(target).__module__) == "__main__":
        return f"{where} (the env factory is defined there)"
    names = program_sources()
    if names:
        return f"{where} (it registers the scene source(s) {', '.join(map(repr, names))})"
    return None


@contextlib.contextmanager
def _main_module_kept_out(active: bool) -> Iterator[None]:
    """While a process starts: hide the main module's file and spec, so the child does not re-run it."""
    main = sys.modules.get("__main__") if active else None
    if main is None:
        yield
        return
    saved = {key: vars(main)[key] for key in ("__file__", "__spec__") if key in vars(main)}
    main.__dict__.pop("__file__", None)
    main.__spec__ = None
    try:
        yield
    finally:
        main.__dict__.pop("__spec__", None)
        main.__dict__.update(saved)


def _context(start_method: str | None, factory: EnvFactory) -> mp.context.BaseContext:
    """A forkserver context preloading the worker and factory modules (spawn where there is no forkserver)."""
    if start_method is None:
        start_method = "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"
    if start_method == "fork":
        raise ValueError("start_method 'fork' is unsafe with torch/OpenGL in the trainer; use 'forkserver' or 'spawn'")
    ctx = mp.get_context(start_method)
    one_thread_per_worker()
    if start_method == "forkserver":
        # Every forked child re-runs the trainer's main module; Python 3.11's forkserver ignores a '__main__'
        # preload, so preload the heavy libraries the trainer already holds (else each worker spends seconds
        # importing torch) along with the worker and factory modules.
        target = getattr(factory, "func", factory)  # functools.partial -> its function
        modules = ["mjav.envs.worker", getattr(target, "__module__", None) or type(target).__module__]
        modules += [m for m in ("numpy", "torch", "tensordict", "rsl_rl", "mujoco", "scipy") if m in sys.modules]
        ctx.set_forkserver_preload(list(dict.fromkeys(m for m in modules if m and m != "__main__")))
    return ctx


def episode_log(finished: list[dict[str, Any]]) -> dict[str, torch.Tensor]:
    """rsl-rl ``extras["log"]`` entries: the mean over finished episodes of each numeric metric."""
    keys = dict.fromkeys(k for ep in finished for k, v in ep.items() if k != "env" and _is_number(v))
    return {
        f"Metrics/{k}": torch.tensor([float(ep[k]) for ep in finished if k in ep], dtype=torch.float32) for k in keys
    }


def _is_number(value: Any) -> bool:
    return isinstance(value, (bool, int, float, np.integer, np.floating)) or (
        isinstance(value, np.ndarray) and value.size == 1
    )
