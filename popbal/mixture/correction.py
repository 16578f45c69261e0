r"""Second-order steady mixtures that stay non-negative: the capped central correction of the exchange.

The pairwise exchange (:mod:`popbal.mixture.exchange`) fits every class's face
flux exponentially, with drift ``v_k = ū + û_k + W`` and diffusivity ``D_k``: positive,
but first order, and at the cell Péclet numbers of τ = 1 ms its numerical
diffusion dominates. As for the intruder (:mod:`popbal.numerics.corrected`), the
central flux of the same drift and diffusivity is reached by a correction that is
capped and written as non-negative extra coefficients out of the donor cell
(:func:`popbal.operator.correction.capped_donor_rates`):

.. math::
    F_k = (a_k + \alpha_k)\,\phi_{k,L} - (b_k + \beta_k)\,\phi_{k,U},
    \qquad \alpha_k, \beta_k \ge 0 ,

where ``a_k, b_k`` are exponential fitting's at the current W and ``α_k, β_k`` are
computed from a frozen state φ* (with its W*): the capped difference of
:class:`~popbal.operator.schemes.CentralDifferencing` and
:class:`~popbal.operator.schemes.ExponentialFitting` at the drift ``v_k`` of φ*,
as a rate out of the donor cell (:func:`popbal.operator.correction.capped_donor_rates`,
the same definition as the intruder's).
The common drift W of each face is still the root of the balance
``Σ_k F_k = p̄ S_L − q̄ S_U`` (the frozen terms shift it; the root stays unique).
The corrected steady state is the fixed point ``φ = φ*``.

**Newton on the corrected system** (:data:`DEFAULT_ITERATION`). Every Newton step
freezes the correction at the current iterate, so its residual is that of the
corrected scheme itself, and its Jacobian is the linearised corrected scheme: the
exponentially fitted coefficients plus the slopes of the capped correction in the
two cell values (:func:`popbal.operator.correction.capped_correction_slopes`: the
central minus the fitted coefficients where the cap is idle), with the
dependence of the correction on W and μ neglected. GMRES is preconditioned with
the class-block LU of the frozen, non-negative coefficients
(:meth:`popbal.mixture.newton.MixtureNewton.update`), to the loose
:data:`CORRECTED_FORCING`. The iteration starts from the exponentially fitted
state solved to :attr:`CorrectedIteration.start_tolerance`, contracts about
tenfold every 1.5 steps on fine and coarse grids alike (8 steps for 8 classes on
124 × 25, where the Picard iteration below took 174) and stops when the estimated L1 distance of
the iterate from the fixed point is below ``picard_tolerance`` (:func:`newton_distance`); the correction is
then frozen at the last iterate, whose exchange is solved to the residual
tolerance. The distance is the last step's change times ρ/(1 − ρ), with ρ the larger of the
steps' change ratio and their residual ratio: a step that positivity or the pseudo-time step has
shortened changes the state little but leaves the residual where it was, so its ρ stays near 1
(judged by the change ratio alone, 4 classes on 124 × 50 started from the 248 × 100 answer's cell
averages stopped after 2 steps 2.5e-3 from the answer, against a tolerance of 1e-3).
From a rough start the steps are shortened to keep φ ≥ 0 and can
crawl; once they stall (:func:`popbal.mixture.newton.stalled`: the residual not halved in four
steps) or after :data:`CORRECTED_NEWTON_STEPS` the iteration goes on by ``"picard"`` from where it
stands (4 classes on the 248 × 100 grid adapted to the default field: 54 Newton steps and 29 s CPU
with 30 crawling steps, 21 and 11 s with the stall test). The two older iterations are kept
as :attr:`CorrectedIteration.method` for ``validation/mixture_solvers.py``, which
measures them side by side: ``"defect"`` (the same loop with the frozen Jacobian:
one Newton step per Picard step) and ``"picard"`` (each frozen exchange solved to
a steady state, the next correction frozen at the Anderson combination of the
recent states, :class:`popbal.numerics.acceleration.AndersonMixing`). Both
contract only linearly, at the factor of the Picard map (0.3 on the default
field, 0.9–0.99 on coarse grids at τ = 1 ms: the donor rates carry the ratio of
neighbouring values, so information travels about one cell per step where the
correction is large).

**Why the result is a valid mixture.** The answer is always the steady state, to
the residual tolerance, of one frozen exchange: every frozen exchange has
coefficients ``a_k + α_k ≥ 0`` and ``b_k + β_k ≥ 0``, Newton's non-negativity
safeguard keeps ``φ ≥ 0`` at every step (nothing is clipped); each flux moves
class k between two cells (class inventories exact); and W balances the classes
against the bulk flux on every face, so ``Σ_k φ_k = 1`` is kept. At the fixed point
``φ = φ*`` and ``W = W*``: where the cap is idle, the flux is the central one
exactly. A class of vanishing inventory obeys the intruder's corrected scheme.
The reported ``error`` is the estimated L1 distance of the last iterate from the
fixed point (:func:`popbal.numerics.acceleration.fixed_point_distance` of the
steps), which bounds the answer's where the Picard map contracts, not the change
of the last step, which would understate it up to a hundredfold where the
iteration contracts slowly.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from tqdm.auto import tqdm

from popbal.errors import ConvergenceError, InputError
from popbal.mixture.exchange import ExchangeState, MixtureExchange
from popbal.mixture.implicit_euler import steady_or_marched
from popbal.mixture.newton import Iterate, MixtureNewton, NewtonProgress
from popbal.numerics.acceleration import CONTRACTION_WINDOW, AndersonMixing, fixed_point_distance
from popbal.operator.correction import CORRECTION_CAP, capped_correction_slopes, capped_donor_rates
from popbal.operator.schemes import CentralDifferencing, ExponentialFitting, FaceData

#: The corrected iteration stops when the estimated L1 distance of every class density from the fixed point
#: (:func:`popbal.numerics.acceleration.fixed_point_distance`) is below this.
PICARD_TOLERANCE = 1e-4
#: At most this many Picard steps (``"picard"``; the Newton iterations stop at the solve's ``max_iterations``).
MAX_PICARD_STEPS = 400
#: GMRES tolerance of the Newton steps on the corrected system: their Jacobian is approximate (the
#: correction's dependence on W and μ is left out), so they contract only linearly, about tenfold every 1.5
#: steps (to 1e-10 of the fixed point in 14 steps on 124 × 25, 12 on 248 × 50:
#: ``validation/results/mixture_solvers.md``), and a tighter linear solve would buy GMRES iterations only.
CORRECTED_FORCING = 0.1
#: Newton steps on the corrected system (``"newton"``) after which (or once they stall) the iteration goes on by
#: ``"picard"`` from where it stands (``steps`` then counts both). They take 5–8 on the default field and its coarse grid; from a rough
#: start (the exponentially fitted state solved to 1e-4 only, 16 classes on 248 × 50) they are shortened to keep
#: φ ≥ 0 and crawl (then 30 Newton + 4 Picard steps)
#: (``validation/results/mixture_solvers.md``, whose Picard rows also show that the Picard distance estimate
#: can understate the true distance).
CORRECTED_NEWTON_STEPS = 30
#: ``"picard"``: relative residual to which the frozen-coefficient steady states are solved before the last one,
#: at most, and as a fraction of the change of the previous step.
LOOSE_TOLERANCE = 1e-8
INNER_FRACTION = 1e-3
#: Earlier steps combined by ``"picard"``'s Anderson mixing (the intruder's iteration keeps
#: :data:`popbal.numerics.acceleration.ANDERSON_DEPTH`).
PICARD_ANDERSON_DEPTH = 8
#: First pseudo-time step of each warm-started Newton solve, s (cut by four when a step would make φ < 0).
WARM_STEP = 1e6
#: Iterations of :class:`CorrectedIteration`.
CORRECTED_METHODS = ("newton", "defect", "picard")


@dataclass(frozen=True)
class CorrectedIteration:
    """How the corrected steady state is reached from a start.

    Attributes
    ----------
    method : {"newton", "defect", "picard"}
        Newton on the corrected system (the linearised correction in the Jacobian),
        defect correction (the same loop with the frozen Jacobian), or the Picard
        iteration of frozen steady states with Anderson mixing (module docstring).
    start_tolerance : float
        Relative residual to which the exponentially fitted start is solved (≥ the
        solve's residual tolerance; the start only needs to be near the answer).
    coarse_start : bool
        When the error estimate solves the grid twice as coarse, solve it first and
        start from its answer, prolonged (:func:`popbal.mixture.steady.prolonged`),
        instead of from the exponentially fitted state.
    """

    method: str = "newton"
    start_tolerance: float = 1e-6
    coarse_start: bool = False

    def __post_init__(self) -> None:
        if self.method not in CORRECTED_METHODS:
            raise InputError(f"method must be one of {CORRECTED_METHODS}, got {self.method!r}")
        if not self.start_tolerance > 0:
            raise InputError(f"start_tolerance must be > 0, got {self.start_tolerance!r}")


#: The fastest in ``validation/mixture_solvers.py`` (``validation/results/mixture_solvers.md``).
DEFAULT_ITERATION = CorrectedIteration()


def _face_coefficients(exchange: MixtureExchange, phi: np.ndarray, drift: np.ndarray) -> tuple[np.ndarray, ...]:
    """``a_c − a_e``, ``b_c − b_e`` and ``a_e + b_e`` (n_faces, N each, m/s) of fractions φ (N, n_cells) at common
    drifts W (n_faces,, m/s), and φ's face values (exponential fitting ``e``, central differencing ``c``)."""
    g = exchange.geometry
    base, face_d, lower_d, upper_d = exchange.face_transport(phi)
    faces = FaceData(
        drift=base + drift[:, None],
        face_diffusivity=face_d,
        lower_diffusivity=lower_d,
        upper_diffusivity=upper_d,
        spacing=g.spacing[:, None],
        lower_weight=g.lower_weight[:, None],
    )
    closure = exchange.params.closure
    a_e, b_e = ExponentialFitting().coefficients(faces, closure)
    a_c, b_c = CentralDifferencing().coefficients(faces, closure)
    lower, upper = (values.T for values in g.gather(phi))
    return a_c - a_e, b_c - b_e, a_e + b_e, lower, upper


def newton_distance(changes: list[float], residuals: list[float]) -> tuple[float, float]:
    """Contraction factor ρ and estimated L1 distance ``c_n ρ / (1 − ρ)`` from the fixed point of Newton on the corrected system.

    ``changes`` are the steps' changes ``c_1 … c_n`` (:func:`class_change`, dimensionless) and ``residuals`` the
    relative residuals ``r_0 … r_n`` (net over gross exchange, dimensionless) of the start and of every step's
    iterate. ρ is the largest of the ratios ``c_m / c_{m−1}`` (:func:`~popbal.numerics.acceleration.fixed_point_distance`)
    and ``r_m / r_{m−1}`` over the last :data:`~popbal.numerics.acceleration.CONTRACTION_WINDOW` steps. A step
    shortened to a fraction θ of a step that contracts the error by ρ₀ (by positivity, or by a short pseudo-time
    step) changes the state by ``θ (1 − ρ₀) e`` and leaves ``1 − θ (1 − ρ₀)`` of the error e: its residual ratio is
    that factor, and the distance is then estimated right where the change ratio alone would understate it.
    Unknown (inf) with fewer than two steps or ρ ≥ 1.

    Examples
    --------
    A step that contracts the error e = 5e-3 fivefold (ρ₀ = 0.2), then one shortened to θ = 1/8: the second changes
    the state by 1e-4 and leaves 9e-4 of the error, which the residual ratio 0.9 gives back (the change ratio alone,
    0.025, would put the state 2.6e-6 from the fixed point).

    >>> rho, distance = newton_distance([4e-3, 1e-4], [1.0, 0.2, 0.18])
    >>> round(rho, 3), round(distance, 6)
    (0.9, 0.0009)

    Full steps that contract tenfold: both ratios agree.

    >>> rho, distance = newton_distance([1e-2, 1e-3], [1.0, 0.1, 0.01])
    >>> round(rho, 3), round(distance, 6)
    (0.1, 0.000111)
    """
    rho = fixed_point_distance(changes)[0]
    if len(changes) < 2 or len(residuals) != len(changes) + 1:
        return rho, np.inf
    recent = np.array(residuals[-CONTRACTION_WINDOW - 1 :])
    rho = max(rho, float(np.max(recent[1:] / np.maximum(recent[:-1], np.finfo(float).tiny))))
    if rho >= 1.0:
        return rho, np.inf
    return rho, float(changes[-1] * rho / (1.0 - rho))


def exchange_correction(
    exchange: MixtureExchange, state: ExchangeState, cap: float = CORRECTION_CAP
) -> tuple[tuple[np.ndarray, np.ndarray], float]:
    """The frozen correction ``(α, β)`` (n_faces, N each, m/s, ≥ 0) at a state, and the capped fraction.

    The drift of class k on each face is ``base_k + W`` with the state's own
    common drift W and the class diffusivities of its μ; ``α, β`` carry the capped
    difference between the central and the exponentially fitted flux of that drift
    (:func:`popbal.operator.correction.capped_donor_rates`) out of the donor cell.
    """
    forward, backward, saturated = capped_donor_rates(*_face_coefficients(exchange, state.phi, state.drift), cap)
    return (np.ascontiguousarray(forward), np.ascontiguousarray(backward)), saturated


class CorrectedRefresh:
    """Freezes the correction at each Newton iterate (a :class:`popbal.mixture.newton.Refresh`).

    Returns the iterate re-evaluated with the correction frozen at it (whose
    residual is the corrected scheme's) and the state that linearises the
    corrected scheme: the same state with ``a + s_L − α`` and ``b + s_U − β``
    (:func:`popbal.operator.correction.capped_correction_slopes`) for ``linearise``,
    else the frozen state itself. Records the L1 change between frozen states (:attr:`history`) and the relative
    residual of every iterate it returns (:attr:`residuals`), which judge convergence (:func:`newton_distance`).

    Parameters
    ----------
    newton : MixtureNewton
    cap : float
    linearise : bool
        Linearise the correction (Newton) or freeze it (defect correction).
    tolerance : float
        :attr:`converged` once the estimated L1 distance from the fixed point is below this (dimensionless).
    """

    def __init__(self, newton: MixtureNewton, cap: float, linearise: bool, tolerance: float) -> None:
        self.newton, self.cap, self.linearise, self.tolerance = newton, cap, linearise, tolerance
        self.history: list[float] = []
        #: Relative residual (net over gross exchange, dimensionless) of every iterate returned, the start first.
        self.residuals: list[float] = []
        self.capped_fraction = 0.0
        #: The last iterate returned (evaluated with the correction frozen at it).
        self.last: Iterate | None = None
        self._frozen: np.ndarray | None = None

    def __call__(self, iterate: Iterate) -> tuple[Iterate, ExchangeState]:
        exchange = self.newton.exchange
        # the correction at φ with the common drift W of φ under the last correction (at the fixed point they agree)
        phi, drift = iterate.phi, iterate.state.drift
        extra_lower, extra_upper, total, lower, upper = _face_coefficients(exchange, phi, drift)
        forward, backward, self.capped_fraction = capped_donor_rates(extra_lower, extra_upper, total, lower, upper, self.cap)
        exchange.correction = (np.ascontiguousarray(forward), np.ascontiguousarray(backward))
        state = exchange.evaluate(phi, drift)
        if self._frozen is not None:
            volume = exchange.geometry.volume
            self.history.append(class_change(phi, self._frozen, volume, self.newton.inventories))
        self._frozen = phi
        self.last = Iterate(state, iterate.multipliers)
        self.residuals.append(self.last.relative_residual(exchange.geometry.volume))
        if not self.linearise:
            return self.last, state
        slope_lower, slope_upper = capped_correction_slopes(extra_lower, extra_upper, total, lower, upper, self.cap)
        linear = dataclasses.replace(state, a=state.a - forward + slope_lower, b=state.b - backward + slope_upper)
        return self.last, linear

    @property
    def converged(self) -> bool:
        """Whether the last frozen state is within :attr:`tolerance` of the fixed point in L1 (:func:`newton_distance`:
        the last change times ρ/(1 − ρ), ρ the larger of the change and residual ratios, so that a shortened step
        cannot pass for convergence)."""
        return newton_distance(self.history, self.residuals)[1] < self.tolerance

    def contraction(self) -> float:
        """Observed contraction factor ρ of the iteration (:func:`newton_distance`; 1 if not yet observed)."""
        return newton_distance(self.history, self.residuals)[0] if len(self.history) >= 2 else 1.0

    def distance(self) -> float:
        """Estimated L1 distance of the last frozen state from the fixed point (the last change if ρ is unknown)."""
        if not self.history:
            return 0.0
        distance = newton_distance(self.history, self.residuals)[1]
        return distance if np.isfinite(distance) else self.history[-1]


@dataclass
class PicardReport:
    """How the corrected iteration went.

    Attributes
    ----------
    steps : int
        Picard steps (frozen-correction Newton solves), or Newton steps on the corrected system.
    change : float
        Largest L1 change of a class density in the last step (dimensionless).
    contraction : float
        Observed contraction factor of the iteration (:func:`newton_distance` for ``"newton"`` and ``"defect"``,
        :func:`popbal.numerics.acceleration.fixed_point_distance` for ``"picard"``; 1 if not yet observed).
    error : float
        Estimated L1 distance of the answer from the fixed point (inf while ρ ≥ 1 for ``"picard"``).
    capped_fraction : float
        Fraction of face-class pairs where the cap was more than half used, last step.
    method : str
        The iteration that gave the answer (``"newton, then picard"`` after :data:`CORRECTED_NEWTON_STEPS`).
    newton_iterations : int
        Newton steps over all Picard steps.
    krylov_iterations : int
        GMRES iterations over all Picard steps.
    history : list of float
        The change of every step.
    marches : int
        Frozen-correction solves that fell back on a march by implicit steps
        (:func:`popbal.mixture.implicit_euler.steady_or_marched`).
    """

    steps: int = 0
    change: float = np.inf
    contraction: float = 1.0
    error: float = np.inf
    capped_fraction: float = 0.0
    method: str = ""
    newton_iterations: int = 0
    krylov_iterations: int = 0
    history: list[float] = field(default_factory=list)
    marches: int = 0


def class_change(new: np.ndarray, old: np.ndarray, volume: np.ndarray, inventories: np.ndarray) -> float:
    """Largest ``Σ_i V_i |φ_new − φ_old|_k / I_k`` over the classes (dimensionless)."""
    return float(np.max(np.abs(new - old) @ volume / np.maximum(inventories, np.finfo(float).tiny)))


def corrected_newton(
    newton: MixtureNewton,
    iterate: Iterate,
    *,
    residual_tolerance: float,
    max_iterations: int,
    tolerance: float = PICARD_TOLERANCE,
    max_steps: int = MAX_PICARD_STEPS,
    cap: float = CORRECTION_CAP,
    method: str = DEFAULT_ITERATION.method,
    progress: bool = False,
    callback: Callable[[NewtonProgress], None] | None = None,
    contraction_floor: float = 0.0,
) -> tuple[Iterate, PicardReport]:
    """The corrected steady state from a start ``iterate`` (the exponentially fitted state, or near the answer).

    ``residual_tolerance`` and ``max_iterations`` are those of each Newton solve,
    ``tolerance`` the L1 distance from the fixed point at which the iteration
    stops, ``method`` one of :data:`CORRECTED_METHODS`; ``progress`` shows a tqdm
    bar. ``contraction_floor`` is the least contraction factor that ``"picard"``'s distance estimate assumes (for an
    ``iterate`` that an earlier run stopped at: a restarted Anderson mixing first shrinks the fast modes only);
    Newton's estimate takes the residual ratios too and needs none. Leaves the last frozen correction in ``newton.exchange.correction``; the
    returned iterate is the exact (to ``residual_tolerance``) steady state of that exchange.
    """
    if method not in CORRECTED_METHODS:
        raise InputError(f"method must be one of {CORRECTED_METHODS}, got {method!r}")
    report = PicardReport(method=method)

    def solve(start: Iterate, target: float, steps: int = max_iterations, **options) -> Iterate:
        solved, newton_report, march = steady_or_marched(
            newton, start.phi, initial_step=WARM_STEP, restart_step=WARM_STEP, residual_tolerance=target,
            max_iterations=steps, multipliers=start.multipliers, drift=start.state.drift, callback=callback, **options,
        )  # fmt: skip
        report.newton_iterations += newton_report.iterations + (march.iterations if march else 0)
        report.krylov_iterations += newton_report.krylov_iterations
        report.marches += march is not None
        return solved

    if method == "picard":
        return _picard(newton, iterate, solve, report, residual_tolerance, tolerance, max_steps, cap, progress, contraction_floor)
    refresh = CorrectedRefresh(newton, cap, linearise=method == "newton", tolerance=tolerance)
    steps = min(max_iterations, CORRECTED_NEWTON_STEPS) if method == "newton" else max_iterations
    krylov_before = newton.krylov_iterations
    try:
        iterate = solve(
            iterate, residual_tolerance, steps, refresh=refresh, polish=False, progress=progress, forcing=CORRECTED_FORCING,
            stall=method == "newton",
        )  # fmt: skip
    except ConvergenceError:
        if refresh.last is None or method != "newton":
            raise
        report.newton_iterations = report.steps = len(refresh.history)
        report.krylov_iterations += newton.krylov_iterations - krylov_before  # the stalled Newton solve's, which it did not report
        report.method = "newton, then picard"
        return _picard(newton, refresh.last, solve, report, residual_tolerance, tolerance, max_steps, cap, progress, contraction_floor)
    report.steps = report.newton_iterations
    # the answer: the steady state of the correction frozen at the last iterate, to the full tolerance
    frozen = iterate.phi
    iterate = solve(iterate, residual_tolerance)
    volume = newton.exchange.geometry.volume
    report.history = refresh.history
    report.change = refresh.history[-1] if refresh.history else class_change(iterate.phi, frozen, volume, newton.inventories)
    report.contraction = refresh.contraction()
    # the answer G(φ_n) is nearer the fixed point than φ_n where the Picard map G contracts
    report.error = refresh.distance()
    report.capped_fraction = refresh.capped_fraction
    return iterate, report


def _picard(
    newton: MixtureNewton,
    iterate: Iterate,
    solve: Callable[..., Iterate],
    report: PicardReport,
    residual_tolerance: float,
    tolerance: float,
    max_steps: int,
    cap: float,
    progress: bool,
    floor: float = 0.0,
) -> tuple[Iterate, PicardReport]:
    """``"picard"``: frozen-correction steady states, the next correction frozen at their Anderson combination."""
    exchange = newton.exchange
    volume = exchange.geometry.volume
    mixing = AndersonMixing(PICARD_ANDERSON_DEPTH)
    bar = tqdm(total=max_steps, disable=not progress, desc="steady mixture (correction)", unit="step")
    frozen, inner = iterate.state, residual_tolerance
    while report.steps < max_steps:
        exchange.correction, report.capped_fraction = exchange_correction(exchange, frozen, cap)
        # early steps only need to be solved to a fraction of the change they make
        inner = max(residual_tolerance, min(LOOSE_TOLERANCE, INNER_FRACTION * report.change))
        solved = solve(iterate, inner, polish=False)
        if inner > residual_tolerance and np.array_equal(solved.phi, iterate.phi):
            # no Newton step at the loose tolerance: the relative residual sums over the classes, so a class of small
            # inventory can be far from its steady state below it; solve to the full tolerance instead of counting a
            # change of zero (which made the contraction estimate fail, and with Anderson's restarts every other
            # step a no-op: 111 steps for the coarser member of the specification model's dilute 4.9 class)
            solved = solve(iterate, residual_tolerance, polish=False)
        iterate = solved
        report.steps += 1
        residual = iterate.phi - frozen.phi
        report.change = class_change(iterate.phi, frozen.phi, volume, newton.inventories)
        report.history.append(report.change)
        report.contraction, report.error = fixed_point_distance(report.history, floor)
        bar.update(1)
        bar.set_postfix(change=f"{report.change:.1e}", error=f"{report.error:.1e}")
        if report.error < tolerance:
            break
        # the next correction is frozen at the accelerated state (kept positive: it only sets α, β)
        accelerated = np.maximum(mixing.next_input(iterate.phi, residual), np.finfo(float).tiny)
        frozen = exchange.evaluate(accelerated, iterate.state.drift)
    bar.close()
    # the answer is the steady state of the last correction, to the full tolerance and polished
    return solve(iterate, residual_tolerance), report
