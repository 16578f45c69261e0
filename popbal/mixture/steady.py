"""Direct steady state of a polydisperse mixture by Newton's method."""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from pathlib import Path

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
from popbal.mixture.checkpoint import problem_description, read_checkpoint, write_checkpoint
from popbal.mixture.exchange import Diffusion
from popbal.mixture.newton import NewtonProgress, steady_newton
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
    callback: Callable[[NewtonProgress], None] | None = None,
    checkpoint: str | os.PathLike | None = None,
    resume: bool = False,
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
    callback : callable, optional
        Called with a :class:`~popbal.mixture.newton.NewtonProgress` after every accepted Newton step.
    checkpoint : path-like, optional
        ``.npz`` file that receives the iterate after every accepted step, atomically
        (:mod:`popbal.mixture.checkpoint`).
    resume : bool
        Continue from ``checkpoint`` if it exists (its fractions, multipliers, pseudo-time
        step and inventories); it must have been written for the same problem.

    Returns
    -------
    MixtureState
        ``.phi`` (nx, nz, N), ``.mean_size``, ``.harmonic_mean_size``, ``.inventories``,
        ``.residual``, ``.iterations`` and ``.diagnostics()``.

    Raises
    ------
    popbal.mixture.newton.ConvergenceError
        If the residual does not fall below ``tol``.
    popbal.mixture.checkpoint.CheckpointMismatch
        If ``resume`` finds a checkpoint of another problem.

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
    problem = problem_description("steady", field, classes, params, phi, tol=tol)
    multipliers, resumed_from = None, 0
    if resume and checkpoint is not None and Path(checkpoint).exists():
        stored = read_checkpoint(checkpoint, problem)
        phi, multipliers = stored["phi"], stored["multipliers"]
        newton.inventories = stored["inventories"]
        initial_step, resumed_from = float(stored["dt"]), int(stored["step"])

    def observe(state: NewtonProgress) -> None:
        if checkpoint is not None:
            arrays = {"phi": state.phi, "multipliers": state.multipliers, "inventories": newton.inventories}
            write_checkpoint(checkpoint, problem, {**arrays, "dt": np.array(state.dt), "step": np.array(resumed_from + state.step)})
        if callback is not None:
            callback(state)

    iterate, report = steady_newton(
        newton,
        phi,
        initial_step=initial_step,
        tol=tol,
        max_iterations=max_iterations,
        progress=progress,
        multipliers=multipliers,
        callback=observe,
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
            "resumed_from_step": resumed_from,
            "timings": newton.timings,
            "history": report.history,
        },
    )
