r"""Newton's method for the mixture, globalised by pseudo-transient continuation.

The steady state solves ``residual(φ) = 0`` with the class inventories fixed by
the initial composition. From a well-mixed start, each iteration takes one
Newton step of the implicit-Euler equations with pseudo-time step Δt,

.. math::
    \Bigl(\frac{V}{\Delta t} + J\Bigr)\,\delta = -\mathrm{residual}(\phi)

bordered by the inventory constraints (:mod:`popbal.mixture.linear`), and grows
Δt by the square of the ratio of successive residuals (switched evolution
relaxation, :func:`step_growth`), so that the iteration starts as time stepping
and ends as Newton's method (quadratic convergence), followed by a plain
Newton step that takes the residual to round-off. Each linear system is solved
inexactly, to a relative tolerance equal to the relative residual (at most 0.01,
:func:`forcing_term`): tight where Newton converges quadratically, loose while
the pseudo-time step still limits the progress. A step that would make a fraction
negative is shortened to 90 % of the largest admissible step if that is at least
:data:`MIN_STEP_FRACTION`, otherwise Δt is cut (:func:`rejected_step_cut`: by four, or by
64 where the admissible fraction shows Δt is not what limits the step) and the step is retried:
nothing is ever clipped or renormalised. A fraction below :data:`NEGLIGIBLE_FRACTION`
(under the round-off of ``Σ_k φ_k = 1``) does not limit the step: where the step
would make it negative it falls by the implicit (Patankar) form
``φ² / (φ − θδ)`` instead, which changes an inventory by less than that fraction
of a cell's volume, and the next step's inventory constraint takes back. Without
it, a nearly segregated state (fractions of 1e-21 below the interface, updates of
round-off size) cut Δt to zero (:func:`positive_update`).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from tqdm.auto import tqdm

from popbal.errors import ConvergenceError
from popbal.mixture.coupled import COUPLED_UNKNOWNS, CoupledPreconditioner, distance_two_colours
from popbal.mixture.exchange import ExchangeState, MixtureExchange
from popbal.mixture.krylov import KrylovWorkspace
from popbal.mixture.linear import KRYLOV_RESTART, ClassMatrices, ClassPreconditioner, NewtonSystem
from popbal.numerics.sparse_lu import OrderedLU

#: Smallest fraction of a Newton step that is taken instead of shrinking the pseudo-time step.
MIN_STEP_FRACTION = 0.2
#: A fraction below this is negligible: it does not limit a step (:func:`step_fraction`, :func:`positive_update`).
NEGLIGIBLE_FRACTION = 1e-15
#: Pseudo-time steps below this fraction of the first are given up: the iteration cannot go on.
SMALLEST_STEP_RATIO = 1e-12
#: Bounds of the growth factor of the pseudo-time step after a full step that lowered the residual (one that
#: raised it keeps Δt). The floor matters where the residual falls slowly, a nearly segregated column: there
#: ``(r_old/r_new)²`` alone leaves Δt near where rejected steps cut it, and the iteration crawls (0.3 % a step
#: over 100 steps for a 1 : 2 mixture in a 27-cell column at Péclet ≈ 30, which converges in 68 with 1.5).
STEP_GROWTH = (1.5, 10.0)
#: Exponent p of the switched-evolution-relaxation growth ``(r_old/r_new)^p``.
STEP_GROWTH_EXPONENT = 2.0
#: Bounds of the GMRES tolerance, and its ratio to the relative residual.
FORCING = (1e-11, 1e-2)
FORCING_FACTOR = 1.0
#: Pseudo-time steps above this (s) are treated as infinite: pure Newton steps.
INFINITE_STEP = 1e12
#: Newton steps at Δt = ∞ after the tolerance is met, to bring the residual to round-off.
POLISH_STEPS = 1
#: GMRES tolerance of the polishing steps: relative to a residual already near 1e-14, this reaches round-off.
POLISH_RTOL = 1e-4
#: Largest number of GMRES iterations per Newton step.
MAX_KRYLOV_ITERATIONS = 400
#: ... per pseudo-time step of finite Δt: where GMRES needs more, Δt is too long for the preconditioner (the
#: frozen non-negative coefficients stand in for a Jacobian they do not match, e.g. the linearised corrected
#: scheme at large cell Péclet numbers) and the step is retried at :data:`KRYLOV_FAILURE_CUT` times the Δt.
#: On the default field at τ = 1e-12 s (a 1 : 2 mixture) the corrected iteration's first step from Δt = 1e6 s
#: spent 400 GMRES iterations at each of three pseudo-time steps, 5 s of a 12 s solve, before positivity
#: rejected it.
PSEUDO_STEP_KRYLOV_LIMIT = 100
KRYLOV_FAILURE_CUT = 1.0 / 16.0
#: Classes whose sizes span at most this in ln s share one factorised own-class operator in the preconditioner.
PRECONDITIONER_WIDTH = 0.45
#: ``stall`` of :func:`steady_newton`: the iteration has stalled when its residual, over this many accepted steps,
#: has not fallen below this fraction of where it stood (Newton on the corrected system falls tenfold every
#: 1.5 steps where it works; where positivity shortens its steps it crawls, 5 % a step on a 248 × 100 grid).
STALL_STEPS = 4
STALL_REDUCTION = 0.5
#: A freshly factorised class-block preconditioner that leaves GMRES more iterations than this gives way to the
#: coupled one (:mod:`popbal.mixture.coupled`) where the unknowns are few enough; the usual 5–25 stay below it.
COUPLED_TRIGGER = 40
#: ... and where the largest class is more than this many times the smallest: between close sizes the coupling
#: is weak, and the many GMRES iterations of a 1 : 2 mixture at τ = 1e-12 s have another cause (there the coupled
#: preconditioner halved them but doubled the time: 12.6 → 23.4 s on the default field).
COUPLED_SIZE_SPAN = 10.0
#: A reused preconditioner is refactorised once GMRES needs more iterations than this (on the default
#: field, 16 classes: 30 → 166 GMRES iterations and 4.1 s CPU, 10 → 109 and 3.3 s, 0 → 100 and 4.2 s).
REFACTOR_ITERATIONS = 10


class PositivityLimitedSteps(ConvergenceError):
    """:func:`steady_newton` failed because positivity kept its pseudo-time steps short: the step limit was
    reached while the residual still fell and steps had been cut, or every step was cut (stalled). A nearly
    sharp segregation, which a march by implicit time steps can reach
    (:func:`popbal.mixture.implicit_euler.march_towards_steady`)."""


@dataclass
class NewtonReport:
    """How a Newton solve went.

    Attributes
    ----------
    iterations : int
        Accepted Newton steps.
    rejected : int
        Steps retried with a shorter pseudo-time step (they would have made φ < 0, or GMRES did not converge).
    krylov_failures : int
        Of those, the steps whose GMRES did not converge within :data:`PSEUDO_STEP_KRYLOV_LIMIT` iterations.
    residual : float
        Final ``Σ|residual − λV| / Σ gross exchange`` (dimensionless).
    krylov_iterations : int
        GMRES iterations over all steps.
    wall_time : float
        s.
    history : list of dict
        Per accepted step: pseudo-time step ``dt`` (s), ``residual``, ``krylov`` iterations, step ``fraction``.
    """

    iterations: int = 0
    rejected: int = 0
    krylov_failures: int = 0
    residual: float = np.inf
    krylov_iterations: int = 0
    wall_time: float = 0.0
    history: list[dict[str, float]] = field(default_factory=list)


def size_groups(sizes: np.ndarray, width: float) -> list[np.ndarray | slice]:
    """The classes in runs of adjacent sizes, each spanning at most ``width`` in ln s.

    Each run is a slice where its classes are stored contiguously (sorted sizes,
    as continuous distributions give), else an index array.

    Examples
    --------
    >>> size_groups(np.array([1.0, 1.1, 1.2, 4.0]), 0.5)
    [slice(0, 3, None), slice(3, 4, None)]
    >>> size_groups(np.array([1.0, 4.0, 1.1, 1.2]), 0.5)
    [array([0, 2, 3]), slice(1, 2, None)]
    """
    order = np.argsort(sizes)
    log_sizes = np.log(sizes[order])
    groups, start = [], 0
    for i in range(1, sizes.size + 1):
        if i == sizes.size or log_sizes[i] - log_sizes[start] > width:
            run = order[start:i]
            contiguous = bool(np.all(np.diff(run) == 1))
            groups.append(slice(int(run[0]), int(run[-1]) + 1) if contiguous else run)
            start = i
    return groups


class MixtureNewton:
    """Newton steps on one exchange, with the class factorisers reused between steps.

    Parameters
    ----------
    exchange : MixtureExchange
    inventories : ndarray, shape (N,)
        Target class inventories ``Σ_i V_i φ_{k,i}``, m².
    preconditioner_width : float
        Classes whose sizes span at most this in ln s (dimensionless) share one factorised own-class
        operator in the preconditioner (:func:`size_groups`).

    Notes
    -----
    The factorised preconditioner is kept between steps, also when Δt changes,
    until GMRES needs more than :data:`REFACTOR_ITERATIONS` iterations. Classes of
    nearly the same size share a factorisation, so a factorisation costs a few
    GMRES iterations whatever the number of classes, and refactorising as soon as
    the iterations grow pays.
    """

    def __init__(self, exchange: MixtureExchange, inventories: np.ndarray, *, preconditioner_width: float = PRECONDITIONER_WIDTH) -> None:
        self.exchange = exchange
        self.inventories = np.asarray(inventories, dtype=float)
        self._matrices = ClassMatrices(exchange.geometry)
        self.groups = size_groups(1.0 / exchange.inverse_sizes, preconditioner_width)
        self._factorisers = [OrderedLU() for _ in self.groups]
        self._preconditioner: ClassPreconditioner | None = None
        self.workspace = KrylovWorkspace(KRYLOV_RESTART)
        self._timings = {"factorisation": 0.0, "preconditioner_solves": 0.0, "linear_solves": 0.0}
        self._last_iterations = 0
        self.factorisations = 0
        #: Distance-2 colours of the cells once the coupled preconditioner is in use (:mod:`popbal.mixture.coupled`).
        self.coupled_colours: np.ndarray | None = None
        self._class_block_iterations: int | None = None
        self._coupled_checked = False
        #: Whether the last :meth:`update`'s GMRES met its tolerance.
        self.converged = True
        #: GMRES iterations of every :meth:`update` so far, those of failed solves included.
        self.krylov_iterations = 0

    def inventory_excess(self, phi: np.ndarray) -> np.ndarray:
        """``I_k(φ) − I_k^target`` per class, m²."""
        return phi @ self.exchange.geometry.volume - self.inventories

    def negligible_fractions(self, phi: np.ndarray) -> np.ndarray:
        """Per class (N, 1): the fraction below which a cell does not limit a step (:func:`step_fraction`).

        :data:`NEGLIGIBLE_FRACTION`, or where larger the uniform share ``|I_k(φ) − I_k^target| / Σ_i V_i``
        of the inventory repair that the next step makes whatever its Δt. Without it a repair of
        round-off size stalls the iteration: in a column at rest with τ = 1e-6 s (a 1 : 4.9 mixture
        pressed onto the top wall), a fraction of 2e-15 was to fall by 4.6e-13 at every Δt, and Δt
        was cut to 1e-13 s before the solve gave up.
        """
        share = np.abs(self.inventory_excess(phi)) / self.exchange.geometry.volume.sum()
        return np.maximum(NEGLIGIBLE_FRACTION, share)[:, None]

    @property
    def timings(self) -> dict[str, float]:
        """Wall time (s) by part: exchange evaluations, Jacobian products, factorisations, preconditioner
        solves and whole linear solves (GMRES with everything it calls)."""
        solves = self._timings["preconditioner_solves"] + (self._preconditioner.solve_time if self._preconditioner else 0.0)
        return {**self.exchange.timings, **self._timings, "preconditioner_solves": solves}

    def _refactorise(self, state: ExchangeState, inverse_step: float) -> ClassPreconditioner:
        start = time.perf_counter()
        if self._preconditioner is not None:
            self._timings["preconditioner_solves"] += self._preconditioner.solve_time
        if self.coupled_colours is None:
            self._preconditioner = ClassPreconditioner(self._matrices, state, inverse_step, self._factorisers, self.groups)
        else:
            self._preconditioner = CoupledPreconditioner(self.exchange, state, inverse_step, self.coupled_colours)
        self.factorisations += 1
        self._timings["factorisation"] += time.perf_counter() - start
        return self._preconditioner

    def _choose_preconditioner(self, state: ExchangeState, iterations: int) -> None:
        """After a fresh factorisation that left GMRES ``iterations``: where the class blocks left more than
        :data:`COUPLED_TRIGGER` (they miss a strong coupling of the classes), the sizes span more than
        :data:`COUPLED_SIZE_SPAN` and the unknowns are few, factorise
        the whole matrix from the next step on; where the first coupled factorisation does not halve the
        iterations (the coupling was not what they missed), go back to the class blocks for good."""
        if self.coupled_colours is None:
            sizes = 1.0 / self.exchange.inverse_sizes
            wide = sizes.max() > COUPLED_SIZE_SPAN * sizes.min()
            if wide and self._class_block_iterations is None and iterations > COUPLED_TRIGGER and state.phi.size <= COUPLED_UNKNOWNS:
                g = self.exchange.geometry
                self.coupled_colours = distance_two_colours(g.lower, g.upper, g.n_cells)
                self._class_block_iterations = iterations
                self._last_iterations = REFACTOR_ITERATIONS + 1
        elif not self._coupled_checked:
            self._coupled_checked = True
            if 2 * iterations > self._class_block_iterations:
                self.coupled_colours = None
                self._last_iterations = REFACTOR_ITERATIONS + 1

    def _reusable(self) -> ClassPreconditioner | None:
        if self._last_iterations > REFACTOR_ITERATIONS:
            return None
        return self._preconditioner

    def update(
        self,
        state: ExchangeState,
        equations: np.ndarray,
        inverse_step: float,
        rtol: float,
        jacobian: ExchangeState | None = None,
        max_krylov: int = MAX_KRYLOV_ITERATIONS,
        stop_when_stagnant: bool = False,
    ) -> tuple[np.ndarray, np.ndarray, int]:
        """Newton update ``(δ, δλ)`` for the cell equations (N, n_cells, m²/s) and its GMRES iterations.

        ``equations`` are the residuals of the equations being solved, including
        the multiplier term ``−λ V``. The Jacobian products use the coefficients of
        ``jacobian`` (default ``state``; :mod:`popbal.mixture.correction` passes the
        linearised corrected scheme), the preconditioner always those of ``state``
        (non-negative: an M-matrix per class). If a reused preconditioner lets GMRES
        fail within ``max_krylov`` iterations, it is refactorised and the solve repeated;
        :attr:`converged` says whether the last solve met ``rtol``. With ``stop_when_stagnant`` a solve gives up
        as soon as it cannot reach ``rtol`` in ``max_krylov`` iterations (:func:`popbal.mixture.krylov.hopeless`).
        """
        start = time.perf_counter()
        excess = -self.inventory_excess(state.phi)
        linear = state if jacobian is None else jacobian
        reused = self._reusable()
        system = NewtonSystem(self.exchange, linear, inverse_step, reused or self._refactorise(state, inverse_step), self.workspace)
        delta, multipliers, report = system.solve(-equations, excess, rtol, max_krylov, stop_when_stagnant)
        total, fresh = report.iterations, reused is None
        if reused is not None and not report.converged:
            fresh = True
            system = NewtonSystem(self.exchange, linear, inverse_step, self._refactorise(state, inverse_step), self.workspace)
            delta, multipliers, report = system.solve(-equations, excess, rtol, max_krylov, stop_when_stagnant)
            total += report.iterations
        self._last_iterations, self.converged = report.iterations, report.converged
        self.krylov_iterations += total
        if fresh:
            self._choose_preconditioner(state, report.iterations)
        self._timings["linear_solves"] += time.perf_counter() - start
        return delta, multipliers, total


@dataclass(frozen=True, eq=False)
class NewtonProgress:
    """Where a steady Newton iteration stands after an accepted step.

    Attributes
    ----------
    step : int
        Accepted Newton steps so far (this run).
    residual : float
        Relative residual after the step.
    dt : float
        Pseudo-time step of the next step, s (inf for plain Newton).
    krylov : int
        GMRES iterations of the step.
    wall_time : float
        s since the start of this run.
    phi : ndarray, shape (N, n_cells)
        The fractions after the step.
    multipliers : ndarray, shape (N,)
        The inventory multipliers λ, 1/s.
    """

    step: int
    residual: float
    dt: float
    krylov: int
    wall_time: float
    phi: np.ndarray
    multipliers: np.ndarray


@dataclass(eq=False)
class Iterate:
    """A Newton iterate: the exchange of a state φ and the inventory multipliers λ (1/s, shape (N,))."""

    state: ExchangeState
    multipliers: np.ndarray

    @property
    def phi(self) -> np.ndarray:
        """Volume fractions (N, n_cells)."""
        return self.state.phi

    def equations(self, volume: np.ndarray) -> np.ndarray:
        """Steady equations ``residual − λ V`` (N, n_cells), m²/s."""
        return self.state.residual - self.multipliers[:, None] * volume

    def relative_residual(self, volume: np.ndarray) -> float:
        """``Σ|residual − λV| / Σ gross exchange`` (dimensionless)."""
        return float(np.abs(self.equations(volume)).sum() / self.state.gross.sum())

    def stepped(self, exchange: MixtureExchange, delta: np.ndarray, multipliers: np.ndarray, fraction: float) -> Iterate:
        """The iterate after the fraction ``fraction`` of the step ``(δ, δλ)``."""
        state = exchange.evaluate(positive_update(self.phi, delta, fraction), self.state.drift)
        return Iterate(state, self.multipliers + fraction * multipliers)


def step_fraction(phi: np.ndarray, delta: np.ndarray, negligible: float | np.ndarray = NEGLIGIBLE_FRACTION) -> float:
    """Fraction θ of the step δ to take: 1 if ``φ + δ ≥ 0``, else 90 % of the largest admissible θ.

    Fractions below ``negligible`` (a number, or one per class broadcast against ``phi``:
    :meth:`MixtureNewton.negligible_fractions`) do not count (:func:`positive_update` keeps them positive).

    Examples
    --------
    >>> step_fraction(np.array([0.5, 1e-21]), np.array([-1.0, -1e-10]))
    0.45
    """
    falling = (delta < 0) & (phi >= negligible)
    if not np.any(phi[falling] + delta[falling] < 0):
        return 1.0
    return 0.9 * float(np.min(phi[falling] / -delta[falling]))


def positive_update(phi: np.ndarray, delta: np.ndarray, fraction: float) -> np.ndarray:
    """``φ + θδ``, except where that is negative (a negligible fraction, :func:`step_fraction`): there ``φ² / (φ − θδ)``.

    The implicit form of the decrease agrees with ``φ + θδ`` to first order in ``θδ/φ`` and stays ≥ 0.

    Examples
    --------
    >>> positive_update(np.array([0.5, 1e-21, 0.0]), np.array([-0.1, -1e-10, -1e-16]), 1.0)
    array([4.e-01, 1.e-32, 0.e+00])
    """
    new = phi + fraction * delta
    negative = new < 0
    if np.any(negative):
        small, step = phi[negative], fraction * delta[negative]
        new[negative] = small * small / (small - step)
    return new


#: Rejected steps whose admissible fractions differ by less than this ratio (relative) say that Δt is far
#: above the scale that limits the step (:func:`rejected_step_cut`).
INSENSITIVE_FRACTION = 0.1
#: Cut of Δt after such a step (else a quarter).
INSENSITIVE_CUT = 1.0 / 64.0


def rejected_step_cut(fraction: float, previous: float | None = None) -> float:
    """Factor by which Δt is cut after a step whose admissible fraction θ was below :data:`MIN_STEP_FRACTION`.

    A quarter, or :data:`INSENSITIVE_CUT` where θ is within :data:`INSENSITIVE_FRACTION` of the
    ``previous`` rejected step's, at four times the Δt: far above the scale of the obstacle θ
    hardly depends on Δt, and cutting by four at a time spends one full linear solve per factor
    of four. Measured with the cut fixed at a quarter: on the default field at τ = 1e-12 s (a
    1 : 2 mixture) the corrected iteration's first step from Δt = 1e6 s had θ = 0.0014 at every
    Δt down to 244 s (nine rejected steps, seven of 400 GMRES iterations each: 16 s of a 21 s
    solve); with a size ratio of 1e6 on a 126 × 108 grid, θ = 0.114–0.121 from 1e6 s down to
    61 s (nine rejected steps of about 120 GMRES iterations). A cut scaled by θ itself (``4θ``)
    went too far: in the DEM campaign's mixture column (buoyancy plus kinetic stress) Δt then
    stayed small and 100 steps did not reach the steady state that 74 reach with a quarter.

    Examples
    --------
    >>> rejected_step_cut(0.0014), rejected_step_cut(0.114, 0.113), rejected_step_cut(0.05, 0.15)
    (0.25, 0.015625, 0.25)
    """
    if previous is not None and abs(fraction / previous - 1.0) < INSENSITIVE_FRACTION:
        return INSENSITIVE_CUT
    return 0.25


def forcing_term(residual: float) -> float:
    """GMRES tolerance of a Newton step: loose far from the solution, tight near it."""
    return float(min(FORCING[1], max(FORCING[0], FORCING_FACTOR * residual)))


def step_growth(residual: float, new_residual: float) -> float:
    """Factor by which a full step grows the pseudo-time step: ``(r_old/r_new)^p`` clipped to :data:`STEP_GROWTH`
    where the residual fell, else 1.

    Examples
    --------
    >>> step_growth(1e-2, 1e-3), step_growth(1e-2, 0.99e-2), step_growth(1e-2, 2e-2)
    (10.0, 1.5, 1.0)
    """
    if new_residual >= residual:
        return 1.0
    ratio = residual / new_residual if new_residual > 0 else np.inf
    return float(np.clip(ratio**STEP_GROWTH_EXPONENT, *STEP_GROWTH))


def stalled(residuals: list[float]) -> bool:
    """Whether the last :data:`STALL_STEPS` steps of a residual history left it above :data:`STALL_REDUCTION` of where it was.

    Examples
    --------
    >>> stalled([1e-4, 9e-5, 8e-5, 7e-5, 6e-5]), stalled([1e-4, 1e-5, 1e-6, 1e-7, 1e-8]), stalled([1e-4, 9e-5])
    (True, False, False)
    """
    if len(residuals) <= STALL_STEPS:
        return False
    return residuals[-1] > STALL_REDUCTION * residuals[-1 - STALL_STEPS]


def _crawl_advice(report: NewtonReport) -> str:
    """What to do after the step limit, where the residual was still falling while positivity shortened the steps.

    Examples
    --------
    >>> report = NewtonReport(iterations=4, rejected=3, history=[{"residual": r} for r in (1e-2, 5e-3, 2e-3, 1e-3)])
    >>> _crawl_advice(report).startswith(": the residual was still falling (10× over the last 4 steps, 3 retried")
    True
    """
    residuals = [entry["residual"] for entry in report.history]
    if len(residuals) < 2 or residuals[-1] >= residuals[0]:
        return ""
    return (
        f": the residual was still falling ({residuals[0] / residuals[-1]:.2g}× over the last {len(residuals)} steps, "
        f"{report.rejected} retried with a shorter pseudo-time step to keep φ ≥ 0). A nearly sharp segregation (a small "
        "τ or a strong drift: a large Péclet number) is reached by many short pseudo-time steps; pass a larger "
        "max_iterations to let it go on"
    )


def _polish(
    newton: MixtureNewton,
    iterate: Iterate,
    residual: float,
    report: NewtonReport,
    notify: Callable[[Iterate, float, float, int], None],
) -> tuple[Iterate, float]:
    """Up to :data:`POLISH_STEPS` plain Newton steps, while they stay non-negative and reduce the residual.

    Near round-off the residual no longer measures the error in the direction
    ``Σ_k φ_k`` (a slowly mixing bulk tracer), so the iteration is carried one
    quadratic step past the tolerance (on the default field with 16 classes it
    takes max |Σφ − 1| from 1e-13 to 8e-15 and changes φ by 4e-12).
    """
    volume = newton.exchange.geometry.volume
    for _ in range(POLISH_STEPS):
        delta, multipliers, krylov = newton.update(iterate.state, iterate.equations(volume), 0.0, POLISH_RTOL)
        report.krylov_iterations += krylov
        if step_fraction(iterate.phi, delta, newton.negligible_fractions(iterate.phi)) < 1.0:
            break
        polished = iterate.stepped(newton.exchange, delta, multipliers, 1.0)
        polished_residual = polished.relative_residual(volume)
        if polished_residual > 2.0 * residual:
            break
        report.iterations += 1
        report.history.append({"dt": np.inf, "residual": polished_residual, "krylov": krylov, "fraction": 1.0})
        improvement = polished_residual / residual if residual > 0 else 1.0
        iterate, residual = polished, polished_residual
        notify(iterate, residual, np.inf, krylov)
        if improvement > 0.5:
            break
    return iterate, residual


class Refresh(Protocol):
    """A scheme that follows the iterate (:func:`popbal.mixture.correction.corrected_newton`'s correction).

    Called with an iterate evaluated under the current scheme, it updates the scheme
    at the iterate and returns the iterate evaluated under it and the state whose
    coefficients linearise it; ``converged`` says when the scheme has settled enough
    for the iteration to stop before the residual tolerance. It must not be judged by the
    steps' changes alone: a step shortened by positivity or by the pseudo-time step changes
    the state little without nearing the answer (the corrected scheme's test also takes the
    residual ratio, :func:`popbal.mixture.correction.newton_distance`).
    """

    converged: bool

    def __call__(self, iterate: Iterate) -> tuple[Iterate, ExchangeState]: ...


def steady_newton(
    newton: MixtureNewton,
    phi: np.ndarray,
    *,
    initial_step: float,
    residual_tolerance: float,
    max_iterations: int,
    progress: bool = False,
    multipliers: np.ndarray | None = None,
    callback: Callable[[NewtonProgress], None] | None = None,
    refresh: Refresh | None = None,
    forcing: float | None = None,
    polish: bool = True,
    drift: np.ndarray | None = None,
    stall: bool = False,
) -> tuple[Iterate, NewtonReport]:
    """Pseudo-transient Newton iteration from ``phi`` (N, n_cells) to the steady state.

    ``multipliers`` (N,) continue the inventory multipliers of an earlier run
    (zero by default) and ``drift`` (n_faces,, m/s) its common drifts (a first guess
    of the face balance); ``callback`` is called after every accepted step.
    ``refresh`` makes the scheme follow the iterate (:class:`Refresh`): it is applied
    to the start and to every accepted step, the residual is that of the refreshed
    scheme, and the iteration also stops when ``refresh.converged``. ``forcing`` is
    the GMRES tolerance of every step (default :func:`forcing_term` of the residual).
    With ``polish``, plain Newton steps of the last scheme follow (:func:`_polish`). With ``stall``, the
    iteration gives up as soon as it stalls (:func:`stalled`), for a caller that has a better way on.

    Returns
    -------
    iterate : Iterate
        The steady state, its exchange and inventory multipliers.
    report : NewtonReport

    Raises
    ------
    ConvergenceError
        If ``residual_tolerance`` is not reached in ``max_iterations`` steps, or, with ``stall``, once the
        iteration stalls.
    """
    exchange = newton.exchange
    volume = exchange.geometry.volume
    report = NewtonReport()
    start = time.perf_counter()
    start_multipliers = np.zeros(exchange.n_classes) if multipliers is None else np.asarray(multipliers, dtype=float)
    iterate = Iterate(exchange.evaluate(phi, drift), start_multipliers)
    iterate, jacobian = refresh(iterate) if refresh is not None else (iterate, iterate.state)
    residual = iterate.relative_residual(volume)
    step = float(initial_step)
    rejected_fraction: float | None = None
    bar = tqdm(total=max_iterations, disable=not progress, desc="steady mixture (Newton)", unit="step")

    def notify(current: Iterate, current_residual: float, dt: float, krylov: int) -> None:
        if callback is not None:
            wall = time.perf_counter() - start
            callback(NewtonProgress(report.iterations, current_residual, dt, krylov, wall, current.phi, current.multipliers))

    try:
        while residual > residual_tolerance and not (refresh is not None and refresh.converged):
            if report.iterations >= max_iterations:
                advice = _crawl_advice(report)
                raise (PositivityLimitedSteps if advice and report.rejected else ConvergenceError)(
                    f"the steady mixture did not converge in {max_iterations} Newton steps "
                    f"(relative residual {residual:.2e} > {residual_tolerance:.0e}){advice}"
                )
            inverse_step = 0.0 if step > INFINITE_STEP else 1.0 / step
            equations = iterate.equations(volume)
            rtol = forcing_term(residual) if forcing is None else forcing
            limit = MAX_KRYLOV_ITERATIONS if inverse_step == 0.0 else PSEUDO_STEP_KRYLOV_LIMIT
            # Where the scheme follows the iterate (the corrected iteration), GMRES at finite Δt gives up at a restart
            # once its rate cannot reach rtol within the limit (popbal.mixture.krylov.hopeless): the corrected
            # iteration's first step from Δt = 1e6 s stagnates at each Δt it cuts through (the τ = 1e-12 s mixtures
            # of validation/results/adaptive_limits.md). Not for a fixed scheme: in a nearly sharp column (1 : 4.9
            # at τ = 1e-6 s, tests/test_mixture_sharp_segregation.py) the path giving up took there left Σφ = 1
            # only to 4e-11.
            stagnant = inverse_step > 0.0 and refresh is not None
            delta, multipliers, krylov = newton.update(iterate.state, equations, inverse_step, rtol, jacobian, limit, stagnant)
            report.krylov_iterations += krylov
            if not newton.converged and inverse_step > 0.0:
                step *= KRYLOV_FAILURE_CUT
                rejected_fraction = None
                report.rejected += 1
                report.krylov_failures += 1
                if step < SMALLEST_STEP_RATIO * initial_step:
                    raise ConvergenceError(
                        f"the steady mixture iteration stalled: GMRES did not converge in {limit} iterations at any "
                        f"pseudo-time step down to {step:.1e} s (relative residual {residual:.2e})"
                    )
                continue
            fraction = step_fraction(iterate.phi, delta, newton.negligible_fractions(iterate.phi))
            if fraction < MIN_STEP_FRACTION:
                step *= rejected_step_cut(fraction, rejected_fraction)
                rejected_fraction = fraction
                report.rejected += 1
                if report.rejected > max_iterations:
                    raise PositivityLimitedSteps(f"the steady mixture iteration stalled: {report.rejected} steps would have made φ < 0")
                if step < SMALLEST_STEP_RATIO * initial_step:
                    raise PositivityLimitedSteps(
                        f"the steady mixture iteration stalled: every step would have made φ < 0 down to a pseudo-time "
                        f"step of {step:.1e} s (relative residual {residual:.2e}); the drift is too steep for this grid: "
                        "try a finer grid or resolution='auto'"
                    )
                continue
            rejected_fraction = None
            new = iterate.stepped(exchange, delta, multipliers, fraction)
            new, jacobian = refresh(new) if refresh is not None else (new, new.state)
            new_residual = new.relative_residual(volume)
            report.iterations += 1
            report.history.append({"dt": step, "residual": new_residual, "krylov": krylov, "fraction": fraction})
            step *= step_growth(residual, new_residual) if fraction == 1.0 else 1.0
            iterate, residual = new, new_residual
            bar.update(1)
            bar.set_postfix(residual=f"{residual:.1e}", dt=f"{step:.1e}s")
            notify(iterate, residual, step, krylov)
            if stall and stalled([entry["residual"] for entry in report.history]):
                raise ConvergenceError(
                    f"the steady mixture iteration stalled: relative residual {residual:.2e} after {report.iterations} "
                    f"Newton steps, not below {STALL_REDUCTION:g} of where it stood {STALL_STEPS} steps before"
                )
        if polish:
            iterate, residual = _polish(newton, iterate, residual, report, notify)
    finally:
        bar.close()
    report.residual = residual
    report.wall_time = time.perf_counter() - start
    return iterate, report
