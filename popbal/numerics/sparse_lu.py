"""Sparse LU of M-matrices with a fill-reducing ordering computed once per sparsity pattern."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

#: SuperLU options for structurally symmetric M-matrices: minimum degree on A + Aᵀ and no
#: pivoting. Gaussian elimination of a column diagonally dominant M-matrix needs none, and
#: without it the factors keep the sign pattern of an M-matrix, so a non-negative
#: right-hand side gives a non-negative solution up to round-off in the pivots.
_SUPERLU_OPTIONS = dict(diag_pivot_thresh=0.0, options=dict(SymmetricMode=True))

#: Bytes of right-hand sides solved together in one triangular sweep (16 columns of the default 248 × 50
#: grid). SuperLU's multi-column solve reuses each supernode of the factors across the columns, but once the
#: block of columns outgrows the caches the cost per column grows again. At one BLAS thread the mixture
#: preconditioner of 256 classes on that grid (4 groups of 64) applies 10–30 % faster than in whole groups
#: (the spread is the host's, between runs), those of 16 and 64 classes (groups of 4 and 16) are unchanged
#: (``validation/bench_lu_block.py``).
SOLVE_BLOCK_BYTES = 1_600_000


def columns_per_sweep(rows: int, itemsize: int = 8) -> int:
    """Right-hand sides of ``rows`` entries of ``itemsize`` bytes solved in one sweep (:data:`SOLVE_BLOCK_BYTES`), at least 1.

    >>> columns_per_sweep(12_400)  # the default 248 × 50 grid, float64
    16
    """
    return max(1, SOLVE_BLOCK_BYTES // (itemsize * rows))


class OrderedLU:
    """Factorises matrices that share one sparsity pattern, reusing the first ordering.

    The first call to :meth:`factorize` lets SuperLU choose a minimum-degree
    ordering; later matrices are permuted symmetrically by that ordering and
    factorised in natural order, which skips the ordering step.
    """

    def __init__(self) -> None:
        self._permutation: np.ndarray | None = None
        self._pattern: tuple[int, int] | None = None
        #: Non-zeros of L + U of the latest factorisation (memory ≈ 12 bytes each).
        self.last_fill = 0

    def factorize(self, matrix: sp.spmatrix) -> _PermutedLU:
        """Factorise ``matrix`` (CSC) and return an object with ``solve(rhs)``."""
        matrix = sp.csc_matrix(matrix)
        pattern = (matrix.shape[0], matrix.nnz)
        if self._permutation is None or pattern != self._pattern:
            lu = splu(matrix, permc_spec="MMD_AT_PLUS_A", **_SUPERLU_OPTIONS)
            # SuperLU factorises A[:, argsort(perm_c)] (scipy: Pr A Pc = L U)
            self._permutation, self._pattern = np.argsort(lu.perm_c), pattern
            factors = _PermutedLU(lu, None)
        else:
            perm = self._permutation
            permuted = matrix[perm][:, perm].tocsc()
            lu = splu(permuted, permc_spec="NATURAL", **_SUPERLU_OPTIONS)
            factors = _PermutedLU(lu, perm)
        self.last_fill = int(lu.L.nnz + lu.U.nnz)
        return factors


class _PermutedLU:
    def __init__(self, lu, permutation: np.ndarray | None) -> None:
        self._lu = lu
        self._permutation = permutation

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """``A⁻¹ rhs`` for ``rhs`` of shape (n,) or (n, m), the columns in blocks of :data:`SOLVE_BLOCK_BYTES`."""
        columns = columns_per_sweep(rhs.shape[0], rhs.itemsize)
        if rhs.ndim == 2 and rhs.shape[1] > columns:
            out = np.empty(rhs.shape, order="F")
            for first in range(0, rhs.shape[1], columns):
                block = slice(first, first + columns)
                out[:, block] = self.solve(rhs[:, block])
            return out
        if self._permutation is None:
            return self._lu.solve(rhs)
        out = np.empty_like(rhs)
        out[self._permutation] = self._lu.solve(rhs[self._permutation])
        return out
