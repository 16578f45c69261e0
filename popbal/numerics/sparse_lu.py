"""Sparse LU of M-matrices with a fill-reducing ordering computed once per sparsity pattern; compiled sweeps of its factors."""

from __future__ import annotations

import numba
import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

#: SuperLU options for structurally symmetric M-matrices: minimum degree on A + Aᵀ and no
#: pivoting. Gaussian elimination of a column diagonally dominant M-matrix needs none, and
#: without it the factors keep the sign pattern of an M-matrix, so a non-negative
#: right-hand side gives a non-negative solution up to round-off in the pivots.
_SUPERLU_OPTIONS = dict(diag_pivot_thresh=0.0, options=dict(SymmetricMode=True))

#: Right-hand sides from which a solve sweeps SuperLU's factors with popbal's compiled loops (:func:`_lu_sweeps`)
#: instead of SuperLU's own solve. Its supernodal solve is the faster for a few columns; for many, a loop over the
#: non-zeros of the factors that updates all columns of a row at once (contiguous, vectorised) is. On the default
#: 248 × 50 grid the mixture preconditioner's groups hold 4, 16 and 64 classes for 16, 64 and 256 classes
#: (``validation/results/bench_lu_block.md`` times both ways).
COMPILED_SOLVE_COLUMNS = 8


@numba.njit(cache=True, nogil=True)
def _lu_sweeps(
    lower_pointers: np.ndarray,
    lower_rows: np.ndarray,
    lower_values: np.ndarray,
    upper_pointers: np.ndarray,
    upper_rows: np.ndarray,
    upper_values: np.ndarray,
    diagonal: np.ndarray,
    gather: np.ndarray,
    scatter: np.ndarray,
    rhs: np.ndarray,
    out: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """``out = A⁻¹ rhs`` (n, m) from the factors ``L U`` of the permuted ``A``: column-oriented sweeps, all m columns
    of a row updated together.

    ``lower_*`` hold the strictly lower part of L (its unit diagonal implied) and ``upper_*`` the strictly
    upper part of U (CSC: pointers, row indices, values), ``diagonal`` U's diagonal. The factorised system is
    ``L U w = z`` with ``z[gather[1, i]] = rhs[gather[0, i]]``, and ``out[scatter[0, i]] = w[scatter[1, i]]``.
    """
    n, m = rhs.shape
    w = np.empty((n, m))
    for i in range(n):
        w[gather[1, i]] = rhs[gather[0, i]]
    for j in range(n):
        for p in range(lower_pointers[j], lower_pointers[j + 1]):
            i = lower_rows[p]
            value = lower_values[p]
            for c in range(m):
                w[i, c] -= value * w[j, c]
    for j in range(n - 1, -1, -1):
        for c in range(m):
            w[j, c] /= diagonal[j]
        for p in range(upper_pointers[j], upper_pointers[j + 1]):
            i = upper_rows[p]
            value = upper_values[p]
            for c in range(m):
                w[i, c] -= value * w[j, c]
    for i in range(n):
        out[scatter[0, i]] = w[scatter[1, i]]


@numba.njit(cache=True)
def _strict_triangle(
    pointers: np.ndarray, rows: np.ndarray, values: np.ndarray, below: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:  # pragma: no cover - compiled
    """The entries of a CSC triangle strictly below (``below``) or above its diagonal, as CSC arrays, and the diagonal."""
    n = pointers.size - 1
    kept = np.zeros(n + 1, dtype=np.int64)
    diagonal = np.zeros(n)
    for j in range(n):
        count = 0
        for p in range(pointers[j], pointers[j + 1]):
            i = rows[p]
            if i == j:
                diagonal[j] = values[p]
            elif (i > j) == below:
                count += 1
        kept[j + 1] = kept[j] + count
    out_rows = np.empty(kept[n], dtype=np.int64)
    out_values = np.empty(kept[n])
    for j in range(n):
        q = kept[j]
        for p in range(pointers[j], pointers[j + 1]):
            i = rows[p]
            if i != j and (i > j) == below:
                out_rows[q] = i
                out_values[q] = values[p]
                q += 1
    return kept, out_rows, out_values, diagonal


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
        self._sweeps: tuple[np.ndarray, ...] | None = None

    def _factors(self) -> tuple[np.ndarray, ...]:
        """SuperLU's factors for :func:`_lu_sweeps`, taken out on the first solve that sweeps them (copies: 16 bytes a non-zero)."""
        if self._sweeps is None:
            lower, upper = self._lu.L, self._lu.U
            lower_parts = _strict_triangle(lower.indptr, lower.indices, lower.data, True)
            upper_parts = _strict_triangle(upper.indptr, upper.indices, upper.data, False)
            # scipy: Pr A Pc = L U, so L U w = z with z[perm_r[i]] = b[i] and x[i] = w[perm_c[i]]; the ordering
            # of OrderedLU (A[p][:, p] factorised) maps b[p[i]] and x[p[i]] in their place
            rows = np.arange(self._lu.shape[0]) if self._permutation is None else self._permutation
            self._sweeps = (
                *lower_parts[:3], *upper_parts, np.stack((rows, self._lu.perm_r)), np.stack((rows, self._lu.perm_c)),
            )  # fmt: skip
        return self._sweeps

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """``A⁻¹ rhs`` for ``rhs`` of shape (n,) or (n, m); from :data:`COMPILED_SOLVE_COLUMNS` columns by :func:`_lu_sweeps`."""
        if rhs.ndim == 2 and rhs.shape[1] >= COMPILED_SOLVE_COLUMNS:
            out = np.empty(rhs.shape)
            _lu_sweeps(*self._factors(), np.asarray(rhs, dtype=float), out)  # any layout: the sweeps gather its rows
            return out
        if self._permutation is None:
            return self._lu.solve(rhs)
        out = np.empty_like(rhs)
        out[self._permutation] = self._lu.solve(rhs[self._permutation])
        return out
