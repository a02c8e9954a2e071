"""A pool of forked worker processes that inherit a loaded state (Linux only).

``assess`` spreads a batch of logs over workers that share the already loaded
and verified model: forking hands it over without pickling it. The workers
ignore Ctrl-C (the parent handles it and stops them) and die with the parent
(``PR_SET_PDEATHSIG``), so a station script's timeout that kills mapcli leaves
no orphaned workers behind.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Iterator, Sequence
from contextlib import suppress
from typing import Any, TypeVar

T = TypeVar("T")
R = TypeVar("R")

_PR_SET_PDEATHSIG = 1  # <linux/prctl.h>
_worker_task: Callable[[Any], Any] | None = None  # set in each worker by _start_worker


def can_fork() -> bool:
    """Linux only: fork is unsafe with macOS system libraries, and the workers rely on
    ``PR_SET_PDEATHSIG`` to die with a killed parent."""
    import multiprocessing

    return sys.platform.startswith("linux") and "fork" in multiprocessing.get_all_start_methods()


def forked_map(task: Callable[[T], R], items: Sequence[T], workers: int) -> Iterator[R]:
    """``task(item)`` for each item, in order, in ``workers`` forked processes.

    ``task`` (and whatever it holds, e.g. a loaded model) is inherited by the fork,
    not pickled; the items and results are pickled. Call only when :func:`can_fork`.
    Leaving the iterator early cancels the items not yet started.
    """
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    context = multiprocessing.get_context("fork")
    with ProcessPoolExecutor(max_workers=workers, mp_context=context,
                             initializer=_start_worker, initargs=(task, os.getpid())) as pool:
        futures = [pool.submit(_run_in_worker, item) for item in items]
        try:
            for future in futures:
                yield future.result()
        finally:
            for future in futures:
                future.cancel()


def _start_worker(task: Callable[[Any], Any], parent: int) -> None:
    """Worker set-up: keep the task; leave Ctrl-C to the parent; die with the parent."""
    import ctypes
    import signal

    global _worker_task
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    with suppress(OSError, AttributeError):  # a libc without prctl: nothing to arm
        ctypes.CDLL(None).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(1)
    _worker_task = task


def _run_in_worker(item: Any) -> Any:
    assert _worker_task is not None, "worker not started by forked_map"
    return _worker_task(item)
