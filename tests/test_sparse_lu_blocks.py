"""Multi-column solves of :class:`popbal.numerics.sparse_lu.OrderedLU` factors run in blocks of columns and give
the same answer as one sweep over all columns, for the first (ordering) and later (reused ordering) factors."""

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
def test_blocked_columns_equal_one_sweep_and_solve_the_system(which: str, monkeypatch: pytest.MonkeyPatch) -> None:
    matrix = _grid_m_matrix(12, 7, 3)
    lu = OrderedLU()
    factors = lu.factorize(matrix)
    if which == "reused ordering":
        factors = lu.factorize((matrix * 1.5).tocsc())
        matrix = matrix * 1.5
    rhs = np.asfortranarray(np.random.default_rng(4).random((matrix.shape[0], 11)))
    monkeypatch.setattr(sparse_lu, "SOLVE_BLOCK_BYTES", 1 << 62)
    whole = factors.solve(rhs)
    widths = []

    class Spy:  # SuperLU's factors, recording how many columns each sweep gets
        def __init__(self, lu) -> None:
            self.lu = lu

        def solve(self, b: np.ndarray) -> np.ndarray:
            widths.append(b.shape[1])
            return self.lu.solve(b)

    monkeypatch.setattr(factors, "_lu", Spy(factors._lu))
    monkeypatch.setattr(sparse_lu, "SOLVE_BLOCK_BYTES", 3 * 8 * matrix.shape[0])  # three columns per sweep
    blocked = factors.solve(rhs)
    assert widths == [3, 3, 3, 2]
    # columns are independent: the blocked answer is the whole sweep's to round-off, and solves A x = b with a
    # backward error of round-off size (the residual against ‖A‖∞ ‖x‖∞; a lost or misplaced column gives O(1))
    assert np.abs(blocked - whole).max() <= 1e-13 * np.abs(whole).max()
    scale = abs(matrix).sum(axis=1).max() * np.abs(blocked).max()
    assert np.abs(matrix @ blocked - rhs).max() <= 1e-13 * scale
