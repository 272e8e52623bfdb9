"""Checkpoints survive kills: atomic saves, resume from the newest one that loads, clean SIGTERM/SIGINT;
config class names limited to mjav/train/rsl_rl; a hung env worker is reported within the derived timeout."""
from __future__ import annotations

import functools
import os
import random
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from mjav.rl.checkpoints import (CheckpointError, checkpoint_files, load_checkpoint, newest_readable, save_checkpoint)
from mjav.rl.config import ConfigError, build_config, load_config, save_config
from mjav.rl.interrupt import TrainingInterrupted, signals_deferred, stop_on_signals
from mjav.rl.checkpoints import latest_checkpoint
from mjav.rl.cli import train_main

TINY = ["--preset", "pointgoal", "--budget", "test", "--set", "env.num_envs=1", "--set", "runner.num_steps_per_env=2"]


# ----------------------------------------------------------------------------------------------- unit
def test_an_interrupted_save_leaves_the_old_file_and_no_partial_one(tmp_path: Path, monkeypatch) -> None:
    path = tmp_path / "model_3.pt"
    save_checkpoint({"iter": 3, "w": torch.ones(4)}, path)

    def half_then_kill(obj, f, *args, **kwargs):  # writes some bytes, then the "signal" lands
        Path(f).write_bytes(b"PK\x03\x04 partial")
        raise KeyboardInterrupt

    monkeypatch.setattr(torch, "save", half_then_kill)
    with pytest.raises(KeyboardInterrupt):
        save_checkpoint({"iter": 3, "w": torch.zeros(4)}, path)
    assert torch.equal(load_checkpoint(path)["w"], torch.ones(4)), "the complete old file is untouched"
    assert [p.name for p in tmp_path.iterdir()] == ["model_3.pt"], "no temporary file is left behind"


def test_config_is_written_atomically(tmp_path: Path, monkeypatch) -> None:
    cfg = build_config("pointgoal", "test")
    save_config(cfg, tmp_path / "config.yaml")
    before = (tmp_path / "config.yaml").read_bytes()

    def killed(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "replace", killed)
    with pytest.raises(KeyboardInterrupt):
        save_config({**cfg, "seed": 7}, tmp_path / "config.yaml")
    assert (tmp_path / "config.yaml").read_bytes() == before and len(list(tmp_path.iterdir())) == 1


def test_other_names_are_ignored_and_an_unreadable_newest_is_skipped(tmp_path: Path) -> None:
    for k in (0, 1, 2, 10):
        save_checkpoint({"iter": k}, tmp_path / f"model_{k}.pt")
    (tmp_path / "model_best.pt").write_bytes(b"user file")
    (tmp_path / "model_final.pt.bak").write_bytes(b"x")
    assert [p.name for p in checkpoint_files(tmp_path)] == ["model_0.pt", "model_1.pt", "model_2.pt", "model_10.pt"]
    full = (tmp_path / "model_10.pt").read_bytes()
    (tmp_path / "model_10.pt").write_bytes(full[: len(full) // 3])  # what a kill inside the old save left
    notes: list[str] = []
    found, state, skipped = newest_readable(tmp_path, note=notes.append)
    assert found == tmp_path / "model_2.pt" and state["iter"] == 2 and [p.name for p, _ in skipped] == ["model_10.pt"]
    assert len(notes) == 1 and "model_10.pt" in notes[0] and "\n" not in notes[0]
    assert (tmp_path / "model_10.pt").exists(), "never deleted"
    with pytest.raises(CheckpointError, match="cannot read checkpoint"):
        newest_readable(tmp_path / "model_10.pt")  # named explicitly: no silent fallback
    assert latest_checkpoint(tmp_path) == tmp_path / "model_10.pt", "evaluation takes the newest, no silent fallback"
    for p in checkpoint_files(tmp_path):
        p.unlink()
    with pytest.raises(CheckpointError, match="no checkpoint"):  # only model_best.pt: was an IndexError
        latest_checkpoint(tmp_path)
    (tmp_path / "policy.pt").write_bytes(b"x")  # a campaign results folder: its exported actor
    assert latest_checkpoint(tmp_path) == tmp_path / "policy.pt"


def test_a_signal_inside_a_save_waits_for_its_end() -> None:
    events = []
    with pytest.raises(TrainingInterrupted) as info:
        with stop_on_signals():
            with signals_deferred():
                os.kill(os.getpid(), signal.SIGTERM)
                time.sleep(0.05)
                events.append("save finished")
            events.append("after the save")  # not reached: the held signal is delivered first
    assert events == ["save finished"] and info.value.signum == signal.SIGTERM
    assert signal.getsignal(signal.SIGTERM) == signal.SIG_DFL, "handlers are restored"


def test_crafted_class_names_are_refused_unless_trusted(tmp_path: Path) -> None:
    for value in ("this:s", "mjav.cache:os.system", "subprocess.run"):
        with pytest.raises(ConfigError, match=re.escape(f"runner.actor.class_name={value!r}") + ".*--trust-config"):
            build_config("pointgoal", "test", [f"runner.actor.class_name={value}"])
    cfg = build_config("pointgoal", "test")
    cfg["runner"]["actor"]["distribution_cfg"]["class_name"] = "this:s"
    save_config(cfg, tmp_path / "config.yaml")
    with pytest.raises(ConfigError, match=r"runner\.actor\.distribution_cfg\.class_name='this:s'"):
        load_config(tmp_path / "config.yaml")
    assert load_config(tmp_path / "config.yaml", allow_any_class=True)["runner"]["actor"]["distribution_cfg"]
    with pytest.raises(SystemExit, match=r"^mjav-train: runner\.actor\.distribution_cfg\.class_name='this:s'"):
        train_main(["--resume", str(tmp_path)])


def test_train_reports_an_unreadable_checkpoint_in_one_line(tmp_path: Path) -> None:
    save_config(build_config("pointgoal", "test"), tmp_path / "config.yaml")
    (tmp_path / "model_4.pt").write_bytes(b"\x00" * 100)
    with pytest.raises(SystemExit) as info:
        train_main(["--resume", str(tmp_path / "model_4.pt")])
    message = str(info.value)
    assert message.startswith("mjav-train: cannot read checkpoint") and "\n" not in message


def test_a_hung_worker_is_reported_within_the_derived_timeout() -> None:
    from mjav.envs.vec import EnvWorkerError, MjavVecEnv
    from test_vec_env import _assert_reaped, tiny_factory

    env = MjavVecEnv(functools.partial(tiny_factory, fail_env=1, fail_step=4, hang=True), num_envs=2, num_workers=2,
                     min_step_timeout=2.0)
    assert env.step_timeout == 2.0, "20x a millisecond reset is under the floor"
    start = time.monotonic()
    with pytest.raises(EnvWorkerError, match=r"env worker 1 \(envs 1-1\) failed: no reply within 2 s during step "
                                             r"\(20x the slowest step"):
        for _ in range(5):
            env.step(torch.ones(2, dtype=torch.long))
    assert time.monotonic() - start < 2.0 + 8.0
    _assert_reaped(env)
    assert MjavVecEnv.__init__.__defaults__ is not None and build_config("pointgoal", "test")["env"]["step_timeout"] is None


def test_the_step_timeout_follows_the_slowest_step() -> None:
    from mjav.envs.vec import MjavVecEnv
    from test_vec_env import tiny_factory

    with MjavVecEnv(tiny_factory, num_envs=1, num_workers=1, min_step_timeout=0.0) as env:
        env.step(torch.ones(1, dtype=torch.long))
        first = env.step_timeout
        env._slowest_step = 1.5  # as if one step had taken 1.5 s
        assert first < 5.0 and env.step_timeout == pytest.approx(30.0)
    assert MjavVecEnv(tiny_factory, num_envs=1, num_workers=1, step_timeout=7).step_timeout == 7.0


# ----------------------------------------------------------------------------------------------- kills
def _start(run: Path, log: Path, pause: float) -> subprocess.Popen:
    args = ["--resume", str(run)] if (run / "config.yaml").exists() else \
        [*TINY, "--log-dir", str(run.parent.parent), "--run-name", run.name]
    env = {**os.environ, "MJAV_TEST_SAVE_PAUSE": str(pause), "PYTHONUNBUFFERED": "1"}
    with open(log, "wb") as out:
        return subprocess.Popen([sys.executable, "-m", "train.ppo", *args, "--iterations", "100000"],
                                stdout=out, stderr=subprocess.STDOUT, env=env)


def _cpu_seconds(pid: int) -> float | None:
    """CPU time (user + system) process ``pid`` has used; None where /proc cannot tell."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _wait_for(predicate, proc: subprocess.Popen, cpu_limit: float = 120.0, wall_limit: float = 900.0) -> None:
    """Wait until ``predicate()``; fail if the trainer exits, or spends ``cpu_limit`` s of CPU (or, where
    /proc is missing, of wall time) without getting there. CPU, not wall time: beside a campaign and a
    CI run on 2 cores, a trainer got so little of them that a 120 s wall deadline failed a healthy run.
    ``wall_limit`` still catches a trainer that hangs without using CPU."""
    t0 = time.monotonic()
    while not predicate():
        assert proc.poll() is None, f"the trainer exited early with {proc.returncode}"
        cpu, wall = _cpu_seconds(proc.pid), time.monotonic() - t0
        assert (cpu if cpu is not None else wall) < cpu_limit and wall < wall_limit, (
            f"the trainer made no progress in {wall:.0f} s (it used {cpu} s of CPU)")
        time.sleep(0.01)


_LOADED: set[tuple[str, int, int]] = set()  # (path, size, mtime) of checkpoints already loaded once


def _complete(run: Path) -> list[int]:
    """Indices of the checkpoints under their real names; every one must load (no partial files, ever).

    Each file is loaded once per (size, mtime): the waits poll this every 10 ms, and loading all of a
    run's checkpoints at every poll took a core from the trainer under test."""
    done = []
    for path in checkpoint_files(run) if run.is_dir() else []:
        stat = path.stat()
        key = (str(path), stat.st_size, stat.st_mtime_ns)
        if key not in _LOADED:
            assert load_checkpoint(path)["iter"] == int(path.stem.split("_")[1]), f"{path.name} is partial or wrong"
            _LOADED.add(key)
        done.append(int(path.stem.split("_")[1]))
    return done


def _temporaries(run: Path) -> list[str]:
    return [p.name for p in run.iterdir() if p.name.startswith(".model_")] if run.exists() else []


def test_random_kills_never_lose_more_than_one_save(tmp_path: Path) -> None:
    run = tmp_path / "pointgoal" / "r"
    rng = random.Random(12)
    sigs = [signal.SIGKILL, signal.SIGTERM, signal.SIGINT]
    # 3 deterministic kills inside a save (one per signal), then random moments: during start-up or training
    plan = [(s, "in_save") for s in sigs] + [(rng.choice(sigs), rng.choice(["early", "train", "train"])) for _ in range(4)]
    procs: list[subprocess.Popen] = []
    try:
        _kill_rounds(run, tmp_path, plan, rng, procs)
    finally:
        for proc in procs:  # a failed assertion must not leave a trainer running
            if proc.poll() is None:
                proc.kill()
                proc.wait()


def _kill_rounds(run: Path, tmp_path: Path, plan: list, rng: random.Random, procs: list) -> None:
    expected_start = None  # the checkpoint the next resume must continue from
    for round_, (sig, when) in enumerate(plan):
        log = tmp_path / f"log_{round_}.txt"
        before = _complete(run)
        # the test model's 0.9 MB save is ~400 writes: 1 ms each makes it ~0.4 s, 0.5 ms ~0.2 s (iterations ~0.3 s)
        proc = _start(run, log, pause=0.001 if when == "in_save" else 0.0005)
        procs.append(proc)
        if when == "early":
            time.sleep(rng.uniform(0.0, 3.0))
        elif when == "train":
            _wait_for(lambda: (_complete(run) or [-1])[-1] > (before or [-1])[-1], proc)
            time.sleep(rng.uniform(0.0, 0.5))
        else:
            _wait_for(lambda: (_complete(run) or [-1])[-1] > (before or [-1])[-1] and _temporaries(run), proc)
        at_kill = _complete(run)
        if proc.poll() is None:
            proc.send_signal(sig)
        code = proc.wait(timeout=60)
        text = log.read_text(errors="replace")
        if "resuming" in text:
            assert expected_start is not None, text[-2000:]
            assert f"resuming {run / f'model_{expected_start}.pt'}: continues with iteration {expected_start + 1}" in text
        done = _complete(run)
        assert set(before) <= set(done), "a resume never loses a complete checkpoint"
        if sig != signal.SIGKILL and when != "early":
            assert code == 128 + sig, text[-2000:]
        if sig != signal.SIGKILL and code == 128 + sig:
            last = [line for line in text.splitlines() if line.strip()][-1]
            assert last.startswith(f"mjav-train: stopped by {signal.Signals(sig).name}") and "Traceback" not in text
            assert not _temporaries(run), "a clean stop leaves no temporary file"
            if when == "in_save":
                assert done[-1] == at_kill[-1] + 1, "the save in progress was finished, not thrown away"
        elif sig == signal.SIGKILL and when == "in_save":
            assert code == -signal.SIGKILL and _temporaries(run), "killed inside the save: only the temporary file"
            assert done == at_kill
        expected_start = done[-1] if done else None
    # the last resume continues from the newest complete checkpoint and removes the stale temporaries
    proc = _start(run, tmp_path / "final.txt", pause=0.0)
    procs.append(proc)
    _wait_for(lambda: (_complete(run) or [-1])[-1] > (expected_start if expected_start is not None else -1), proc)
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=60) == 128 + signal.SIGTERM
    text = (tmp_path / "final.txt").read_text()
    if expected_start is not None:
        assert f"continues with iteration {expected_start + 1}" in text
    assert not _temporaries(run)
    done = _complete(run)
    assert done == list(range(done[-1] + 1)), "every iteration's checkpoint exists exactly once, none lost"


# ----------------------------------------------------------------------------------------------- stops save
def _tiny_cfg():
    # saves only at iteration 0 (and at the end): a stop later in the run finds no periodic checkpoint to fall back on
    return build_config("pointgoal", "test", ["env.num_envs=1", "runner.num_steps_per_env=2", "runner.max_iterations=6",
                                              "runner.save_interval=100"])


def test_a_dead_env_worker_mid_rollout_saves_the_last_finished_iteration(tmp_path: Path, monkeypatch) -> None:
    from mjav.envs.vec import EnvWorkerError, MjavVecEnv
    from mjav.rl.training import train

    steps, step = [0], MjavVecEnv.step

    def dies_in_iteration_3(self, actions):  # 2 steps an iteration: calls 7 and 8 are iteration 3's rollout
        steps[0] += 1
        if steps[0] == 8:
            raise EnvWorkerError("env worker 0 (envs 0-0) failed: its pipe closed during step (exit code -9)")
        return step(self, actions)

    monkeypatch.setattr(MjavVecEnv, "step", dies_in_iteration_3)
    with pytest.raises(EnvWorkerError):
        train(_tiny_cfg(), tmp_path / "run")
    assert [p.name for p in checkpoint_files(tmp_path / "run")] == ["model_0.pt", "model_2.pt"]
    assert load_checkpoint(tmp_path / "run" / "model_2.pt")["iter"] == 2, "the state after iteration 2's update"
    monkeypatch.setattr(MjavVecEnv, "step", step)
    runner = train(_tiny_cfg(), tmp_path / "run", resume=tmp_path / "run")
    assert runner.current_learning_iteration == 5, "continued with iteration 3 and finished the run"
    assert "update" not in vars(runner.alg), "the update wrapper is removed after the run"


def test_mjav_train_reports_a_dead_env_worker_in_one_line_and_exits_restartable(tmp_path: Path, monkeypatch,
                                                                                 capsys) -> None:
    from mjav.envs.vec import EnvWorkerError, MjavVecEnv

    steps, step = [0], MjavVecEnv.step

    def dies_in_iteration_3(self, actions):
        steps[0] += 1
        if steps[0] == 8:
            raise EnvWorkerError("env worker 0 (envs 0-0) failed: its pipe closed during step (exit code -9)\n"
                                 "  last episode: room_0 #3")
        return step(self, actions)

    monkeypatch.setattr(MjavVecEnv, "step", dies_in_iteration_3)
    run = tmp_path / "pointgoal" / "r"
    code = train_main([*TINY, "--set", "runner.save_interval=100", "--iterations", "6",
                       "--log-dir", str(tmp_path), "--run-name", "r"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 75, "EX_TEMPFAIL: a supervisor restarts it, unlike a config error's 1"
    assert err[-1] == (f"mjav-train: env worker 0 (envs 0-0) failed: its pipe closed during step (exit code -9); "
                       f"last checkpoint model_2.pt; continue with: mjav-train --resume {run}"), err
    assert not any("Traceback" in line for line in err)
    monkeypatch.setattr(MjavVecEnv, "step", step)
    assert train_main(["--resume", str(run)]) == 0
    assert load_checkpoint(latest_checkpoint(run))["iter"] == 5, "the resumed run finished all 6 iterations"


def test_a_sigterm_inside_an_update_waits_for_it_and_saves_that_iteration(tmp_path: Path, monkeypatch, capsys) -> None:
    from mjav.rl import ppo

    updates, update = [0], ppo.SegmentPPO.update

    def killed_during_the_second(self):
        updates[0] += 1
        if updates[0] == 2:
            os.kill(os.getpid(), signal.SIGTERM)  # lands inside iteration 1's update
            time.sleep(0.05)
        return update(self)

    monkeypatch.setattr(ppo.SegmentPPO, "update", killed_during_the_second)
    run = tmp_path / "pointgoal" / "r"
    code = train_main([*TINY, "--set", "runner.save_interval=100", "--iterations", "6",
                       "--log-dir", str(tmp_path), "--run-name", "r"])
    assert code == 128 + signal.SIGTERM and updates[0] == 2, "stopped right after the update it interrupted"
    assert [p.name for p in checkpoint_files(run)] == ["model_0.pt", "model_1.pt"]
    assert load_checkpoint(run / "model_1.pt")["iter"] == 1
    assert "mjav-train: stopped by SIGTERM; last checkpoint model_1.pt" in capsys.readouterr().err
