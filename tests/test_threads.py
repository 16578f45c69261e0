"""BLAS threads inside popbal's solves: limited while a solve runs, restored after it, set by
``blas_threads(n)`` or ``POPBAL_BLAS_THREADS``, a bad setting refused (issue 21)."""

from __future__ import annotations

import inspect

import numba
import numpy as np
import pytest
import threadpoolctl

import popbal
from popbal.errors import InputError
from popbal.mixture import steady_mixture
from popbal.threads import DEFAULT_THREADS, ENVIRONMENT_VARIABLE, blas_threads, limited_threads

ENTRY_POINTS = (popbal.steady_intruder, popbal.evolve_intruder, popbal.steady_mixture, popbal.evolve_mixture)


def blas_pools() -> list[int]:
    """Thread counts of the loaded BLAS libraries (numpy's and scipy's OpenBLAS)."""
    return [pool["num_threads"] for pool in threadpoolctl.threadpool_info() if pool["user_api"] == "blas"]


@limited_threads
def limited_pools() -> list[int]:
    return blas_pools()


@limited_threads
def nested_pools() -> tuple[list[int], list[int]]:
    """The pools here and in a limited call inside this one."""
    return blas_pools(), limited_pools()


@pytest.fixture
def two_threads():
    """The BLAS pools at 2 threads outside popbal (as OpenBLAS's default on 2 cores); restored afterwards."""
    if not blas_pools():
        pytest.skip("no BLAS library that threadpoolctl can control")
    with threadpoolctl.threadpool_limits(limits=2, user_api="blas"):
        assert set(blas_pools()) == {2}
        yield


@pytest.fixture
def no_setting(monkeypatch):
    monkeypatch.delenv(ENVIRONMENT_VARIABLE, raising=False)


def test_a_mixture_solve_runs_on_the_default_threads_and_restores_the_pools(two_threads, no_setting) -> None:
    seen: list[list[int]] = []
    numba_threads = numba.get_num_threads()
    numba_seen: list[int] = []

    def callback(progress) -> None:
        seen.append(blas_pools())
        numba_seen.append(numba.get_num_threads())

    field = popbal.perpetual_avalanche((31, 6))
    # the error estimate's second solve is a nested steady_mixture: it keeps the limit
    state = steady_mixture(field, [1.0, 2.0], [0.5, 0.5], callback=callback, resolution="field")
    assert seen and all(set(pools) == {DEFAULT_THREADS} for pools in seen)
    assert set(numba_seen) == {numba_threads}  # numba's own thread count is left alone
    assert set(blas_pools()) == {2}
    assert np.isfinite(state.phi).all()


def test_the_pools_are_restored_when_a_solve_raises(two_threads, no_setting) -> None:
    with pytest.raises(InputError):
        popbal.steady_intruder(popbal.perpetual_avalanche((31, 6)), -1.0)
    assert set(blas_pools()) == {2}


def test_the_environment_variable_sets_the_limit(two_threads, monkeypatch) -> None:
    monkeypatch.setenv(ENVIRONMENT_VARIABLE, "1")
    assert set(limited_pools()) == {1}
    monkeypatch.setenv(ENVIRONMENT_VARIABLE, " 3 ")
    assert set(limited_pools()) == {3}
    monkeypatch.setenv(ENVIRONMENT_VARIABLE, "none")  # leave the pools as they are
    assert set(limited_pools()) == {2}
    assert set(blas_pools()) == {2}


def test_an_explicit_count_overrides_the_environment_and_nested_calls_keep_it(two_threads, monkeypatch) -> None:
    monkeypatch.setenv(ENVIRONMENT_VARIABLE, "1")
    with blas_threads(3):
        assert set(limited_pools()) == {3}
        here, inside = nested_pools()
        assert set(here) == set(inside) == {3}
        with blas_threads(1):
            assert set(blas_pools()) == {1}
        assert set(blas_pools()) == {3}
    assert set(blas_pools()) == {2}
    here, inside = nested_pools()  # a limited call inside a limited call: one limit, not applied twice
    assert set(here) == set(inside) == {1}
    assert set(blas_threads(2)(limited_pools)()) == {2}
    with blas_threads(None):  # leave the pools alone, also inside the entry points
        assert set(limited_pools()) == {2}


@pytest.mark.parametrize("value", ["abc", "0", "-2", "1.5"])
def test_a_bad_environment_value_names_the_variable(monkeypatch, value) -> None:
    monkeypatch.setenv(ENVIRONMENT_VARIABLE, value)
    before = blas_pools()
    with pytest.raises(InputError, match=ENVIRONMENT_VARIABLE):
        limited_pools()
    with pytest.raises(InputError, match=ENVIRONMENT_VARIABLE):
        popbal.steady_intruder(popbal.perpetual_avalanche((31, 6)), 2.0)
    assert blas_pools() == before
    with blas_threads(1):  # an explicit count does not read the variable
        assert set(limited_pools()) <= {1}


@pytest.mark.parametrize("value", [0, -1, 1.5, True, "2"])
def test_a_bad_explicit_count_is_refused(value) -> None:
    with pytest.raises(InputError, match="blas_threads"):
        blas_threads(value)


@pytest.mark.parametrize("entry", ENTRY_POINTS, ids=lambda f: f.__name__)
def test_the_entry_points_keep_their_name_signature_and_docstring(entry) -> None:
    assert entry.__wrapped__.__doc__ == entry.__doc__ and "Parameters" in entry.__doc__
    assert inspect.signature(entry) == inspect.signature(entry.__wrapped__)
    assert "field" in inspect.signature(entry).parameters
    assert entry.__module__.startswith("popbal.") and entry.__qualname__ == entry.__wrapped__.__name__
