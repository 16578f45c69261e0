"""Multi-column solves of :class:`popbal.numerics.sparse_lu.OrderedLU` factors from
:data:`~popbal.numerics.sparse_lu.COMPILED_SOLVE_COLUMNS` columns on sweep SuperLU's factors with popbal's compiled
loops; they give SuperLU's own answer, for the first (ordering) and later (reused ordering) factors.

Round-off budget: the same factors swept in another order, on a well-conditioned M-matrix (a diagonal of 1e-3
beside face rates of 1–2): 1e-13 relative to the largest entry of the answer, and a backward error of 1e-13
against ‖A‖∞ ‖x‖∞ (a lost, misplaced or mis-permuted column gives O(1))."""

import numpy as np
import pytest
import scipy.sparse as sp

from popbal.numerics import sparse_lu
from popbal.numerics.sparse_lu import OrderedLU


def _grid_m_matrix(nx: int, nz: int, seed: int) -> sp.csc_matrix:
    """A column diagonally dominant 5-point M-matrix on an nx × nz grid with random face rates."""
    rng = np.random.default_rng(seed)
    index = np.arange(nx * nz).reshape(nx, nz)
    rows, cols, values = [], [], []
    diagonal = np.full(nx * nz, 1e-3)
    for lower, upper in ((index[:-1].ravel(), index[1:].ravel()), (index[:, :-1].ravel(), index[:, 1:].ravel())):
        forward, backward = 1.0 + rng.random(lower.size), 1.0 + rng.random(lower.size)
        rows += [upper, lower]
        cols += [lower, upper]
        values += [-forward, -backward]
        np.add.at(diagonal, lower, forward)
        np.add.at(diagonal, upper, backward)
    n = nx * nz
    rows.append(np.arange(n))
    cols.append(np.arange(n))
    values.append(diagonal)
    return sp.csc_matrix((np.concatenate(values), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))


@pytest.mark.parametrize("which", ["first", "reused ordering"])
def test_compiled_sweeps_give_superlus_answer_and_solve_the_system(which: str, monkeypatch: pytest.MonkeyPatch) -> None:
    matrix = _grid_m_matrix(12, 7, 3)
    lu = OrderedLU()
    factors = lu.factorize(matrix)
    if which == "reused ordering":
        factors = lu.factorize((matrix * 1.5).tocsc())
        matrix = matrix * 1.5
    rhs = np.asfortranarray(np.random.default_rng(4).random((matrix.shape[0], 11)))
    monkeypatch.setattr(sparse_lu, "COMPILED_SOLVE_COLUMNS", 1 << 62)
    superlu = factors.solve(rhs)
    monkeypatch.setattr(sparse_lu, "COMPILED_SOLVE_COLUMNS", 8)
    calls = []

    class Spy:  # SuperLU's factors, recording whether its own solve ran
        def __init__(self, lu) -> None:
            self.lu = lu
            self.L, self.U, self.perm_r, self.perm_c, self.shape = lu.L, lu.U, lu.perm_r, lu.perm_c, lu.shape

        def solve(self, b: np.ndarray) -> np.ndarray:
            calls.append(b.shape)
            return self.lu.solve(b)

    monkeypatch.setattr(factors, "_lu", Spy(factors._lu))
    swept = factors.solve(rhs)
    few = factors.solve(rhs[:, :3])
    assert calls == [(matrix.shape[0], 3)]  # 11 columns swept by the compiled loops, 3 by SuperLU
    assert np.abs(swept - superlu).max() <= 1e-13 * np.abs(superlu).max()
    assert np.abs(few - superlu[:, :3]).max() <= 1e-13 * np.abs(superlu).max()
    scale = abs(matrix).sum(axis=1).max() * np.abs(swept).max()
    assert np.abs(matrix @ swept - rhs).max() <= 1e-13 * scale
