r"""Restarted GMRES on long vectors with a reused Krylov basis.

The mixture's Newton systems have ``N · n_cells`` unknowns (3 million for 256
classes on the default field), so every pass over the Krylov basis is a pass
over tens of megabytes. This implementation keeps one basis array for all the
solves of a run (no fresh allocation, and so no page faults, per solve),
orthogonalises by modified Gram–Schmidt in place (a dot product and an update
per basis vector, no temporaries) and applies Givens rotations to the small
Hessenberg matrix.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numba
import numpy as np
from scipy.linalg import solve_triangular


@dataclass
class KrylovReport:
    """Iterations of one GMRES solve and whether it reached its tolerance."""

    iterations: int
    converged: bool


@numba.njit(cache=True)
def _orthogonalise(basis: np.ndarray, count: int, w: np.ndarray, h: np.ndarray) -> None:  # pragma: no cover
    """Modified Gram–Schmidt of ``w`` against ``basis[:count]``, in place; coefficients into ``h[:count]``."""
    for i in range(count):
        d = np.dot(basis[i], w)
        h[i] = d
        row = basis[i]
        for t in range(w.size):
            w[t] -= d * row[t]


class KrylovWorkspace:
    """A Krylov basis of ``restart + 1`` vectors of one length, allocated on first use and reused.

    Parameters
    ----------
    restart : int
        Largest number of basis vectors before GMRES restarts.
    """

    def __init__(self, restart: int) -> None:
        self.restart = int(restart)
        self._basis: np.ndarray | None = None

    def basis(self, size: int) -> np.ndarray:
        """The (restart + 1, size) basis array."""
        if self._basis is None or self._basis.shape[1] != size:
            self._basis = np.empty((self.restart + 1, size))
        return self._basis

    @property
    def nbytes(self) -> int:
        """Bytes held by the basis."""
        return 0 if self._basis is None else int(self._basis.nbytes)


def hopeless(cycle_start: float, residual: float, cycle: int, remaining: int, target: float) -> bool:
    """Whether a restarted GMRES that took a residual norm from ``cycle_start`` to ``residual`` in ``cycle``
    iterations would stay above ``target`` after ``remaining`` more at the same rate.

    After a restart GMRES has lost its Krylov basis and converges no faster than in the cycle before, so the
    answer errs towards going on.

    Examples
    --------
    >>> hopeless(1.0, 0.62, 40, 60, 0.1), hopeless(1.1, 0.22, 40, 60, 0.11), hopeless(1.0, 1.0, 40, 60, 0.1)
    (True, False, True)
    """
    if residual >= cycle_start:
        return True
    rate = (residual / cycle_start) ** (1.0 / cycle)
    return residual * rate**remaining > target


def gmres(
    operator: Callable[[np.ndarray], np.ndarray],
    rhs: np.ndarray,
    start: np.ndarray,
    rtol: float,
    max_iterations: int,
    workspace: KrylovWorkspace,
    stop_when_stagnant: bool = False,
) -> tuple[np.ndarray, KrylovReport]:
    """Solve ``operator(y) = rhs`` from ``start`` until ``‖rhs − operator(y)‖ ≤ rtol ‖rhs‖``.

    Parameters
    ----------
    operator : callable
        ``y ↦ A y`` on vectors of the length of ``rhs``.
    rhs, start : ndarray, shape (n,)
    rtol : float
        Relative tolerance on the residual norm.
    max_iterations : int
        Largest number of operator applications in the Arnoldi steps.
    workspace : KrylovWorkspace
    stop_when_stagnant : bool
        Give up at a restart where the last cycle's rate cannot reach the tolerance within ``max_iterations``
        (:func:`hopeless`), for a caller that has a better way on than the remaining iterations (the
        pseudo-time Newton steps cut Δt): where the preconditioner does not fit the operator, GMRES stagnates
        from its first cycle on, and running out the limit only delays the cut.

    Returns
    -------
    y : ndarray, shape (n,)
    report : KrylovReport

    Examples
    --------
    >>> a = np.array([[4.0, 1.0], [2.0, 3.0]])
    >>> y, report = gmres(lambda v: a @ v, np.array([1.0, 2.0]), np.zeros(2), 1e-12, 10, KrylovWorkspace(5))
    >>> bool(np.allclose(a @ y, [1.0, 2.0])), report.converged
    (True, True)
    """
    basis = workspace.basis(rhs.size)
    m = workspace.restart
    target = rtol * float(np.linalg.norm(rhs))
    y = np.array(start, dtype=float)
    iterations, columns, cycle_start = 0, 0, 0.0
    while True:
        residual = rhs - operator(y)
        beta = float(np.linalg.norm(residual))
        if beta <= target or beta == 0.0:
            return y, KrylovReport(iterations, True)
        if iterations >= max_iterations:
            return y, KrylovReport(iterations, False)
        if stop_when_stagnant and columns and hopeless(cycle_start, beta, columns, max_iterations - iterations, target):
            return y, KrylovReport(iterations, False)
        cycle_start = beta
        basis[0] = residual / beta
        hessenberg = np.zeros((m + 1, m))
        cosines, sines = np.zeros(m), np.zeros(m)
        g = np.zeros(m + 1)
        g[0] = beta
        for j in range(m):
            w = basis[j + 1]
            w[:] = operator(basis[j])
            _orthogonalise(basis, j + 1, w, hessenberg[:, j])
            norm = float(np.linalg.norm(w))
            hessenberg[j + 1, j] = norm
            if norm > 0.0:
                w /= norm
            for i in range(j):
                upper, lower = hessenberg[i, j], hessenberg[i + 1, j]
                hessenberg[i, j] = cosines[i] * upper + sines[i] * lower
                hessenberg[i + 1, j] = -sines[i] * upper + cosines[i] * lower
            radius = float(np.hypot(hessenberg[j, j], hessenberg[j + 1, j]))
            cosines[j], sines[j] = hessenberg[j, j] / radius, hessenberg[j + 1, j] / radius
            hessenberg[j, j], hessenberg[j + 1, j] = radius, 0.0
            g[j + 1] = -sines[j] * g[j]
            g[j] *= cosines[j]
            iterations += 1
            columns = j + 1
            if abs(g[j + 1]) <= target or iterations >= max_iterations or norm == 0.0:
                break
        z = solve_triangular(hessenberg[:columns, :columns], g[:columns])
        y += basis[:columns].T @ z
