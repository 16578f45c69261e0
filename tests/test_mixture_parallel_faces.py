"""The mixture's face loops give the same exchange in face ranges side by side as in one serial pass (issue 21).

:func:`popbal.mixture.kernels.exchange_faces` and :func:`~popbal.mixture.kernels.jacobian_product` split their
faces into ranges that run on the solver threads where a range holds
:data:`~popbal.numerics.solver_threads.THREADED_UNKNOWNS` face-class pairs, and add the faces' flows into the
cells in one serial pass. Here the threshold is moved so that the same small problem (about 1 500 faces) runs
both ways. Round-off budget: each face's arithmetic and the sums are the same both ways, so only a compiler's
different contraction of the loops could separate them: 1e-13 relative to each array's largest entry.
"""

from __future__ import annotations

import numba
import numpy as np
import pytest

import popbal
from popbal.mixture import kernels
from popbal.mixture.arguments import mixture_problem, model_of_call
from popbal.numerics.solver_threads import map_in_threads

BUDGET = 1e-13


def _exchange_and_state():
    field = popbal.perpetual_avalanche((40, 20))
    params = model_of_call(None, c=None, tau=None, diffusion=None, closure=None, scaling=None, segregation=None)
    geometry, _, phi, newton = mixture_problem(field, popbal.size_classes(lognormal=(1.0, 0.3), n=4), None, params)
    rng = np.random.default_rng(7)
    phi = phi * (1.0 + 0.5 * rng.random(phi.shape))  # a composition that varies from cell to cell
    return newton.exchange, phi / phi.sum(axis=0), rng


def _close(parallel: np.ndarray, serial: np.ndarray) -> bool:
    return bool(np.max(np.abs(parallel - serial)) <= BUDGET * max(np.max(np.abs(serial)), np.finfo(float).tiny))


def test_face_ranges_side_by_side_give_the_serial_exchange_and_jacobian(monkeypatch: pytest.MonkeyPatch) -> None:
    exchange, phi, rng = _exchange_and_state()
    x = rng.standard_normal(phi.shape)
    before, threads = numba.get_num_threads(), min(2, numba.config.NUMBA_NUM_THREADS)
    numba.set_num_threads(threads)
    ranges: list[list[tuple[int, int]]] = []

    def recorded(function, items, *args, **kwargs):
        ranges.append(list(items))
        return map_in_threads(function, items, *args, **kwargs)

    monkeypatch.setattr(kernels, "map_in_threads", recorded)
    results = {}
    try:
        for name, threshold in (("serial", np.iinfo(np.int64).max), ("parallel", 0)):
            monkeypatch.setattr(kernels, "THREADED_UNKNOWNS", threshold)
            ranges.clear()
            state = exchange.evaluate(phi)
            results[name] = (state, exchange.jacobian_product(state, x))
            # every face in exactly one range, in order: one range serially, two per thread side by side
            n_faces = exchange.geometry.n_faces
            assert len(ranges) == 2
            assert all(spans[0][0] == 0 and spans[-1][1] == n_faces for spans in ranges)
            assert all(a[1] == b[0] for spans in ranges for a, b in zip(spans[:-1], spans[1:]))
            side_by_side = name == "parallel" and threads > 1
            assert {len(spans) for spans in ranges} == {threads * kernels.RANGES_PER_THREAD if side_by_side else 1}
    finally:
        numba.set_num_threads(before)
    serial, parallel = results["serial"], results["parallel"]
    for field in ("drift", "a", "b", "flux_drift", "mu_lower", "mu_upper", "balance", "residual", "gross"):
        assert _close(getattr(parallel[0], field), getattr(serial[0], field)), field
    assert _close(parallel[1], serial[1])
    # the residual is a sum of antisymmetric face flows: every class's cell residuals sum to zero
    assert np.max(np.abs(parallel[0].residual.sum(axis=1))) <= 1e-12 * np.max(parallel[0].gross)
