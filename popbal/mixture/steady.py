"""Direct steady state of a polydisperse mixture by Newton's method."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from popbal.closures import (
    DEFAULT_CORRELATION_TIME,
    DEFAULT_DRAG_RATE,
    DEFAULT_SEGREGATION,
    Closure,
    HarmonicScaling,
    SegregationClosure,
    StressScaling,
)
from popbal.fields.kinematic import KinematicField
from popbal.mixture.arguments import mixture_parameters, mixture_problem
from popbal.mixture.exchange import Diffusion
from popbal.mixture.newton import steady_newton
from popbal.mixture.results import MixtureState
from popbal.mixture.size_classes import SizeClasses
from popbal.solvers.arguments import require_field

#: Default first pseudo-time step, s: a few bulk turnover times of the default cell.
DEFAULT_INITIAL_STEP = 10.0
#: Default target of the relative residual (net over gross exchange).
DEFAULT_TOLERANCE = 1e-13


def steady_mixture(
    field: KinematicField,
    sizes: SizeClasses | Sequence[float] | np.ndarray,
    fractions: Sequence[float] | np.ndarray | None = None,
    c: float = DEFAULT_DRAG_RATE,
    tau: float = DEFAULT_CORRELATION_TIME,
    diffusion: Diffusion = "class",
    *,
    closure: Closure = "fick",
    scaling: StressScaling = HarmonicScaling(),
    segregation: SegregationClosure = DEFAULT_SEGREGATION,
    tol: float = DEFAULT_TOLERANCE,
    max_iterations: int = 100,
    initial_step: float = DEFAULT_INITIAL_STEP,
    progress: bool = False,
) -> MixtureState:
    """Steady volume fractions φ(x, z, s) of a mixture, from a well-mixed start.

    Solves the pairwise-exchange finite-volume equations of MODEL.md §4
    (:mod:`popbal.mixture.exchange`) by pseudo-transient Newton iteration
    (:mod:`popbal.mixture.newton`), with the class inventories fixed by the bed
    fractions. Every class is conserved, ``Σ_k φ_k = 1`` in every cell and ``φ ≥ 0``.

    Parameters
    ----------
    field : KinematicField
        Bulk kinematics (e.g. :func:`popbal.default_field`).
    sizes : SizeClasses or sequence of float
        Size classes (:func:`popbal.size_classes`), or explicit sizes s_k (> 0, any unit).
    fractions : sequence of float, optional
        Bed-wide volume fractions of explicit sizes (> 0, summing to 1).
    c : float
        Drag rate, 1/s.
    tau : float
        Correlation time of the velocity fluctuations, s.
    diffusion : {"class", "common"}
        ``D_k = f_k τ p_k`` per class, or ``D = τ p_k`` for every class.
    closure : {"fick", "ito"}
        Form of the diffusion term (MODEL.md §3): ``∇·(D_k ∇φ_k)`` or ``∇·∇(D_k φ_k)``.
    scaling : StressScaling
        Kinetic-stress fraction ``f(s, s̄_H)``, e.g. :class:`popbal.closures.PowerLawScaling`.
    segregation : SegregationClosure
        Segregation velocity ``β (1 − f) G`` (:mod:`popbal.closures`); closures whose size factor is
        not ``1 − f`` (``conserves_volume`` False) raise ValueError.
    tol : float
        Target relative residual (net over gross exchange).
    max_iterations : int
        Largest number of Newton steps.
    initial_step : float
        First pseudo-time step, s.
    progress : bool
        Show a tqdm progress bar of the Newton steps.

    Returns
    -------
    MixtureState
        ``.phi`` (nx, nz, N), ``.mean_size``, ``.harmonic_mean_size``, ``.inventories``,
        ``.residual``, ``.iterations`` and ``.diagnostics()``.

    Raises
    ------
    popbal.mixture.newton.ConvergenceError
        If the residual does not fall below ``tol``.

    Examples
    --------
    >>> from popbal import perpetual_avalanche
    >>> from popbal.mixture import steady_mixture
    >>> state = steady_mixture(perpetual_avalanche((31, 6)), [1.0, 2.0], [0.5, 0.5])
    >>> bool(state.sum_error < 1e-12 and state.inventory_error.max() < 1e-12)
    True
    """
    field = require_field(field)
    params = mixture_parameters(c, tau, diffusion, closure, scaling, segregation)
    geometry, classes, phi, newton = mixture_problem(field, sizes, fractions, params)
    iterate, report = steady_newton(
        newton,
        phi,
        initial_step=initial_step,
        tol=tol,
        max_iterations=max_iterations,
        progress=progress,
    )
    return MixtureState(
        field=field,
        classes=classes,
        params=params,
        phi=geometry.to_grid(iterate.phi),
        initial_inventories=newton.inventories,
        residual=report.residual,
        iterations=report.iterations,
        info={
            "method": "pseudo-transient Newton, GMRES with class-block LU preconditioner",
            "rejected_steps": report.rejected,
            "inventory_multipliers": iterate.multipliers.tolist(),
            "krylov_iterations": report.krylov_iterations,
            "factorisations": newton.factorisations,
            "wall_time": report.wall_time,
            "history": report.history,
        },
    )
