"""Parallel bakes: they run from an unguarded script without re-running it, a dead worker ends the
bake with an error naming the item, and a killed bake leaves no worker process and no temporary
file behind (the next write into the cache removes it)."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from mjav.cache import atomic_file, clean_stale_temps
from mjav.parallel import WorkerDiedError, map_with_progress

REPO = Path(__file__).resolve().parents[1]
linux_only = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")


# ---------------------------------------------------------------------- worker functions (imported by the workers)
_STATE: dict = {}


def _init(offset: int) -> None:
    _STATE["offset"] = offset


def _square(x: int) -> tuple[int, int]:
    return x * x + _STATE["offset"], os.getpid()


def _die_on_two(x: int) -> int:
    if x == 2:
        os.kill(os.getpid(), signal.SIGKILL)
    return x


def _fail_on_one(x: int) -> int:
    if x == 1:
        raise ValueError(f"bad item {x}")
    return x


def _python(script: str, cache: Path, cwd: Path, **kw) -> subprocess.Popen:
    env = dict(os.environ, MJAV_CACHE=str(cache), PYTHONPATH=str(REPO))
    (cwd / "script.py").write_text(textwrap.dedent(script))
    return subprocess.Popen([sys.executable, "script.py"], cwd=cwd, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kw)


# ---------------------------------------------------------------------- the map itself
def test_workers_return_results_in_order_from_other_processes():
    out = map_with_progress(_square, range(7), _init, (10,), num_workers=2, progress=False)
    assert [v for v, _ in out] == [x * x + 10 for x in range(7)]
    pids = {pid for _, pid in out}
    assert os.getpid() not in pids and len(pids) == 2


def _map_in_daemon(q) -> None:
    q.put((os.getpid(), map_with_progress(_square, range(4), _init, (0,), num_workers=2, progress=False)))


def test_a_daemonic_process_maps_in_parallel_too():
    import multiprocessing as mp

    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    p = ctx.Process(target=_map_in_daemon, args=(q,), daemon=True)
    p.start()
    daemon_pid, out = q.get(timeout=120)
    p.join(30)
    assert [v for v, _ in out] == [0, 1, 4, 9]
    pids = {pid for _, pid in out}
    assert daemon_pid not in pids and len(pids) == 2  # two workers, not a fallback to one process


def test_a_dead_worker_ends_the_map_with_one_line_naming_the_item():
    t0 = time.monotonic()
    with pytest.raises(WorkerDiedError) as info:
        map_with_progress(_die_on_two, range(4), _init, (0,), num_workers=2, desc="acoustics tiny_room",
                          unit="source", progress=False)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith("acoustics tiny_room:") and "source 2" in message and "SIGKILL" in message
    assert time.monotonic() - t0 < 60  # raised, not a wait on a dead pool


def test_an_exception_in_a_worker_is_raised_with_its_traceback():
    with pytest.raises(ValueError, match="bad item 1") as info:
        map_with_progress(_fail_on_one, range(3), _init, (0,), num_workers=2, progress=False)
    assert "_fail_on_one" in str(info.value.__cause__)


def test_a_function_of_main_or_a_closure_is_refused_with_a_clear_error():
    with pytest.raises(TypeError, match="module-level function"):
        map_with_progress(lambda x: x, range(3), _init, (0,), num_workers=2, progress=False)


# ---------------------------------------------------------------------- an unguarded script
def test_an_unguarded_script_bakes_in_parallel_and_runs_once(tmp_path, two_rooms):
    scene_dir = two_rooms.save(tmp_path / "two_rooms")
    runs = tmp_path / "runs.txt"
    proc = _python(f"""
        import os
        with open({str(runs)!r}, "a") as f:
            f.write(f"{{os.getpid()}}\\n")
        from mjav import suite
        from mjav.suite.navigation_tasks import prepare_task
        kw = {{"scene": {str(scene_dir)!r}, "receiver_spacing": 1.5, "num_goals": 3}}
        env = suite.load("apartment", "audiopointgoal_blind", task_kwargs=kw)
        ts = env.reset()  # its episode's source, baked here
        print("OBS", ts.observation["spectrogram"].shape, float(ts.observation["spectrogram"].max()) > 0)
        prepare_task("audiopointgoal_blind", kw, [{str(scene_dir)!r}])  # the other two, in two workers
    """, tmp_path / "cache", tmp_path)
    try:
        out, err = proc.communicate(timeout=240)
    finally:
        proc.kill()
    assert proc.returncode == 0, err[-2000:]
    assert "OBS (65, 26, 2) True" in out
    assert len(runs.read_text().split()) == 1  # the workers never re-ran the user's script
    assert "source/s" in err  # with its progress bar
    assert len(list((tmp_path / "cache" / "acoustics").glob("two_rooms-*/source-*.npz"))) == 3  # every goal


# ---------------------------------------------------------------------- a killed bake
def _children(pid: int) -> list[int]:
    kids = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                kids.append(int(entry.name))
    return kids


def _alive(pid: int) -> bool:
    try:
        return (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


TABLE_SCRIPT = """
    import sys
    import numpy as np
    from mjav.acoustics.bake import AcousticParams, bake
    from mjav.acoustics.materials import DEFAULT_TABLE, MaterialTable
    from mjav.acoustics.rooms import shoebox
    from mjav.sensors.audio import BinauralAudio
    from mjav.sensors.spectrogram_table import spectrogram_table
    b = bake(shoebox((6.0, 4.0, 2.7)), np.array([[1.2, 3.0, 1.2], [5.0, 1.0, 1.2]]),
             np.array([[3.5, 1.6, 1.5], [4.5, 2.5, 1.5], [2.0, 1.0, 1.5]]),
             AcousticParams(search_rays=3000, tail_rays=1500, max_time=0.8), progress=False,
             materials=MaterialTable.uniform(DEFAULT_TABLE.names, 0.25, 0.3), num_workers=1)
    t = spectrogram_table(BinauralAudio(b, "telephone", heading_bin_deg=float(sys.argv[1])), build=True,
                          num_workers=int(sys.argv[2]), progress=False)
    print("TABLE", t.data.shape)
"""


@linux_only
def test_a_killed_bake_leaves_no_worker_and_its_temp_file_is_removed_next_time(tmp_path):
    cache = tmp_path / "cache"
    (tmp_path / "script.py").write_text(textwrap.dedent(TABLE_SCRIPT))
    env = dict(os.environ, MJAV_CACHE=str(cache), PYTHONPATH=str(REPO))
    run = lambda *args: subprocess.Popen([sys.executable, "script.py", *args], cwd=tmp_path, env=env,  # noqa: E731
                                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    proc = run("10", "2")  # 10 degree bins: tens of seconds, killed long before the end
    try:
        deadline = time.monotonic() + 180
        while time.monotonic() < deadline and proc.poll() is None:
            temps = list((cache / "spectrograms").glob(".*.tmp")) if (cache / "spectrograms").is_dir() else []
            workers = _children(proc.pid)
            if temps and len(workers) == 2:
                break
            time.sleep(0.2)
        else:
            pytest.fail(f"the bake never started its two workers: {proc.communicate()[1][-2000:]}")
        time.sleep(1.0)  # the workers are rendering
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    finally:
        proc.kill()
    t0 = time.monotonic()
    while any(_alive(w) for w in workers) and time.monotonic() - t0 < 10:
        time.sleep(0.1)
    assert not any(_alive(w) for w in workers), "the killed bake's workers still run"
    assert time.monotonic() - t0 < 5
    (stale,) = temps
    assert stale.exists() and stale.stat().st_size > 1e6  # the full-size table the kill left

    again = run("30", "1")  # the next bake into that cache (another table)
    out, err = again.communicate(timeout=300)
    assert again.returncode == 0, err[-2000:]
    assert "TABLE (2, 3, 12, 65, 26, 2)" in out
    assert not stale.exists()
    assert not list((cache / "spectrograms").glob(".*.tmp"))


@pytest.mark.skipif(os.name == "nt", reason="POSIX parent checks")
def test_a_worker_whose_parent_died_before_it_started_runs_nothing_and_exits(tmp_path):
    """Under load a worker can start after its parent was killed (the test above, on 2 busy cores):
    it must not adopt its new parent and run the jobs already waiting in its pipe."""
    from mjav.parallel import _send

    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()  # a parent pid that no longer runs
    worker = subprocess.Popen([sys.executable, "-m", "mjav.parallel", str(gone.pid)], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, env=dict(os.environ, PYTHONPATH=str(REPO)))
    try:
        try:  # what the dead parent had written before it died: the path, an initializer, a job
            _send(worker.stdin, sys.path)
            _send(worker.stdin, (os.mkdir, (str(tmp_path / "initialized"),)))
            _send(worker.stdin, (os.mkdir, 0, str(tmp_path / "job_ran")))
            worker.stdin.flush()
        except BrokenPipeError:  # it already left
            pass
        code = worker.wait(timeout=60)  # stdin stays open: only the parent check can end it
    finally:
        worker.kill()
    assert code == 1
    assert not (tmp_path / "initialized").exists() and not (tmp_path / "job_ran").exists()


def test_a_temp_file_of_a_live_writer_is_spared(tmp_path):
    (tmp_path / ".dead.npy.abc123.tmp").write_bytes(b"x" * 1000)  # no writer holds it: a killed one's
    writer = subprocess.Popen([sys.executable, "-c", textwrap.dedent(f"""
        import sys
        from pathlib import Path
        from mjav.cache import atomic_file
        with atomic_file(Path({str(tmp_path)!r}) / "live.npy") as tmp:
            print(tmp, flush=True)
            sys.stdin.readline()
            open(tmp, "wb").write(b"done")
    """)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=dict(os.environ, PYTHONPATH=str(REPO)))
    try:
        live = Path(writer.stdout.readline().strip())
        with atomic_file(tmp_path / "other.bin") as mine:  # cleans the folder first
            assert not (tmp_path / ".dead.npy.abc123.tmp").exists()
            assert live.exists()  # another process is still writing it
            assert clean_stale_temps(tmp_path) == 0 and Path(mine).exists()  # nor this process's own
            Path(mine).write_bytes(b"mine")
        writer.communicate("\n", timeout=60)
    finally:
        writer.kill()
    assert writer.returncode == 0
    assert (tmp_path / "live.npy").read_bytes() == b"done" and (tmp_path / "other.bin").read_bytes() == b"mine"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["live.npy", "other.bin"]


# ---------------------------------------------------------------------- the benchmark bakes once, in its main process
def test_bench_bakes_an_audio_task_once_before_its_workers_start(monkeypatch):
    import mjav.bench
    import mjav.sensors.spectrogram
    import mjav.sensors.spectrogram_table

    events = []
    # the spectrogram sensor's prepare hook bakes each bundle through scene_acoustics (and a table only
    # when asked): record both where the hook calls them
    monkeypatch.setattr(mjav.sensors.spectrogram, "scene_acoustics",
                        lambda bundle, spacing, **kw: events.append(("bake", bundle, spacing)))
    monkeypatch.setattr(mjav.sensors.spectrogram_table, "spectrogram_table",
                        lambda *a, **kw: events.append(("table",)))
    monkeypatch.setattr(mjav.bench, "run", lambda task, kw, steps, n, seed=0: events.append(("run", n)) or
                        {"steps_per_s": 1.0, "ms_per_step": {"physics": 0.0}})
    mjav.bench.main(["--task", "audiopointgoal_blind", "--scene", "room_0", "--steps", "1", "--workers", "1", "2"])
    assert [e[0] for e in events] == ["bake", "run", "run"]  # table "off": the acoustics only
    assert events[0][1].scene.name == "room_0"
    assert events[0][2] == 0.5 and len(events[0][1].goals) == 48  # the task's own defaults
