"""Independent solves side by side (:mod:`popbal.numerics.solver_threads`): the mixture preconditioner's groups,
the intruder's sizes and the transient's two resolutions.

Each group's factorisation and solve, each size's solve and each run, is the same computation whichever thread runs it, so
the answers are the same on one thread and on two; the budget is round-off (1e-12 relative to the largest entry),
not bit equality. The threads must really be used where the work is large enough, and not below
:data:`~popbal.numerics.solver_threads.THREADED_UNKNOWNS`; a task on the pool runs its own tasks in turn.
"""

from __future__ import annotations

import threading

import numba
import numpy as np
import pytest

import popbal
from popbal.mixture import linear
from popbal.mixture.arguments import mixture_problem, model_of_call
from popbal.mixture.linear import ClassMatrices, ClassPreconditioner
from popbal.mixture.newton import PRECONDITIONER_WIDTH, size_groups
from popbal.numerics import solver_threads as solver_threads_module
from popbal.numerics.solver_threads import THREADED_UNKNOWNS, map_in_threads, solver_threads
from popbal.numerics.sparse_lu import OrderedLU
from popbal.solvers import steady as steady_module
from popbal.solvers import transient as transient_module


def _record_threads(monkeypatch: pytest.MonkeyPatch, module: object, name: str) -> list[str]:
    """``module.name`` wrapped to record the name of every thread that calls it; the list it records into."""
    names: list[str] = []
    original = getattr(module, name)

    def recorded(*args, **kwargs):
        names.append(threading.current_thread().name)
        return original(*args, **kwargs)

    monkeypatch.setattr(module, name, recorded)
    return names


def _thread_names(items: list[int], unknowns: int | None, threads: int) -> set[str]:
    return set(map_in_threads(lambda _: threading.current_thread().name, items, unknowns, threads))


def test_tasks_run_on_the_pool_where_they_are_large_and_in_order() -> None:
    assert map_in_threads(lambda x: 10 * x, list(range(7)), THREADED_UNKNOWNS, threads=2) == [10 * x for x in range(7)]
    pooled = _thread_names(list(range(8)), THREADED_UNKNOWNS, threads=2)
    assert pooled and all(name.startswith("popbal-solve") for name in pooled)
    # small tasks, one thread, or one task: on the calling thread
    caller = {threading.current_thread().name}
    assert _thread_names(list(range(8)), THREADED_UNKNOWNS - 1, threads=2) == caller
    assert _thread_names(list(range(8)), THREADED_UNKNOWNS, threads=1) == caller
    assert _thread_names([0], THREADED_UNKNOWNS, threads=2) == caller
    # a task on the pool runs its own tasks in turn, on its own thread: the pool never waits on itself
    nested = map_in_threads(lambda _: _thread_names([0, 1, 2], None, threads=2), [0, 1], None, threads=2)
    assert all(len(names) == 1 and next(iter(names)).startswith("popbal-solve") for names in nested)
    assert solver_threads() == numba.get_num_threads()


def test_an_exception_of_a_task_reaches_the_caller() -> None:
    def fails(x: int) -> int:
        if x == 2:
            raise ValueError("task 2")
        return x

    with pytest.raises(ValueError, match="task 2"):
        map_in_threads(fails, [0, 1, 2, 3], THREADED_UNKNOWNS, threads=2)


def test_the_preconditioner_is_the_same_on_one_thread_and_on_two(monkeypatch: pytest.MonkeyPatch) -> None:
    field = popbal.perpetual_avalanche((160, 40))
    params = model_of_call(None, c=None, tau=None, diffusion=None, closure=None, scaling=None, segregation=None)
    sizes = popbal.size_classes(lognormal=(1.0, 0.3), n=12)
    geometry, _, phi, newton = mixture_problem(field, sizes, None, params)
    state = newton.exchange.evaluate(phi)
    groups = size_groups(1.0 / newton.exchange.inverse_sizes, PRECONDITIONER_WIDTH)
    assert len(groups) >= 2 and phi.size // len(groups) >= THREADED_UNKNOWNS  # the threads are used
    names = _record_threads(monkeypatch, linear.BorderedClassSolver, "solve")
    rng = np.random.default_rng(3)
    cells, inventories = rng.standard_normal(phi.shape), rng.standard_normal(phi.shape[0])
    answers = []
    before = numba.get_num_threads()
    try:
        for threads in (1, 2):
            numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
            preconditioner = ClassPreconditioner(ClassMatrices(geometry), state, 0.1, [OrderedLU() for _ in groups], groups)
            names.clear()
            answers.append(preconditioner.apply(cells, inventories))
            on_pool = [name.startswith("popbal-solve") for name in names]
            assert len(names) == len(groups) and all(on_pool) == (numba.get_num_threads() > 1) and any(on_pool) == all(on_pool)
    finally:
        numba.set_num_threads(before)
    (x1, m1), (x2, m2) = answers
    assert np.max(np.abs(x1 - x2)) <= 1e-12 * np.max(np.abs(x1))
    assert np.max(np.abs(m1 - m2)) <= 1e-12 * np.max(np.abs(m1))
    # the bordered solve meets the inventory rows exactly: Σ_i V_i x_{k,i} = inventories_k
    assert np.max(np.abs(x2 @ geometry.volume - inventories)) <= 1e-12 * np.max(np.abs(x2) @ geometry.volume)


def test_the_intruder_sizes_solved_side_by_side_are_those_solved_in_turn(monkeypatch: pytest.MonkeyPatch) -> None:
    """``steady_intruder`` of several sizes: on the pool with two threads, the same densities as on one (round-off:
    each size's solve is the same arithmetic whichever thread runs it), each size's own time and grid kept in order."""
    field = popbal.perpetual_avalanche((62, 12))
    sizes = [4.9, 2.1, 1.2]
    names = _record_threads(monkeypatch, steady_module, "adaptive_steady")
    results = {}
    for threads in (1, 2):
        monkeypatch.setattr(solver_threads_module, "solver_threads", lambda threads=threads: threads)
        names.clear()
        results[threads] = popbal.steady_intruder(field, sizes)
        assert len(names) == len(sizes) and all(name.startswith("popbal-solve") for name in names) == (threads == 2)
    one, two = results[1], results[2]
    assert np.max(np.abs(one.density - two.density)) <= 1e-12 * np.max(one.density)
    assert [g.shape for g in one.grids] == [g.shape for g in two.grids]
    assert [e.relative_width for e in one.estimates] == pytest.approx([e.relative_width for e in two.estimates], rel=1e-9)
    assert np.all(two.solve_time > 0) and two.total_probability() == pytest.approx(1.0, abs=1e-12)


def test_the_transient_estimate_runs_beside_the_answer(monkeypatch: pytest.MonkeyPatch) -> None:
    """``evolve_intruder``'s second run (its error estimate) beside the answer's: on the pool with two threads, the
    same snapshots and estimates as in turn (round-off)."""
    field = popbal.perpetual_avalanche((31, 6))
    names = _record_threads(monkeypatch, transient_module, "_evolve_on")
    runs = {}
    for threads in (1, 2):
        monkeypatch.setattr(solver_threads_module, "solver_threads", lambda threads=threads: threads)
        names.clear()
        runs[threads] = popbal.evolve_intruder(field, 2.1, 2.0, dt=0.1, n_snapshots=3)
        assert len(names) == 2 and all(name.startswith("popbal-solve") for name in names) == (threads == 2)
    one, two = runs[1], runs[2]
    assert np.max(np.abs(one.densities - two.densities)) <= 1e-12 * np.max(one.densities)
    first, second = one.snapshot_estimates, two.snapshot_estimates
    assert len(second) == len(two.times) - 1 and all(np.isfinite(e.l1) and e.l1 > 0 for e in second)
    assert [e.l1 for e in first] == pytest.approx([e.l1 for e in second], rel=1e-9)
