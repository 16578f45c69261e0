r"""Histogram fits of c with costly solves: a scan of c solved from its top down only as far as the fits need.

:func:`popbal.fit_drag_rate` (:class:`~popbal.fitting.search.MisfitSearch`) solves its whole
scan grid before fitting, for all sizes at one τ. When each size has a τ of its own and
converged solves at small c are slow (the density squeezed against a wall) and far from
any fit, the fit here solves each size's grid lazily instead:

- :class:`SteadyProbabilities`: one size's steady cell probabilities as a function of c
  (τ and the closure held), with a fallback for solves that cannot be converged;
- :class:`DescendingScan`: those probabilities on a geometric grid of c, explored from
  its top (weak segregation) down until the KL misfit has risen well past its minimum;
- :func:`refine_c`: the c minimising the summed KL of several scans (sizes) —
  the parabola through the best grid point and its neighbours, then a bounded Brent
  search in log c with new solves (:func:`~popbal.fitting.search.bounded_brent`);
- :func:`bootstrap_c`: a block bootstrap of c over resampled unit histograms
  (:class:`~popbal.dem.unit_histograms.UnitHistograms`), each replicate from the parabola
  on the solved grid, scaled by the refined-to-parabola ratio of the whole data;
- :mod:`popbal.fitting.joint_scan`: c and τ together on a full (τ, c) grid.

All misfits are KL divergences (the multinomial likelihood,
:func:`popbal.fitting.distances.probability_distance`), infinite for a model that could
not be solved.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from popbal.closures import SegregationModel
from popbal.fields.kinematic import KinematicField
from popbal.fitting.distances import density_probabilities, probability_distance
from popbal.fitting.search import bounded_brent, unsolved_as_infinite
from popbal.numerics.stationary import IllConditionedSteadyState
from popbal.solvers.adaptive import AccuracyNotReached
from popbal.solvers.steady import steady_intruder

if TYPE_CHECKING:
    from popbal.dem.unit_histograms import UnitHistograms

#: The scan stops once the misfit is this much above its minimum so far (0.1 per count: far
#: outside any resample's reach), at least :data:`BEYOND` grid points below it.
STOP_RISE = 0.1
BEYOND = 6
#: Tolerance of the refinement in log c.
XATOL = 1e-3
#: The fallback of a converged solve that cannot reach its accuracy: the field's grid, first order.
FIELD_GRID_FALLBACK: dict[str, Any] = {"resolution": "field", "scheme": "exponential_fitting", "estimate_error": False}


def kl_misfit(observed: np.ndarray, model: np.ndarray) -> np.ndarray:
    """KL misfit of model cell probabilities (..., n_active) to observed ones (n_active,); +inf where the model failed."""
    return unsolved_as_infinite(probability_distance(observed, model, "kl", axis=-1))


class SteadyProbabilities:
    """One intruder size's steady cell probabilities over the active cells, as a function of c (1/s).

    Parameters
    ----------
    field : KinematicField
    size_ratio : float
        s/s̄.
    model : SegregationModel
        τ, the closure and the rest of the model; its c is replaced at each call.
    solve_options : dict, optional
        Keyword arguments of :func:`popbal.steady_intruder` (default: converged, ``resolution="auto"``).
    fallback_options : dict, optional
        Keyword arguments of a second solve when the first cannot reach its accuracy
        (:class:`~popbal.solvers.adaptive.AccuracyNotReached`), e.g. :data:`FIELD_GRID_FALLBACK`;
        without, the error propagates.

    Notes
    -----
    A solve that is ill-conditioned (fluxes underflow against a strong drift), fails in the
    linear algebra or gives negative cell probabilities returns NaN: such a c misfits infinitely.
    """

    def __init__(
        self,
        field: KinematicField,
        size_ratio: float,
        model: SegregationModel,
        *,
        solve_options: dict[str, Any] | None = None,
        fallback_options: dict[str, Any] | None = None,
    ) -> None:
        self.field, self.size_ratio, self.model = field, float(size_ratio), model
        self.solve_options = dict(solve_options or {})
        self.fallback_options = None if fallback_options is None else dict(fallback_options)
        #: Solves so far.
        self.solves = 0
        #: c (1/s) of the solves that fell back to ``fallback_options``.
        self.fallback_solves: list[float] = []

    @property
    def n_active(self) -> int:
        """Active cells of the field."""
        return int(self.field.grid.mask.sum())

    def with_tau(self, tau: float) -> SteadyProbabilities:
        """The same solves at another τ (s), with counters of their own."""
        return SteadyProbabilities(
            self.field,
            self.size_ratio,
            replace(self.model, tau=float(tau)),
            solve_options=self.solve_options,
            fallback_options=self.fallback_options,
        )

    def __call__(self, c: float) -> np.ndarray:
        """Cell probabilities (n_active,) at drag rate ``c``, 1/s; NaN where the solve failed."""
        self.solves += 1
        model = replace(self.model, c=float(c))
        try:
            try:
                result = steady_intruder(self.field, self.size_ratio, model=model, **self.solve_options)
            except AccuracyNotReached:
                if self.fallback_options is None:
                    raise
                self.fallback_solves.append(float(c))
                result = steady_intruder(self.field, self.size_ratio, model=model, **self.fallback_options)
        except (IllConditionedSteadyState, np.linalg.LinAlgError, FloatingPointError):
            return np.full(self.n_active, np.nan)
        p = density_probabilities(self.field.grid, result.density_xzs)[:, 0]
        return np.where(p >= 0, p, np.nan)


class DescendingScan:
    """Cell probabilities on a geometric grid of c, solved from the top of the grid down when first needed.

    Parameters
    ----------
    probabilities : callable
        c (1/s) → cell probabilities (n_active,), NaN where unsolved (e.g. :class:`SteadyProbabilities`).
    c_grid : ndarray, shape (n_c,)
        Increasing, geometric grid of c, 1/s.
    """

    def __init__(self, probabilities: Callable[[float], np.ndarray], c_grid: np.ndarray) -> None:
        self.probabilities = probabilities
        self.c_grid = np.asarray(c_grid, dtype=float)
        self.log_c = np.log(self.c_grid)
        #: Grid index → cell probabilities, for the points solved so far.
        self.bank: dict[int, np.ndarray] = {}

    @property
    def lowest(self) -> int:
        """Index of the smallest c solved (the solved points are contiguous up to the top)."""
        return min(self.bank, default=self.c_grid.size)

    def extend_to(self, index: int) -> None:
        """Solve every grid point from ``index`` up."""
        for j in range(self.c_grid.size - 1, max(index, 0) - 1, -1):
            if j not in self.bank:
                self.bank[j] = self.probabilities(self.c_grid[j])

    def explore(self, observed: np.ndarray, *, stop_rise: float = STOP_RISE, beyond: int = BEYOND) -> None:
        """Solve down the grid until the misfit to ``observed`` (n_active,) is ``stop_rise`` above its minimum, ``beyond`` points below."""
        best, best_j = np.inf, self.c_grid.size - 1
        for j in range(self.c_grid.size - 1, -1, -1):
            self.extend_to(j)
            value = float(kl_misfit(observed, self.bank[j]))
            if value < best:
                best, best_j = value, j
            if best_j - j >= beyond and value > best + stop_rise:
                return

    def grid(self, lowest: int) -> tuple[np.ndarray, np.ndarray]:
        """log c and the probabilities (n, n_active) of the grid points from ``lowest`` up (solving those missing)."""
        self.extend_to(lowest)
        return self.log_c[lowest:], np.stack([self.bank[j] for j in range(lowest, self.c_grid.size)])


def parabola_minimum(log_c: np.ndarray, misfit: np.ndarray) -> tuple[float, bool]:
    """c (1/s) at the minimum of the parabola in log c through the best grid point and its neighbours; whether it is at an end.

    At an end of the grid, or next to a failed (non-finite) point, the best grid point's c is
    returned and flagged.
    """
    j = int(np.argmin(misfit))
    if j == 0 or j == misfit.size - 1 or not np.all(np.isfinite(misfit[j - 1 : j + 2])):
        return float(np.exp(log_c[j])), True
    m0, m1, m2 = misfit[j - 1 : j + 2]
    step = log_c[1] - log_c[0]
    curvature = m0 - 2 * m1 + m2
    shift = 0.5 * step * (m0 - m2) / curvature if curvature > 0 else 0.0
    return float(np.exp(log_c[j] + np.clip(shift, -step, step))), False


def _grid_misfit(scans: Sequence[DescendingScan], observed: Sequence[np.ndarray], lowest: int) -> tuple[np.ndarray, np.ndarray]:
    """log c and the summed KL of the scans to the observed probabilities on the grid from ``lowest`` up."""
    total = 0.0
    log_c = scans[0].log_c[lowest:]
    for scan, obs in zip(scans, observed, strict=True):
        log_c, bank = scan.grid(lowest)
        total = total + kl_misfit(obs, bank)
    return log_c, np.asarray(total)


@dataclass(frozen=True)
class DragRateEstimate:
    """The c of :func:`refine_c`.

    Attributes
    ----------
    c : float
        Refined drag rate, 1/s (on a bound: the best grid point's).
    on_bound : bool
        The minimum lies at an end of the solved grid (at its top: no segregation is best).
    parabola_c : float
        The parabola estimate on the grid, 1/s.
    misfit : float
        Summed KL at ``c``.
    """

    c: float
    on_bound: bool
    parabola_c: float
    misfit: float

    def to_dict(self) -> dict[str, Any]:
        """``{"c", "on_bound", "parabola_c", "misfit"}``."""
        return {"c": self.c, "on_bound": self.on_bound, "parabola_c": self.parabola_c, "misfit": self.misfit}


def refine_c(
    scans: Sequence[DescendingScan], observed: Sequence[np.ndarray], *, beyond: int = BEYOND, xatol: float = XATOL
) -> DragRateEstimate:
    """One c minimising the summed KL of the scans (sizes) to their observed probabilities.

    The parabola through the best grid point brackets the minimum (a minimum at the smallest
    c solved first extends every scan ``beyond`` points down); a bounded Brent search in log c
    between the neighbours of the best point then refines it, with new solves.

    Parameters
    ----------
    scans : sequence of DescendingScan
        One per size, on the same c grid.
    observed : sequence of ndarray, each (n_active,)
        The observed cell probabilities of each size.
    beyond : int
        Grid points to extend by when the minimum is at the lowest solved c.
    xatol : float
        Tolerance of the refinement in log c.
    """
    lowest = max(scan.lowest for scan in scans)
    while True:
        log_c, misfit_grid = _grid_misfit(scans, observed, lowest)
        guess, at_end = parabola_minimum(log_c, misfit_grid)
        j = int(np.argmin(misfit_grid))
        if j == 0 and lowest > 0:
            lowest = max(lowest - beyond, 0)
            continue
        break
    if at_end:
        return DragRateEstimate(guess, True, guess, float(misfit_grid[j]))

    def misfit(theta: float) -> float:
        return float(sum(kl_misfit(obs, scan.probabilities(math.exp(theta))) for scan, obs in zip(scans, observed)))

    x, value = bounded_brent(misfit, log_c[j - 1], log_c[j + 1], xatol)
    return DragRateEstimate(float(math.exp(x)), False, guess, value)


@dataclass(frozen=True)
class DragRateInterval:
    """The block bootstrap of :func:`bootstrap_c`.

    Attributes
    ----------
    interval : list of float
        2.5 and 97.5 percentiles of the replicates' c, 1/s.
    bootstrap_scale : float
        Refined over parabola c of the whole data, applied to every replicate.
    bootstrap_at_grid_end : float
        Share of the replicates whose minimum is at an end of the solved grid.
    bootstrap_lowest_c : float
        The smallest c of the solved grid the replicates saw, 1/s.
    """

    interval: list[float]
    bootstrap_scale: float
    bootstrap_at_grid_end: float
    bootstrap_lowest_c: float

    def to_dict(self) -> dict[str, Any]:
        """The attributes, in order."""
        return {
            "interval": self.interval,
            "bootstrap_scale": self.bootstrap_scale,
            "bootstrap_at_grid_end": self.bootstrap_at_grid_end,
            "bootstrap_lowest_c": self.bootstrap_lowest_c,
        }


def bootstrap_c(
    scans: Sequence[DescendingScan],
    units: Sequence[UnitHistograms],
    rng: np.random.Generator,
    n_resamples: int,
    fit: DragRateEstimate,
) -> DragRateInterval:
    """Percentile interval of c over block-bootstrap resamples of the units of every scan's size.

    Each replicate's c is the parabola estimate on the grid solved so far (no new solves),
    scaled by the ratio of the refined to the parabola estimate of the whole data (``fit``):
    the parabola's own bias, up to about 1 %, would otherwise shift intervals as narrow as
    a few per cent.

    Parameters
    ----------
    scans : sequence of DescendingScan
    units : sequence of UnitHistograms
        The unit histograms of each scan's size.
    rng : numpy.random.Generator
        Draws, for every resample, the units of each size in turn (with replacement).
    n_resamples : int
    fit : DragRateEstimate
        :func:`refine_c` of the whole data.
    """
    lowest = max(scan.lowest for scan in scans)
    banks = [scan.grid(lowest) for scan in scans]
    draws = []
    for _ in range(n_resamples):
        misfit = 0.0
        for (_log_c, bank), histograms in zip(banks, units, strict=True):
            n = histograms.n_units
            weights = np.bincount(rng.integers(0, n, n), minlength=n).astype(float)
            misfit = misfit + kl_misfit(histograms.probabilities(weights), bank)
        draws.append(parabola_minimum(banks[0][0], misfit))
    values = np.array(draws)
    scale = fit.c / fit.parabola_c
    return DragRateInterval(
        interval=np.percentile(scale * values[:, 0], [2.5, 97.5]).tolist(),
        bootstrap_scale=scale,
        bootstrap_at_grid_end=float(values[:, 1].mean()),
        bootstrap_lowest_c=float(np.exp(banks[0][0][0])),
    )


# --------------------------------------------------------------------------- the whole fit of histograms
def per_run_c(scans: Sequence[DescendingScan], units: Sequence[UnitHistograms]) -> list[DragRateEstimate]:
    """:func:`refine_c` of run g of every size that has one, together, for g = 0, 1, ... (one size: each of its runs)."""
    n_runs = max(histograms.n_runs for histograms in units)
    fits = []
    for g in range(n_runs):
        chosen = [k for k, histograms in enumerate(units) if g < histograms.n_runs]
        fits.append(refine_c([scans[k] for k in chosen], [units[k].run_probabilities(g) for k in chosen]))
    return fits


@dataclass(frozen=True)
class HistogramDragRate:
    """:func:`histogram_c`: the c of all the data, its bootstrap interval and the c of each run.

    Attributes
    ----------
    estimate : DragRateEstimate
    spread : DragRateInterval
    per_run : list of DragRateEstimate
        :func:`per_run_c`.
    """

    estimate: DragRateEstimate
    spread: DragRateInterval
    per_run: list[DragRateEstimate]

    def to_dict(self) -> dict[str, Any]:
        """The estimate's and the interval's records together (the per-run fits apart, to be labelled)."""
        return self.estimate.to_dict() | self.spread.to_dict()


def histogram_c(
    scans: Sequence[DescendingScan], units: Sequence[UnitHistograms], rng: np.random.Generator, n_resamples: int
) -> HistogramDragRate:
    """One c for the whole histograms of every scan's size, for each run, and its block-bootstrap interval.

    In that order: the per-run fits may extend the solved grids, which the bootstrap then uses.

    Parameters
    ----------
    scans : sequence of DescendingScan
        One per size (explored, :meth:`DescendingScan.explore`).
    units : sequence of UnitHistograms
        The unit histograms of each size.
    rng : numpy.random.Generator
    n_resamples : int
    """
    whole = refine_c(scans, [histograms.probabilities() for histograms in units])
    per_run = per_run_c(scans, units)
    return HistogramDragRate(whole, bootstrap_c(scans, units, rng, n_resamples, whole), per_run)
