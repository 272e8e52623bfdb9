"""Map a function over items in worker processes, with a progress bar (bakes of sources).

Workers are fresh interpreters started as ``python -m mjav.parallel``: unlike multiprocessing's
spawn, they never import the caller's ``__main__``, so a bake started from a plain script without an
``if __name__ == "__main__":`` guard, a notebook, a daemonic process or the trainer runs in
parallel alike. Jobs and results travel as pickles over the workers' stdin and stdout pipes, so
``fn`` and the initializer must be module-level functions of an importable module.

Nothing outlives the caller: a worker exits within half a second of its parent's death (Linux's
PR_SET_PDEATHSIG, and on every platform a watchdog thread on the parent pid), and a worker that
dies (killed, out of memory) ends the map with a :class:`WorkerDiedError` naming the item.
"""
from __future__ import annotations

import os
import pickle
import queue
import signal
import struct
import subprocess
import sys
import threading
import time
from typing import Any, BinaryIO, Callable, Iterable

from mjav.errors import MjavError

_HEADER = struct.Struct("<Q")
WATCHDOG_PERIOD = 0.5  # s between a worker's checks that its parent is alive


class WorkerDiedError(MjavError, RuntimeError):
    """A worker process ended without a result (killed, out of memory, crashed)."""


class _RemoteTraceback(Exception):
    def __init__(self, tb: str) -> None:
        super().__init__(tb)
        self.tb = tb

    def __str__(self) -> str:
        return f"\n\"\"\"\n{self.tb}\"\"\""


def _send(stream: BinaryIO, obj: Any) -> None:
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    stream.write(_HEADER.pack(len(data)) + data)
    stream.flush()


def _recv(stream: BinaryIO) -> Any:
    """The next message, or EOFError when the other side has gone."""
    head = stream.read(_HEADER.size)
    if len(head) < _HEADER.size:
        raise EOFError
    size = _HEADER.unpack(head)[0]
    data = stream.read(size)
    if len(data) < size:
        raise EOFError
    return pickle.loads(data)


def _check_importable(f: Callable) -> None:
    module = getattr(f, "__module__", None)
    if module in (None, "__main__") or "<" in getattr(f, "__qualname__", "<"):
        raise TypeError(f"map_with_progress: {f!r} must be a module-level function of an importable module "
                        "(the workers do not run the caller's __main__)")


def map_with_progress(fn: Callable[[Any], Any], items: Iterable[Any], initializer: Callable[..., None],
                      initargs: tuple = (), num_workers: int = 2, desc: str = "", unit: str = "item",
                      progress: bool = True) -> list[Any]:
    """``[fn(x) for x in items]`` after ``initializer(*initargs)`` in each of ``num_workers`` processes,
    in order. One worker or one item runs it here. ``desc`` (e.g. ``"acoustics room_0"``) and ``unit``
    name the work in the progress bar and in errors. An exception in a worker is raised here (with the
    worker's traceback as its cause); a worker that dies raises :class:`WorkerDiedError`."""
    from tqdm.auto import tqdm  # here, not at the top: a worker never draws a bar and starts 0.14 s sooner

    items = list(items)
    bar = tqdm(total=len(items), desc=desc, unit=unit, disable=not progress)
    try:
        if num_workers <= 1 or len(items) <= 1:
            initializer(*initargs)
            results = []
            for x in items:
                results.append(fn(x))
                bar.update()
            return results
        _check_importable(fn)
        _check_importable(initializer)
        return _Pool(min(num_workers, len(items)), initializer, initargs, desc, unit).map(fn, items, bar)
    finally:
        bar.close()


class _Pool:
    """``n`` worker processes, each fed by its own thread from a shared queue of jobs."""

    def __init__(self, n: int, initializer: Callable, initargs: tuple, desc: str, unit: str) -> None:
        self.desc, self.unit = desc, unit
        self.init = (initializer, initargs)
        # started from the caller's thread: PR_SET_PDEATHSIG fires when the thread that started a
        # worker ends, and this thread outlives the map
        self.procs: list[subprocess.Popen] = []
        self.threads: list[threading.Thread] = []
        try:
            for _ in range(n):
                self.procs.append(self._start())
        except BaseException:
            self._stop(abort=True)
            raise

    @staticmethod
    def _start() -> subprocess.Popen:
        import mjav

        root = os.path.dirname(os.path.dirname(os.path.abspath(mjav.__file__)))
        env = dict(os.environ, PYTHONPATH=os.pathsep.join([root, *filter(None, [os.environ.get("PYTHONPATH")])]))
        return subprocess.Popen([sys.executable, "-m", "mjav.parallel", str(os.getpid())], stdin=subprocess.PIPE,
                                stdout=subprocess.PIPE, env=env)

    def map(self, fn: Callable, items: list, bar) -> list:
        jobs: queue.Queue = queue.Queue()
        for i, x in enumerate(items):
            jobs.put((i, x))
        for _ in self.procs:
            jobs.put(None)
        done: queue.Queue = queue.Queue()
        self.threads = [threading.Thread(target=self._feed, args=(p, fn, items, jobs, done), daemon=True)
                        for p in self.procs]
        finished = False
        try:
            for t in self.threads:
                t.start()
            results: list = [None] * len(items)
            for _ in range(len(items)):
                kind, i, value = done.get()
                if kind != "ok":
                    raise value
                results[i] = value
                bar.update()
            finished = True
            return results
        finally:
            self._stop(abort=not finished)

    def _feed(self, proc: subprocess.Popen, fn: Callable, items: list, jobs: queue.Queue, done: queue.Queue) -> None:
        """Send jobs to one worker and post its answers (or its death) to ``done``."""
        current = None
        try:
            _send(proc.stdin, list(sys.path))  # first, so that the worker can import what the rest names
            _send(proc.stdin, self.init)
            while True:
                job = jobs.get()
                if job is None:
                    return
                current = job[0]
                _send(proc.stdin, (fn, *job))
                kind, i, value, tb = _recv(proc.stdout)
                if kind == "error":
                    value.__cause__ = _RemoteTraceback(tb)
                    done.put(("error", current, value))
                    return
                done.put(("ok", i, value))
        except (EOFError, OSError) as exc:  # the worker is gone (BrokenPipeError is an OSError)
            done.put(("error", current, self._died(proc, None if current is None else items[current], exc)))
        except BaseException as exc:  # noqa: BLE001  (an unpicklable job or result: reported, not a hang)
            done.put(("error", current, exc))

    def _died(self, proc: subprocess.Popen, item: Any, exc: BaseException) -> WorkerDiedError:
        try:
            code = proc.wait(5.0)
        except subprocess.TimeoutExpired:
            code = None
        if code is not None and code < 0:
            try:
                how = f"killed by {signal.Signals(-code).name}"
            except ValueError:
                how = f"killed by signal {-code}"
            how += ", e.g. out of memory" if code == -signal.SIGKILL else ""
        else:
            how = f"exit status {code}" if code is not None else f"{exc.__class__.__name__}"
        what = f"{self.unit} {item}" if item is not None else "its start"
        return WorkerDiedError(f"{self.desc or 'parallel map'}: the worker process on {what} died ({how}); nothing was "
                               f"saved, run it again (with fewer workers if memory is short, e.g. mjav-bake --workers 1)")

    def _stop(self, abort: bool) -> None:
        """Close the workers' stdin (they exit on EOF); kill them at once after an error or interrupt,
        else after 2 s."""
        for p in self.procs:
            if abort:
                p.kill()
            try:
                p.stdin.close()
            except OSError:
                pass
        deadline = time.monotonic() + 2.0
        for p in self.procs:
            try:
                p.wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        for t in self.threads:
            t.join(1.0)
        for p in self.procs:
            p.stdout.close()


# ---------------------------------------------------------------------- worker side
def _parent_alive(pid: int) -> bool:
    """Whether process ``pid`` exists (POSIX only: signal 0 tests without sending anything)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # it exists, under another user
        return True
    return True


def _exit_with_parent(parent: int) -> None:
    """End this process when ``parent``, the map's process, dies: at once on Linux, else within
    WATCHDOG_PERIOD; at once if it died before this worker got here."""
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL, 0, 0, 0)  # 1 = PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass
    # read after arming the death signal, so a parent that dies from here on is caught by it
    watched = os.getppid()
    if watched != parent:
        # Either the parent died between starting this worker and the line above (we were re-parented:
        # under load that window reached seconds, and the worker then ran the jobs already in its pipe),
        # or a launcher stands between us (Windows venvs: we watch the launcher, which the parent owns).
        if os.name == "nt" or _parent_alive(parent):
            parent = watched
        else:
            os._exit(1)

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(WATCHDOG_PERIOD)
        os._exit(1)

    threading.Thread(target=watch, name="parent-watchdog", daemon=True).start()


def _worker_main() -> None:
    if sys.stdin.isatty():
        sys.exit("python -m mjav.parallel is the worker of mjav.parallel.map_with_progress; it reads its jobs "
                 "from a pipe (to bake ahead from a shell, use mjav-bake)")
    _exit_with_parent(int(sys.argv[1]) if len(sys.argv) > 1 else os.getppid())
    # Ctrl-C reaches the whole process group: the parent stops the map and kills its workers
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    inbox = sys.stdin.buffer
    outbox = os.fdopen(os.dup(sys.stdout.fileno()), "wb")
    os.dup2(sys.stderr.fileno(), sys.stdout.fileno())  # prints of the work go to stderr, not into the pipe
    import traceback

    try:
        sys.path[:] = _recv(inbox)
    except EOFError:
        return
    failed: BaseException | None = None
    try:
        initializer, initargs = _recv(inbox)
        initializer(*initargs)
    except EOFError:
        return
    except BaseException as exc:  # noqa: BLE001  (reported to the parent with the first job)
        failed, tb = exc, traceback.format_exc()
    while True:
        try:
            fn, i, x = _recv(inbox)
        except EOFError:
            return
        except BaseException as exc:  # noqa: BLE001  (a job this worker cannot unpickle)
            failed, tb = exc, traceback.format_exc()
            fn = i = x = None
        if failed is not None:
            _reply(outbox, "error", i, failed, tb)
            return
        try:
            value = fn(x)
        except BaseException as exc:  # noqa: BLE001
            _reply(outbox, "error", i, exc, traceback.format_exc())
            return
        _reply(outbox, "ok", i, value, "")


def _reply(outbox: BinaryIO, kind: str, i: int, value: Any, tb: str) -> None:
    try:
        _send(outbox, (kind, i, value, tb))
    except (pickle.PicklingError, TypeError, AttributeError) as exc:  # an unpicklable result or exception
        _send(outbox, ("error", i, RuntimeError(f"{value!r} could not be sent back: {exc}"), tb))


if __name__ == "__main__":
    _worker_main()
