"""Map a function over items in spawned worker processes, with a progress bar (bakes of sources)."""
from __future__ import annotations

import concurrent.futures as cf
import multiprocessing as mp
from typing import Any, Callable, Iterable

from tqdm.auto import tqdm


def map_with_progress(fn: Callable[[Any], Any], items: Iterable[Any], initializer: Callable[..., None],
                      initargs: tuple = (), num_workers: int = 2, desc: str = "", unit: str = "item",
                      progress: bool = True) -> list[Any]:
    """``[fn(x) for x in items]`` after ``initializer(*initargs)`` in each of ``num_workers`` processes,
    in order. One worker, one item or a daemonic caller (which may not start processes) runs it here.
    Processes are spawned: Embree's and torch's thread pools do not survive a fork."""
    items = list(items)
    bar = tqdm(total=len(items), desc=desc, unit=unit, disable=not progress)
    try:
        if num_workers <= 1 or len(items) <= 1 or mp.current_process().daemon:
            initializer(*initargs)
            results = []
            for x in items:
                results.append(fn(x))
                bar.update()
            return results
        with cf.ProcessPoolExecutor(num_workers, mp_context=mp.get_context("spawn"), initializer=initializer,
                                    initargs=initargs) as pool:
            results = []
            for r in pool.map(fn, items):
                results.append(r)
                bar.update()
            return results
    finally:
        bar.close()
