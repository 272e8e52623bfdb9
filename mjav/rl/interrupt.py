"""SIGTERM / SIGINT for the trainer: stop between steps, never inside a checkpoint save.

``stop_on_signals()`` (used by ``mjav-train``) turns both signals into ``TrainingInterrupted``, so the
``finally`` blocks close the env workers and the command exits non-zero with one line.
``signals_deferred()`` (around every save) holds a signal that arrives while the checkpoint is being
written until the save has finished, then delivers it: the save completes (it takes well under a second
for the reference paper's 48 MB model) rather than being thrown away. Both only act in the main thread.
"""
from __future__ import annotations

import contextlib
import signal
import threading
from typing import Iterator

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class TrainingInterrupted(KeyboardInterrupt):
    """Training stopped by a signal; ``signum`` names it."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = int(signum)


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def _raise(signum: int, frame: object) -> None:
    # Later signals are ignored: the workers' shutdown is bounded (close(): grace, terminate, kill).
    for s in SIGNALS:
        signal.signal(s, signal.SIG_IGN)
    raise TrainingInterrupted(signum)


@contextlib.contextmanager
def stop_on_signals() -> Iterator[None]:
    """Within the block, SIGTERM and SIGINT raise ``TrainingInterrupted`` (previous handlers restored after)."""
    if not _main_thread():
        yield
        return
    old = {s: signal.getsignal(s) for s in SIGNALS}
    for s in SIGNALS:
        signal.signal(s, _raise)
    try:
        yield
    finally:
        for s, handler in old.items():
            if handler is not None:
                signal.signal(s, handler)


@contextlib.contextmanager
def signals_deferred() -> Iterator[None]:
    """Hold SIGTERM / SIGINT during the block and deliver the first one held once it has finished."""
    old = {s: signal.getsignal(s) for s in SIGNALS} if _main_thread() else {}
    if any(h is None for h in old.values()):  # a handler installed outside Python: leave it alone
        old = {}
    pending: list[int] = []
    for s in old:
        signal.signal(s, lambda signum, frame: pending.append(signum))
    try:
        yield
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)
        if pending:
            signal.raise_signal(pending[0])
