"""MjavVecEnv: worker processes, auto-reset, determinism, error surfacing and clean shutdown."""
from __future__ import annotations

import functools
import os
import time
from collections import OrderedDict

import dm_env
import numpy as np
import pytest
import torch
from dm_env import specs

from mjav.envs.vec import EnvWorkerError, MjavVecEnv, episode_log
from mjav.errors import InvalidActionError

LIMIT = 6  # steps before truncation


class TinyNav(dm_env.Environment):
    """A deterministic 1-D walk with the suite's observation keys: forward (1) steps towards the goal, stop (0) ends."""

    def __init__(self, seed: int, fail_step: int | None = None, hard_exit: bool = False, hang: bool = False) -> None:
        self._rng = np.random.default_rng(seed)
        self._fail_step, self._hard_exit, self._hang = fail_step, hard_exit, hang
        self._t, self._pos, self._goal, self._total = 0, 0, 0, 0

    def _obs(self) -> OrderedDict:
        on = float(self._t % 2 == 0)
        depth = np.full((8, 8, 1), float(self._goal - self._pos) * on, np.float32)
        return OrderedDict(depth=depth, pointgoal=np.array([self._goal - self._pos, self._t], np.float32),
                           spectrogram=np.full((5, 4, 2), self._goal, np.float32), depth_on=np.array([on], np.float32))

    def reset(self) -> dm_env.TimeStep:
        self._t, self._pos, self._goal = 0, 0, int(self._rng.integers(1, 4))
        return dm_env.restart(self._obs())

    def step(self, action: int) -> dm_env.TimeStep:
        self._t += 1
        self._total += 1
        if self._fail_step is not None and self._total >= self._fail_step:
            if self._hard_exit:
                os._exit(3)
            if self._hang:
                time.sleep(60)
            raise ZeroDivisionError("injected failure in TinyNav.step")
        if action == 0:
            return dm_env.termination(10.0 if self._pos == self._goal else 0.0, self._obs())
        self._pos += int(action == 1)
        if self._t >= LIMIT:
            return dm_env.truncation(-0.01, self._obs())
        return dm_env.transition(-0.01, self._obs())

    def metrics(self) -> dict:
        return {"success": float(self._pos == self._goal), "num_steps": self._t, "energy_joules": 2.0 * self._t}

    def observation_spec(self) -> OrderedDict:
        return OrderedDict(depth=specs.Array((8, 8, 1), np.float32), pointgoal=specs.Array((2,), np.float32),
                           spectrogram=specs.Array((5, 4, 2), np.float32), depth_on=specs.Array((1,), np.float32))

    def action_spec(self) -> specs.DiscreteArray:
        return specs.DiscreteArray(4)


def tiny_factory(index: int, seed: int, fail_env: int | None = None, **kwargs: object) -> TinyNav:
    """Env factory for the tests; ``fail_env`` gets the failure options."""
    return TinyNav(seed, **kwargs) if index == fail_env else TinyNav(seed)


def child_process_factory(index: int, seed: int) -> TinyNav:
    """Builds its env after running a process of its own, as the acoustic bake does."""
    import multiprocessing

    proc = multiprocessing.get_context("fork").Process(target=os.getpid)
    proc.start()
    proc.join()
    assert proc.exitcode == 0
    return TinyNav(seed)


def _assert_reaped(env: MjavVecEnv) -> None:
    for proc in env._procs:
        assert proc.exitcode is not None, "worker still running after close()"
        assert not os.path.exists(f"/proc/{proc.pid}") or "Z" not in open(f"/proc/{proc.pid}/stat").read().split()[2]


def test_shapes_autoreset_timeouts_and_logs() -> None:
    with MjavVecEnv(tiny_factory, num_envs=3, num_workers=2, base_seed=5, track_energy="energy_joules") as env:
        obs = env.get_observations()
        assert env.num_actions == 4 and env.num_envs == 3
        assert obs["depth"].shape == (3, 1, 8, 8) and obs["spectrogram"].shape == (3, 2, 5, 4)
        assert obs["pointgoal"].shape == (3, 2) and obs["depth_on"].shape == (3, 1)
        forward = torch.ones(3, dtype=torch.long)
        saw_timeout = False
        for t in range(1, LIMIT + 1):
            obs, rew, dones, extras = env.step(forward)
            assert torch.allclose(extras["step_energy"], torch.full((3,), 2.0))
            if t < LIMIT:
                assert not dones.any() and (env.episode_length_buf == t).all()
        saw_timeout = bool(extras["time_outs"].all())
        assert saw_timeout and dones.all() and (env.episode_length_buf == 0).all()
        assert torch.all(obs["pointgoal"][:, 1] == 0), "finished envs must return their next episode's first obs"
        assert set(extras["log"]) >= {"Metrics/success", "Metrics/num_steps"}
        assert extras["log"]["Metrics/num_steps"].tolist() == [LIMIT] * 3
        # Stopping terminates (discount 0): done without time-out.
        _, rew, dones, extras = env.step(torch.zeros(3, 1))
        assert dones.all() and not extras["time_outs"].any() and (rew == 0).all()
    _assert_reaped(env)


def test_seeds_are_base_plus_index_and_one_hot_actions() -> None:
    with MjavVecEnv(tiny_factory, num_envs=2, num_workers=2, base_seed=10) as a, \
            MjavVecEnv(tiny_factory, num_envs=1, num_workers=1, base_seed=11) as b:
        assert torch.equal(a.get_observations()["spectrogram"][1], b.get_observations()["spectrogram"][0])
        one_hot = torch.nn.functional.one_hot(torch.tensor([1, 1]), 4).float()
        for _ in range(LIMIT):
            oa, ra, _, _ = a.step(one_hot)
            ob, rb, _, _ = b.step(torch.tensor([1]))
        assert torch.equal(oa["spectrogram"][1], ob["spectrogram"][0]) and ra[1] == rb[0]


def test_held_envs_keep_their_state_and_go_on_where_they_stood() -> None:
    with MjavVecEnv(tiny_factory, num_envs=2, num_workers=2, base_seed=5) as env, \
            MjavVecEnv(tiny_factory, num_envs=2, num_workers=1, base_seed=5) as twin:
        fwd = torch.ones(2, dtype=torch.long)
        env.step(fwd)
        twin.step(fwd)
        before = env.get_observations()["pointgoal"][1].clone()
        for _ in range(3):  # env 1 held: no step, no reward, the same observation
            obs, rew, dones, _ = env.step(fwd, torch.tensor([True, False]))
            assert rew[1] == 0 and not dones[1] and torch.equal(obs["pointgoal"][1], before)
        assert env.episode_length_buf.tolist() == [4, 1]
        obs, rew, _, _ = env.step(fwd)  # released: its second step, as the twin's that was never held
        twin_obs, twin_rew, _, _ = twin.step(fwd)
        assert torch.equal(obs["pointgoal"][1], twin_obs["pointgoal"][1]) and rew[1] == twin_rew[1]
        with pytest.raises(ValueError, match="active has 3 entries for 2 envs"):
            env.step(fwd, torch.ones(3, dtype=torch.bool))


def test_invalid_actions_raise_clear_errors() -> None:
    with MjavVecEnv(tiny_factory, num_envs=2, num_workers=1) as env:
        with pytest.raises(InvalidActionError, match="action 7 of env 1"):
            env.step(torch.tensor([0, 7]))
        with pytest.raises(InvalidActionError, match="shape"):
            env.step(torch.zeros(3, dtype=torch.long))
        with pytest.raises(InvalidActionError, match="whole numbers"):
            env.step(torch.tensor([0.5, 1.0]))


def test_worker_exception_surfaces_with_env_scene_episode_and_traceback() -> None:
    factory = functools.partial(tiny_factory, fail_env=2, fail_step=3)
    env = MjavVecEnv(factory, num_envs=4, num_workers=2, step_timeout=20)
    start = time.monotonic()
    with pytest.raises(EnvWorkerError) as info:
        for _ in range(5):
            env.step(torch.ones(4, dtype=torch.long))
    message = str(info.value)
    assert "env 2 " in message and "scene" in message and "episode #0 of env 2" in message
    assert "ZeroDivisionError: injected failure" in message and "Traceback" in message and "TinyNav.step" in message
    assert time.monotonic() - start < 15
    _assert_reaped(env)


def test_dead_and_hung_workers_raise_instead_of_hanging() -> None:
    dead = MjavVecEnv(functools.partial(tiny_factory, fail_env=0, fail_step=1, hard_exit=True), num_envs=2, num_workers=2)
    with pytest.raises(EnvWorkerError, match="exit code 3"):
        dead.step(torch.ones(2, dtype=torch.long))
    _assert_reaped(dead)
    hung = MjavVecEnv(functools.partial(tiny_factory, fail_env=1, fail_step=1, hang=True), num_envs=2, num_workers=2,
                      step_timeout=1.5)
    start = time.monotonic()
    with pytest.raises(EnvWorkerError, match="no reply within 2 s"):
        hung.step(torch.ones(2, dtype=torch.long))
    assert time.monotonic() - start < 12
    _assert_reaped(hung)


def test_envs_may_start_processes_of_their_own() -> None:
    with MjavVecEnv(child_process_factory, num_envs=1, num_workers=1) as env:
        assert env.step(torch.ones(1, dtype=torch.long))[0]["pointgoal"].shape == (1, 2)


def test_construction_failure_is_reported() -> None:
    with pytest.raises(EnvWorkerError, match="during construct: TypeError"):
        MjavVecEnv(functools.partial(tiny_factory, fail_env=0, bogus=1), num_envs=1, num_workers=1)


def test_close_is_idempotent_and_step_after_close_raises() -> None:
    env = MjavVecEnv(tiny_factory, num_envs=2, num_workers=2)
    pids = env.worker_pids
    env.close()
    env.close()
    _assert_reaped(env)
    assert all(p is not None for p in pids)
    with pytest.raises(EnvWorkerError, match="closed"):
        env.step(torch.ones(2, dtype=torch.long))


def test_episode_log_means_only_numeric_metrics() -> None:
    log = episode_log([{"env": 0, "success": 1.0, "name": "x"}, {"env": 1, "success": 0.0, "spl": 0.5}])
    assert set(log) == {"Metrics/success", "Metrics/spl"}
    assert log["Metrics/success"].tolist() == [1.0, 0.0] and log["Metrics/spl"].tolist() == [0.5]
    assert episode_log([]) == {}



def _worker_thread_names() -> list[str]:
    from mjav.envs.worker import SuiteEnvFactory

    with MjavVecEnv(SuiteEnvFactory("pointgoal", scenes=("room_0",), split="val", task_kwargs={"depth_size": 16}),
                    num_envs=1, num_workers=1, start_method="spawn") as env:
        env.step(torch.tensor([1]))  # a rendered frame: llvmpipe has started whatever threads it starts
        task = f"/proc/{env._procs[0].pid}/task"
        return [open(f"{task}/{t}/comm").read().strip() for t in os.listdir(task)]


@pytest.mark.skipif(not os.path.isdir("/proc/self/task"), reason="reads thread names from /proc (Linux)")
def test_workers_render_depth_without_rasteriser_threads(monkeypatch) -> None:
    monkeypatch.setenv("LP_NUM_THREADS", "2")  # the control: a variable the user sets is kept
    if not any(n.startswith("llvmpipe") for n in _worker_thread_names()):
        pytest.skip("depth is not rendered by Mesa llvmpipe here")
    monkeypatch.delenv("LP_NUM_THREADS")
    names = _worker_thread_names()
    assert not [n for n in names if n.startswith("llvmpipe")], names
