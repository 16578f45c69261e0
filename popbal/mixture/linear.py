r"""The Newton linear system of the mixture and its solution by preconditioned GMRES.

Each Newton step solves

.. math::
    \Bigl(\frac{V}{\Delta t} + J\Bigr)\,\delta - V\,\delta\lambda = -(r - \lambda V),
    \qquad \sum_i V_i \delta_{k,i} = I_k^{\text{target}} - I_k(\phi),

where ``J = ∂ residual/∂φ`` and ``Δt`` is the time step (transient) or the
pseudo-time step (steady state, ``Δt = ∞`` allowed). The class equations sum to
zero over the cells, so the inventories are imposed as extra equations,
bordered by one multiplier λ_k per class (a uniform source that vanishes in
exact arithmetic and spreads the round-off of that sum evenly over the cells).

``J`` couples the classes only through two scalars per face (the harmonic mean
and the common drift), so it is applied matrix-free in O(N · faces)
(:func:`popbal.mixture.kernels.jacobian_product`). The preconditioner is
block-diagonal over classes: the own-class exponentially fitted M-matrix
(bordered the same way), factorised by sparse LU. Classes of nearly the same
size have nearly the same operator, so the classes within
:data:`popbal.mixture.newton.PRECONDITIONER_WIDTH` in ln s share one factorisation
of their mean operator, applied to all of them in one multi-column solve: the
number of factorisations is bounded by the width of the distribution, not by N.
The groups are factorised and solved side by side on the cores
(:func:`popbal.numerics.solver_threads.map_in_threads`).

The Krylov iteration starts from the preconditioned right-hand side. The
inventory rows are identical in the operator and in the preconditioner, so every
Krylov residual vanishes on them: the inventories are exact after every step,
whatever the GMRES tolerance.
"""

from __future__ import annotations

import time

import numba
import numpy as np
import scipy.sparse as sp

from popbal.mixture.exchange import ExchangeState, MixtureExchange
from popbal.mixture.geometry import MixtureGeometry
from popbal.mixture.krylov import KrylovReport, KrylovWorkspace, gmres
from popbal.numerics.solver_threads import map_in_threads
from popbal.numerics.sparse_lu import OrderedLU

#: GMRES restart length: Newton steps need about 5–25 iterations, and each stored Krylov vector
#: costs N · n_cells doubles.
KRYLOV_RESTART = 40


class ClassMatrices:
    """Sparse own-class operators ``V/Δt + A_k`` on one geometry, sharing one sparsity pattern.

    ``A_k`` is the derivative of class k's residual with respect to its own
    fractions with the harmonic mean and the common drift held fixed: an
    M-matrix whose columns sum to zero.
    """

    def __init__(self, geometry: MixtureGeometry) -> None:
        self.geometry = geometry
        lo, up = geometry.lower, geometry.upper
        cells = np.arange(geometry.n_cells)
        self._rows = np.concatenate((lo, lo, up, up, cells))
        self._cols = np.concatenate((lo, up, lo, up, cells))

    def matrix(self, state: ExchangeState, classes: np.ndarray | slice, inverse_step: float) -> sp.csc_matrix:
        """``V/Δt + A`` as CSC (m²/s), with ``A`` the mean own-class operator of ``classes`` (indices or a slice).

        ``inverse_step = 1/Δt`` (1/s, zero for a steady state).
        """
        g = self.geometry
        a = g.length * state.a[:, classes].mean(axis=1)
        b = g.length * state.b[:, classes].mean(axis=1)
        values = np.concatenate((a, -b, -a, b, inverse_step * g.volume))
        n = g.n_cells
        return sp.csc_matrix((values, (self._rows, self._cols)), shape=(n, n))


class BorderedClassSolver:
    """Solves the bordered own-class system ``A x − V λ = y``, ``Vᵀ x = z`` for x (n,) and λ (scalar).

    ``A = V/Δt + A_k`` is singular for Δt = ∞, the bordered system is not. With
    one cell p set apart and r the others, ``A_rr`` is a non-singular M-matrix for
    every Δt; one LU solve of ``A_rr`` and a 2 × 2 system for ``(λ, x_p)`` solve the
    bordered system exactly.
    """

    def __init__(self, matrix: sp.csc_matrix, volume: np.ndarray, pin: int, lu: OrderedLU) -> None:
        n = matrix.shape[0]
        self.pin = pin
        self.keep = np.concatenate((np.arange(pin), np.arange(pin + 1, n)))
        self.volume_rest = volume[self.keep]
        rows = matrix.tocsr()
        self._pin_row = rows[pin, self.keep].toarray().ravel()
        self._lu = lu.factorize(matrix[self.keep][:, self.keep])
        self._from_volume = self._lu.solve(self.volume_rest)
        self._from_pin = self._lu.solve(matrix[self.keep, pin].toarray().ravel())
        volume_pin = float(volume[pin])
        coupling = np.array(
            [
                [
                    float(self._pin_row @ self._from_volume) - volume_pin,
                    float(rows[pin, pin]) - float(self._pin_row @ self._from_pin),
                ],
                [float(self.volume_rest @ self._from_volume), volume_pin - float(self.volume_rest @ self._from_pin)],
            ]
        )
        self._coupling_inverse = np.linalg.inv(coupling)

    def solve(self, rhs: np.ndarray, inventory: np.ndarray, out: np.ndarray) -> np.ndarray:
        """Write x into ``out`` (m, n) and return λ (m,) for cell right-hand sides ``rhs`` (m, n), one row per class.

        ``inventory`` (m,) are the inventory right-hand sides.
        """
        base = self._lu.solve(rhs[:, self.keep].T)
        multiplier, value = self._coupling_inverse @ np.array(
            [rhs[:, self.pin] - self._pin_row @ base, inventory - self.volume_rest @ base]
        )
        _assemble(base, self._from_volume, self._from_pin, multiplier, value, self.keep, self.pin, out)
        return multiplier


@numba.njit(cache=True, nogil=True)
def _assemble(
    base: np.ndarray,
    from_volume: np.ndarray,
    from_pin: np.ndarray,
    multiplier: np.ndarray,
    value: np.ndarray,
    keep: np.ndarray,
    pin: int,
    out: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """``out[j, keep] = base[:, j] + from_volume λ_j − from_pin x_p,j`` and ``out[j, pin] = x_p,j``, in one pass."""
    for j in range(out.shape[0]):
        for i in range(keep.size):
            out[j, keep[i]] = base[i, j] + from_volume[i] * multiplier[j] - from_pin[i] * value[j]
        out[j, pin] = value[j]


class ClassPreconditioner:
    """Block-diagonal (per class) inverse of the bordered own-class operators of one state.

    The classes of each group share the factorised mean operator of the group.
    It may be reused for later states and other Δt: it only has to be close to
    the Newton operator.

    Parameters
    ----------
    matrices : ClassMatrices
    state : ExchangeState
        State whose own-class operators are factorised (each set apart at the cell where its group is most
        abundant).
    inverse_step : float
        ``1/Δt``, 1/s.
    factorisers : list of OrderedLU
        One per group, reused between factorisations.
    groups : list of slice or ndarray
        The classes of each group (:func:`popbal.mixture.newton.size_groups`).
    """

    def __init__(
        self,
        matrices: ClassMatrices,
        state: ExchangeState,
        inverse_step: float,
        factorisers: list[OrderedLU],
        groups: list[np.ndarray | slice],
    ) -> None:
        volume = matrices.geometry.volume
        self.inverse_step = float(inverse_step)
        self.groups = groups
        #: Wall time (s) spent in :meth:`apply`.
        self.solve_time = 0.0
        #: Unknowns of the average group (cells × classes), which decides whether the groups run in threads.
        self._unknowns = state.phi.size // max(1, len(groups))

        def factorised(task: tuple[np.ndarray | slice, OrderedLU]) -> BorderedClassSolver:
            group, factoriser = task
            matrix = matrices.matrix(state, group, self.inverse_step)
            return BorderedClassSolver(matrix, volume, int(np.argmax(state.phi[group].sum(axis=0))), factoriser)

        self._solvers = map_in_threads(factorised, list(zip(groups, factorisers)), self._unknowns)

    def apply(self, cells: np.ndarray, inventories: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``P⁻¹ (cells, inventories)`` for cells (N, n_cells) and inventories (N,)."""
        start = time.perf_counter()
        out = np.empty_like(cells)
        multipliers = np.empty_like(inventories)

        def solved(task: tuple[np.ndarray | slice, BorderedClassSolver]) -> None:
            group, solver = task
            if isinstance(group, slice):
                multipliers[group] = solver.solve(cells[group], inventories[group], out[group])
            else:
                rows = np.empty((group.size, cells.shape[1]))
                multipliers[group] = solver.solve(cells[group], inventories[group], rows)
                out[group] = rows

        map_in_threads(solved, list(zip(self.groups, self._solvers)), self._unknowns)
        self.solve_time += time.perf_counter() - start
        return out, multipliers


class NewtonSystem:
    r"""Bordered Newton operator of one state, solved by preconditioned GMRES.

    .. math::
        \begin{pmatrix} V/\Delta t + J & -V \ V^{\mathsf T} & 0 \end{pmatrix}
        \begin{pmatrix} \delta \ \delta\lambda \end{pmatrix}
        = -\begin{pmatrix} r - \lambda V \ I(\phi) - I^{\text{target}} \end{pmatrix}

    with one multiplier λ_k (1/s) per class: a uniform source, zero in exact
    arithmetic, that lets the inventories be imposed exactly while the class
    equations (which sum to zero over the cells) absorb their round-off evenly.

    Parameters
    ----------
    exchange : MixtureExchange
    state : ExchangeState
        The linearisation point.
    inverse_step : float
        ``1/Δt``, 1/s (0 for Newton on the steady equations).
    preconditioner : ClassPreconditioner
        Factorised at this or an earlier state, possibly with another Δt.
    workspace : KrylovWorkspace
        Krylov basis shared by the solves of a run.
    """

    def __init__(
        self,
        exchange: MixtureExchange,
        state: ExchangeState,
        inverse_step: float,
        preconditioner: ClassPreconditioner,
        workspace: KrylovWorkspace,
    ) -> None:
        self.exchange = exchange
        self.workspace = workspace
        self.state = state
        self.preconditioner = preconditioner
        self.inverse_step = float(inverse_step)
        self.volume = exchange.geometry.volume
        self.shape = state.phi.shape

    def apply(self, cells: np.ndarray, multipliers: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The bordered operator on ``(δ, δλ)``: cell rows (N, n_cells) and inventory rows (N,)."""
        out = self.exchange.jacobian_product(self.state, cells)
        if self.inverse_step:
            out += self.inverse_step * self.volume * cells
        out -= multipliers[:, None] * self.volume
        return out, cells @ self.volume

    def _split(self, flat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n = self.shape[0] * self.shape[1]
        return flat[:n].reshape(self.shape), flat[n:]

    def solve(
        self, cells: np.ndarray, inventories: np.ndarray, rtol: float, max_iterations: int, stop_when_stagnant: bool = False
    ) -> tuple[np.ndarray, np.ndarray, KrylovReport]:
        """``(δ, δλ)`` for the right-hand sides of the cell rows (N, n_cells) and inventory rows (N,).

        Right-preconditioned GMRES, started from ``y₀ = rhs`` (i.e. ``δ₀ = P⁻¹ rhs``):
        the inventory rows are the same in operator and preconditioner, so every
        Krylov residual vanishes on them and the inventories are met to round-off.
        ``stop_when_stagnant``: see :func:`popbal.mixture.krylov.gmres`.
        """
        precondition = self.preconditioner.apply
        n = cells.size

        def preconditioned(y: np.ndarray) -> np.ndarray:
            out = np.empty_like(y)
            cell_rows, inventory_rows = self.apply(*precondition(*self._split(y)))
            out[:n] = cell_rows.ravel()
            out[n:] = inventory_rows
            return out

        flat = np.concatenate((cells.ravel(), inventories))
        y, report = gmres(preconditioned, flat, flat, rtol, max_iterations, self.workspace, stop_when_stagnant)
        delta, multipliers = precondition(*self._split(y))
        return delta, multipliers, report
