"""Sparse direct solver backends for the steady state: SuperLU (default) and optional PARDISO."""

from __future__ import annotations

from typing import Literal, Protocol, get_args

import numpy as np
import scipy.sparse as sp

from popbal.checks import require_choice
from popbal.solvers.sparse_lu import OrderedLU

#: ``superlu``: scipy's SuperLU without pivoting (non-negative to round-off, ordering
#: reused between sizes). ``pardiso``: Intel MKL PARDISO through pypardiso, if installed
#: (it pivots and perturbs, so densities far below the peak may come out as −1e-18).
Solver = Literal["superlu", "pardiso"]
SOLVERS: tuple[str, ...] = get_args(Solver)


class Factorizer(Protocol):
    """Factorises sparse matrices; ``factorize(A).solve(b)`` returns ``A⁻¹ b``."""

    last_fill: int

    def factorize(self, matrix: sp.spmatrix): ...


class PardisoLU:
    """PARDISO (pypardiso) factorisation with the same interface as :class:`OrderedLU`."""

    def __init__(self) -> None:
        import pypardiso

        self._solver = pypardiso.PyPardisoSolver()
        self.last_fill = 0

    def factorize(self, matrix: sp.spmatrix) -> _PardisoFactors:
        matrix = sp.csr_matrix(matrix)
        self._solver.factorize(matrix)
        return _PardisoFactors(self._solver, matrix)


class _PardisoFactors:
    def __init__(self, solver, matrix: sp.csr_matrix) -> None:
        self._solver = solver
        self._matrix = matrix

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        return self._solver.solve(self._matrix, rhs)


def pardiso_available() -> bool:
    """Whether pypardiso (and MKL) can be imported."""
    try:
        import pypardiso  # noqa: F401
    except ImportError:
        return False
    return True


def make_factorizer(solver: str = "superlu") -> Factorizer:
    """A fresh factoriser for ``solver`` (see :data:`Solver`)."""
    require_choice("solver", solver, SOLVERS)
    if solver == "pardiso":
        if not pardiso_available():
            raise ValueError("solver 'pardiso' needs pypardiso: pip install pypardiso (or use solver='superlu')")
        return PardisoLU()
    return OrderedLU()
