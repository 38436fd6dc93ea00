"""Worker processes for batch jobs.

Workers start from a fresh interpreter (``forkserver`` where the platform has
it, else ``spawn``), never by forking a parent that may already run OpenCV or
progress-bar threads, which can deadlock the children.  Each worker runs
single-threaded OpenCV: parallelism comes from the processes.  As with any
such pool, a script calling these functions with several workers must do so
under ``if __name__ == "__main__":``.
"""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Callable, Iterable, Iterator
from typing import TypeVar

import cv2

__all__ = ["init_worker", "imap_in_workers", "run_in_workers"]

T = TypeVar("T")
R = TypeVar("R")


def init_worker() -> None:
    cv2.setNumThreads(1)


def imap_in_workers(func: Callable[[T], R], tasks: Iterable[T], workers: int) -> Iterator[R]:
    """``map`` over ``tasks`` in input order, in ``workers`` processes (in this
    process when ``workers <= 1``); ``func`` must be a module-level function."""
    tasks = list(tasks)
    if workers <= 1 or len(tasks) <= 1:
        init_worker()
        for t in tasks:
            yield func(t)
        return
    methods = mp.get_all_start_methods()
    ctx = mp.get_context("forkserver" if "forkserver" in methods else "spawn")
    with ctx.Pool(min(workers, len(tasks)), initializer=init_worker) as pool:
        yield from pool.imap(func, tasks, chunksize=1)


def run_in_workers(func: Callable[[T], R], tasks: Iterable[T], workers: int, desc: str, progress: bool = True) -> list[R]:
    """:func:`imap_in_workers` with a progress bar (one tick per task); results in input order."""
    from tqdm import tqdm

    tasks = list(tasks)
    results: list[R] = []
    with tqdm(total=len(tasks), desc=desc, unit="frame", disable=not progress) as bar:
        for r in imap_in_workers(func, tasks, workers):
            results.append(r)
            bar.update()
    return results
