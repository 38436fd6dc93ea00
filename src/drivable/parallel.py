"""Worker processes for batch jobs.

Workers start from a fresh interpreter (``forkserver`` where the platform has
it, else ``spawn``), never by forking a parent that may already run OpenCV or
progress-bar threads, which can deadlock the children.  Each worker runs
single-threaded OpenCV: parallelism comes from the processes, and ignores
Ctrl-C: the parent stops the batch (:class:`Interrupted` says what was
finished) and ends its workers.  As with any such pool, a script calling
these functions with several workers must do so under
``if __name__ == "__main__":``.
"""

from __future__ import annotations

import functools
import multiprocessing as mp
import signal
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from typing import TypeVar

import cv2

__all__ = ["init_worker", "keep_freed_memory", "imap_in_workers", "imap_stream_in_workers", "run_in_workers", "Interrupted", "Terminated",
           "stop_on_sigterm", "stopped_as", "interruption_of"]


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the program is, like Ctrl-C's KeyboardInterrupt."""

    signum = signal.SIGTERM


def _raise_terminated(signum: int, frame: object) -> None:
    raise Terminated()


def stop_on_sigterm() -> None:
    """Make SIGTERM stop the program as Ctrl-C does (cleanly, through ``except KeyboardInterrupt``)."""
    signal.signal(signal.SIGTERM, _raise_terminated)


class Interrupted(Exception):
    """A job stopped by SIGINT or SIGTERM; the message says what was finished."""

    def __init__(self, message: str, signum: int | None = None) -> None:
        super().__init__(message)
        self.signum = int(signum or signal.SIGINT)

    @property
    def exit_status(self) -> int:
        """130 for SIGINT, 143 for SIGTERM (the shells' 128 + signal)."""
        return 128 + self.signum

T = TypeVar("T")
R = TypeVar("R")


RESUME_HINT = "their outputs are complete, re-run the same command to do the rest"


@contextmanager
def stopped_as(describe: Callable[[], str]) -> Iterator[None]:
    """Turn Ctrl-C or SIGTERM inside the block into :class:`Interrupted`, whose
    message ``describe()`` gives at that moment (what was finished)."""
    try:
        yield
    except KeyboardInterrupt as exc:
        raise Interrupted(describe(), getattr(exc, "signum", None)) from None
    except Exception as exc:  # a signal that landed inside an import surfaces as its ImportError
        signal_exc = interruption_of(exc)
        if signal_exc is None:
            raise
        raise Interrupted(describe(), getattr(signal_exc, "signum", None)) from None


def interruption_of(exc: BaseException) -> KeyboardInterrupt | None:
    """The Ctrl-C or SIGTERM behind ``exc`` (in its chain of causes), if any: a
    signal arriving while a C extension initialises comes back as an ImportError.

    >>> try:
    ...     try:
    ...         raise Terminated()
    ...     except Terminated as t:
    ...         raise ImportError("initialization failed") from t
    ... except ImportError as e:
    ...     type(interruption_of(e)).__name__
    'Terminated'
    """
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return exc
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return None


MMAP_THRESHOLD = 32 << 20
TRIM_THRESHOLD = 128 << 20


@functools.cache
def keep_freed_memory(mmap_threshold: int = MMAP_THRESHOLD, trim_threshold: int = TRIM_THRESHOLD) -> bool:
    """Let glibc's allocator keep freed memory for the next frame (arrays below
    ``mmap_threshold`` from the heap, up to ``trim_threshold`` of it kept free)
    instead of handing it back to the kernel after every frame.  A frame makes
    dozens of image-sized arrays, and by default many come back as fresh pages
    each time: about 1000 page faults a GMRPD frame in reference mode (80 with
    this), and 1350 in default mode before its compiled kernels (about 1.5 ms of
    18), 200-400 with them (50).  Process-wide,
    so it is for the processes the batch and stream commands run in, not for a
    library call.  Returns whether it took effect (glibc only; elsewhere nothing
    changes)."""
    import ctypes
    import platform

    if platform.libc_ver()[0] != "glibc":
        return False
    try:
        libc = ctypes.CDLL(None)
        m_trim_threshold, m_mmap_threshold = -1, -3  # (malloc.h)
        return bool(libc.mallopt(m_mmap_threshold, int(mmap_threshold)) and libc.mallopt(m_trim_threshold, int(trim_threshold)))
    except (OSError, AttributeError):
        return False


def init_worker() -> None:
    """Settings of a process that runs a batch's frames: single-threaded OpenCV
    (parallelism comes from the processes), :func:`keep_freed_memory`, and in a
    worker Ctrl-C ignored (the parent handles it) and SIGTERM's default action."""
    cv2.setNumThreads(1)
    keep_freed_memory()
    if mp.parent_process() is not None:  # a worker: the parent handles Ctrl-C, SIGTERM ends it quietly
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)


def imap_in_workers(func: Callable[[T], R], tasks: Iterable[T], workers: int) -> Iterator[R]:
    """``map`` over ``tasks`` in input order, in ``workers`` processes (in this
    process when ``workers <= 1``); ``func`` must be a module-level function."""
    tasks = list(tasks)
    if workers <= 1 or len(tasks) <= 1:
        init_worker()
        for t in tasks:
            yield func(t)
        return
    with _pool(min(workers, len(tasks))) as pool:
        yield from pool.imap(func, tasks, chunksize=1)


def _pool(workers: int):
    """A pool whose workers start with Ctrl-C ignored and that is never left half
    made: a SIGINT to the process group while a worker starts (before
    :func:`init_worker`) must print no traceback, in the worker or in one whose
    pool was abandoned before it finished starting.  The workers inherit the ignored
    SIGINT from the fork server (or, spawned, from this process), which is started
    while this process ignores SIGINT for a moment; a Ctrl-C that comes while the
    pool is being made is held back, and then ends the pool and is raised."""
    method = "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"
    ctx = mp.get_context(method)
    if method == "forkserver":
        from multiprocessing import forkserver

        with _sigint_ignored():
            forkserver.ensure_running()  # (a no-op once it runs)
    with _sigint_ignored() if method == "spawn" else _sigint_held() as held:
        pool = ctx.Pool(workers, initializer=init_worker)
    if held:
        pool.terminate()
        pool.join()
        held[0](signal.SIGINT, None)  # (the handler it was held from: Ctrl-C's KeyboardInterrupt)
    return pool


@contextmanager
def _sigint_ignored() -> Iterator[list]:
    """SIGINT ignored in the block (main thread only; elsewhere nothing changes)."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield []
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield []
    finally:
        signal.signal(signal.SIGINT, previous)


@contextmanager
def _sigint_held() -> Iterator[list]:
    """SIGINT held back in the block (main thread only): the yielded list gets the
    handler it was held from when one came, for the caller to call once it is safe."""
    import threading

    held: list = []
    if threading.current_thread() is not threading.main_thread():
        yield held
        return
    previous = signal.getsignal(signal.SIGINT)

    def hold(signum: int, frame: object) -> None:
        if callable(previous) and not held:
            held.append(previous)

    signal.signal(signal.SIGINT, hold)
    try:
        yield held
    finally:
        signal.signal(signal.SIGINT, previous)


def imap_stream_in_workers(func: Callable[[T], R], tasks: Iterable[T], workers: int, window: int | None = None) -> Iterator[R]:
    """``map`` over a stream of ``tasks`` (an iterator read as it goes: a bag's
    frames) in input order, in ``workers`` processes, with at most ``window``
    tasks (default ``2 * workers``) read ahead and in flight, so that a long
    stream never piles up in memory; in this process when ``workers <= 1``."""
    if workers <= 1:
        init_worker()
        for t in tasks:
            yield func(t)
        return
    from collections import deque

    window = window or 2 * workers
    with _pool(workers) as pool:
        pending: deque = deque()
        for t in tasks:
            pending.append(pool.apply_async(func, (t,)))
            if len(pending) >= window:
                yield pending.popleft().get()
        while pending:
            yield pending.popleft().get()


def run_in_workers(func: Callable[[T], R], tasks: Iterable[T], workers: int, desc: str, progress: bool = True) -> list[R]:
    """:func:`imap_in_workers` with a progress bar (one tick per task); results in input order."""
    from tqdm import tqdm

    tasks = list(tasks)
    results: list[R] = []
    with stopped_as(lambda: f"{desc}: stopped after {len(results)} of {len(tasks)} frames; {RESUME_HINT}"):
        with tqdm(total=len(tasks), desc=desc, unit="frame", disable=not progress) as bar:
            for r in imap_in_workers(func, tasks, workers):
                results.append(r)
                bar.update()
    return results
