"""Direct sparse steady state of the intruder equation."""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np
import scipy.sparse as sp

from popbal.closures import DEFAULT_CORRELATION_TIME, DEFAULT_DRAG_RATE, Closure, StressScaling
from popbal.fields.kinematic import KinematicField
from popbal.operator.transport import IntruderTransport
from popbal.solvers.arguments import require_field, segregation_parameters, size_ratio_array
from popbal.solvers.backends import Factorizer, Solver, choose_solver, make_factorizer
from popbal.solvers.multilevel import multilevel_stationary_distribution
from popbal.solvers.results import IntruderDensity


#: Negative probabilities beyond this fraction of the peak are not round-off.
NEGATIVE_TOLERANCE = 1e-12

_STRONG_DRIFT = (
    "the cell Péclet number |û| h / D is so large that the exponentially fitted fluxes against the drift "
    "underflow; raise tau, raise c (a weaker drift), or refine the grid"
)


class IllConditionedSteadyState(ValueError):
    """The steady system cannot be solved accurately: the drift overwhelms the diffusion."""


def relative_residual(generator: sp.spmatrix, mass: np.ndarray) -> float:
    """``Σ|Q m| / Σ(|Q| m)``: net probability imbalance over gross exchange (dimensionless)."""
    gross = float(np.sum(abs(generator) @ mass))
    return float(np.sum(np.abs(generator @ mass))) / gross if gross > 0 else 0.0


def stationary_distribution(generator: sp.csc_matrix, lu: Factorizer | None = None, pin: int = 0) -> np.ndarray:
    """Probabilities ``m ≥ 0`` with ``Q m = 0`` and ``Σ m = 1``, by sparse LU.

    Row and column ``pin`` are removed and ``m_pin = 1`` is imposed; the reduced
    matrix is a non-singular M-matrix for an irreducible generator, so the
    solve needs no pivoting. The result is then normalised. When the pinned cell
    holds very little probability (1e-18 of the peak, say), round-off can leave
    cells at about −1e-16 of the peak; the system is then solved once more with
    the pin on the most probable cell, which removes them.

    Parameters
    ----------
    generator : csc_matrix, shape (n, n)
        Columns sum to zero, off-diagonal entries ≥ 0.
    lu : Factorizer, optional
        Factoriser reused across matrices with the same sparsity pattern (SuperLU by default).
    pin : int
        Cell whose equation is first replaced by the normalisation.
    """
    lu = lu or make_factorizer()
    mass = _pinned_solution(generator, lu, pin)
    if mass.min() < 0:
        mass = _pinned_solution(generator, lu, int(np.argmax(mass)))
    if mass.min() < -NEGATIVE_TOLERANCE * mass.max():
        raise IllConditionedSteadyState(
            f"the steady solve lost accuracy: probabilities down to {mass.min() / mass.max():.2g} of the peak "
            f"remain negative; {_STRONG_DRIFT}"
        )
    return mass


def _pinned_solution(generator: sp.csc_matrix, lu: Factorizer, pin: int) -> np.ndarray:
    n = generator.shape[0]
    if n == 1:
        return np.ones(1)
    keep = np.concatenate((np.arange(pin), np.arange(pin + 1, n)))
    reduced = generator[keep][:, keep]
    rhs = -generator[keep, pin].toarray().ravel()
    try:
        solution = lu.factorize(reduced).solve(rhs)
    except RuntimeError as error:  # SuperLU: "Factor is exactly singular"
        traps = int(np.sum(generator.diagonal() == 0))
        raise IllConditionedSteadyState(
            f"the steady system is singular ({error}): {traps} cells have no outflow at all, because {_STRONG_DRIFT}"
        ) from error
    mass = np.empty(n)
    mass[keep] = solution
    mass[pin] = 1.0
    if not np.all(np.isfinite(mass)):
        raise IllConditionedSteadyState(
            f"the steady solve overflowed: the density spans more than the float64 range; {_STRONG_DRIFT}"
        )
    return mass / mass.sum()


def steady_intruder(
    field: KinematicField,
    size_ratio: float | Sequence[float],
    c: float = DEFAULT_DRAG_RATE,
    tau: float = DEFAULT_CORRELATION_TIME,
    closure: Closure = "fick",
    *,
    scaling: StressScaling | None = None,
    solver: Solver = "auto",
) -> IntruderDensity:
    """Steady position density of a single intruder, by a direct sparse solve.

    Solves ``Q m = 0`` with ``Σ m = 1`` for the probabilities ``m = P V`` of the
    finite-volume generator (Scharfetter–Gummel fluxes, zero-flux walls).

    Parameters
    ----------
    field : KinematicField
        Bulk kinematics (e.g. :func:`popbal.default_field`).
    size_ratio : float or sequence of float
        Intruder size s/s̄ (> 0). A sequence gives a (nx, nz, ns) density.
    c : float
        Drag rate, 1/s (the paper's 22 Hz).
    tau : float
        Correlation time of velocity fluctuations, s.
    closure : {"fick", "ito"}
        Diffusion closure (MODEL.md §3).
    scaling : StressScaling, optional
        Kinetic-stress fraction f(s, s̄_H); the paper's s̄_H/s by default.
    solver : {"auto", "superlu", "pardiso", "iterative"}
        ``superlu``: direct sparse LU (non-negative results). ``pardiso``: the optional
        pypardiso package. ``iterative``: aggregation cascade with ILU-GMRES, for grids
        whose LU does not fit in memory. ``auto``: SuperLU unless its estimated memory
        exceeds half the available memory.

    Returns
    -------
    IntruderDensity
        ``.density`` in 1/m² with ``∫ density dA = 1``; ``.residual`` per size.

    Examples
    --------
    >>> import popbal
    >>> result = popbal.steady_intruder(popbal.perpetual_avalanche((62, 12)), 3.4)
    >>> round(float(result.total_probability()[0]), 12)
    1.0
    """
    field = require_field(field)
    ratios, scalar = size_ratio_array(size_ratio)
    params = segregation_parameters(c, tau, closure, scaling)
    transport = IntruderTransport(field)
    area = field.grid.cell_area.ravel()[transport.active]
    solver = choose_solver(solver, int(transport.active.size))
    lu = make_factorizer(solver) if solver != "iterative" else None
    info: dict = {"method": solver}
    density = np.zeros(field.shape + (ratios.size,))
    residual = np.zeros(ratios.size)
    elapsed = np.zeros(ratios.size)
    for k, ratio in enumerate(ratios):
        start = time.perf_counter()
        generator = transport.generator(ratio, params)
        if lu is None:
            mass, levels = multilevel_stationary_distribution(generator, field.grid)
            info.setdefault("levels", []).append(levels)
        else:
            mass = stationary_distribution(generator, lu)
        elapsed[k] = time.perf_counter() - start
        residual[k] = relative_residual(generator, mass)
        layer = np.zeros(field.grid.mask.size)
        layer[transport.active] = mass / area
        density[..., k] = layer.reshape(field.shape)
    return IntruderDensity(field, ratios, params, density, residual, elapsed, info, scalar)
