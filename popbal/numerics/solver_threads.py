"""Independent sparse solves run side by side on the cores: SuperLU releases the GIL while it factorises and solves.

These are independent solves that one core would do in turn while the other idles (the BLAS pools are held
at one thread inside popbal's solves, :mod:`popbal.threads`):

* the mixture's preconditioner factorises and solves one own-class operator per group of classes
  (:class:`popbal.mixture.linear.ClassPreconditioner`), and the exchange's compiled face loops, which release the
  GIL too, run on ranges of faces (:func:`popbal.mixture.kernels.on_face_ranges`);
* :func:`popbal.steady_intruder` solves each size ratio on a grid of its own;
* :func:`popbal.evolve_intruder` runs its error estimate's second resolution beside the answer's;
* :func:`popbal.fit_law` checks its optimum with a converged solve of every size, each with its own model.

:func:`map_in_threads` runs such tasks on a pool of :func:`solver_threads` threads, created on first use
and kept for the process (its threads never exit while the factors they made are in use). A task that
itself calls :func:`map_in_threads` runs its tasks in turn: the pool's threads never wait on the pool.
Each solve still checks its own memory (:data:`popbal.numerics.grid_design.MEMORY_SHARE`, half the available
memory at the time it starts), so two side by side on 2 cores fit together. Interrupted (Ctrl-C), the call
stops waiting at once; a solve already running on the pool finishes before the process exits.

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

#: Unknowns of one task (cells × classes of a group's solve, face-class pairs of a range of faces) from which tasks
#: run on the pool: the groups of the default field's 248 × 50 grid (12 400 cells) run there where a group holds two
#: classes or more, and its face loops (four ranges on 2 threads) from four classes on; those of small grids (the
#: tests' 10²–10³ cells) stay on the calling thread, where a task is not much longer than a hand-over to another
#: thread. A choice, not a measured optimum: ``validation/results/bench_solver_threads.md`` measures the default
#: field only.
THREADED_UNKNOWNS = 20_000

#: Name prefix of the pool's threads.
THREAD_PREFIX = "popbal-solve"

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
            _pools[threads] = ThreadPoolExecutor(max_workers=threads, thread_name_prefix=THREAD_PREFIX)
        return _pools[threads]


def map_in_threads(function: Callable[[T], R], items: Sequence[T], unknowns: int | None = None, threads: int | None = None) -> list[R]:
    """``[function(item) for item in items]``, on :func:`solver_threads` threads where that pays.

    Parameters
    ----------
    function : callable
        Independent tasks: each releases the GIL for most of its time (a sparse factorisation or solve) and
        writes only its own outputs.
    items : sequence
        One per task.
    unknowns : int, optional
        Unknowns of the average task; below :data:`THREADED_UNKNOWNS` every task runs on the calling thread.
        None: every task is a whole solve, always worth a thread.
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
    small = unknowns is not None and unknowns < THREADED_UNKNOWNS
    inside = threading.current_thread().name.startswith(THREAD_PREFIX)
    if threads == 1 or len(items) < 2 or small or inside:
        return [function(item) for item in items]
    return list(_pool(min(threads, len(items))).map(function, items))
