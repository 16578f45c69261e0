"""Independent sparse solves run side by side on the cores: SuperLU releases the GIL while it factorises and solves.

The mixture's preconditioner factorises and solves one own-class operator per group of classes
(:class:`popbal.mixture.linear.ClassPreconditioner`); the groups are independent, and one core does
them in turn while the other idles (the BLAS pools are held at one thread inside popbal's solves,
:mod:`popbal.threads`, and the face loops below :data:`popbal.mixture.kernels.PARALLEL_FACE_CLASSES`
run serially). :func:`map_in_threads` runs them on a pool of :func:`solver_threads` threads, created
on first use and kept for the process (its threads never exit while the factors they made are in use).

The thread count is numba's (``numba.get_num_threads()``: ``NUMBA_NUM_THREADS`` or
``numba.set_num_threads`` set it, the core count by default), so one setting limits every compiled
and threaded loop of popbal. Work below :data:`THREADED_UNKNOWNS` unknowns per task stays on the
calling thread: handing a task to the pool costs tens of microseconds.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import TypeVar

import numba

T = TypeVar("T")
R = TypeVar("R")

#: Unknowns of one task (cells × classes of a group's solve) from which tasks run on the pool. On the default field's
#: 3 100-cell coarse grid a group's solve takes about 0.1 ms, comparable to handing it to another thread.
THREADED_UNKNOWNS = 20_000

_lock = threading.Lock()
_pools: dict[int, ThreadPoolExecutor] = {}


def solver_threads() -> int:
    """Threads for independent solves: numba's thread count (≥ 1).

    >>> solver_threads() >= 1
    True
    """
    return max(1, int(numba.get_num_threads()))


def _pool(threads: int) -> ThreadPoolExecutor:
    with _lock:
        if threads not in _pools:
            _pools[threads] = ThreadPoolExecutor(max_workers=threads, thread_name_prefix="popbal-solve")
        return _pools[threads]


def map_in_threads(function: Callable[[T], R], items: Sequence[T], unknowns: int, threads: int | None = None) -> list[R]:
    """``[function(item) for item in items]``, on :func:`solver_threads` threads where that pays.

    Parameters
    ----------
    function : callable
        Independent tasks: each releases the GIL for most of its time (a sparse factorisation or solve) and
        writes only its own outputs.
    items : sequence
        One per task.
    unknowns : int
        Unknowns of the average task; below :data:`THREADED_UNKNOWNS` every task runs on the calling thread.
    threads : int, optional
        Thread count (default :func:`solver_threads`).

    Returns
    -------
    list
        The results in the order of ``items``; an exception of a task is raised here.

    Examples
    --------
    >>> map_in_threads(lambda x: x * x, [1, 2, 3], unknowns=10**6, threads=2)
    [1, 4, 9]
    """
    threads = solver_threads() if threads is None else max(1, int(threads))
    if threads == 1 or len(items) < 2 or unknowns < THREADED_UNKNOWNS:
        return [function(item) for item in items]
    return list(_pool(min(threads, len(items))).map(function, items))
