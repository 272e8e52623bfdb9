"""Env workers from a plain script without an ``if __name__ == "__main__":`` guard.

multiprocessing's spawn and forkserver children re-run the parent's main script; an unguarded one then
started envs again inside every worker and each failed ("An attempt has been made to start a new
process before the current process has finished its bootstrapping phase"). The workers now re-run the
script only when they need something from it (a scene source it registered), and then say so.
"""
from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

TESTS = Path(__file__).resolve().parent


def _run(tmp_path: Path, body: str) -> subprocess.CompletedProcess:
    script = tmp_path / "plain.py"
    script.write_text(textwrap.dedent(f"""\
        import sys
        sys.path.insert(0, {str(TESTS)!r})
        import torch
        from mjav.envs.vec import MjavVecEnv
        from test_vec_env import tiny_factory
        print("SCRIPT RAN", flush=True)
    """) + textwrap.dedent(body))
    return subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=180, cwd=tmp_path)


def test_an_unguarded_script_steps_envs_in_workers(tmp_path):
    done = _run(tmp_path, """\
        env = MjavVecEnv(tiny_factory, num_envs=2, num_workers=2)
        obs, rewards, dones, extras = env.step(torch.ones(2, dtype=torch.long))
        print("STEPPED", tuple(rewards.shape), flush=True)
        env.close()
    """)
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stdout.count("SCRIPT RAN") == 1, done.stdout  # the workers did not run the script again
    assert "STEPPED (2,)" in done.stdout


def test_a_script_registering_a_source_is_rerun_and_an_unguarded_one_is_told_why(tmp_path):
    done = _run(tmp_path, """\
        from mjav.envs.worker import SuiteEnvFactory
        from mjav.scenes.sources import register_source
        register_source("mirror", lambda options: ["room_0"])
        env = MjavVecEnv(SuiteEnvFactory("pointgoal", domain="mirror", task_kwargs={"depth_size": 16}),
                         num_envs=1, num_workers=1)
    """)
    assert done.returncode != 0
    last = done.stderr.strip().splitlines()[-1]
    assert "EnvWorkerError" in last and "re-ran" in last and "'mirror'" in last, last
    assert 'start the envs under `if __name__ == "__main__":`' in last, last
