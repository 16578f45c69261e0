"""Bracketed search of the misfit minimum in (log c, log τ), over a scan grid computed once."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import replace

import numpy as np
from scipy.optimize import minimize, minimize_scalar
from tqdm import tqdm

from popbal.closures import SegregationModel
from popbal.fields.kinematic import KinematicField
from popbal.fitting.distances import Distance, density_probabilities, probability_distance
from popbal.numerics.stationary import IllConditionedSteadyState
from popbal.solvers.adaptive import AccuracyNotReached
from popbal.solvers.steady import steady_intruder

#: The misfit the refinement sees for a model that could not be solved (distances are at most ~1e3).
UNRESOLVED_MISFIT = 1e12


class MisfitSearch:
    """The model, its probabilities on the scan grid, and the bracketed search of a misfit minimum.

    Parameters
    ----------
    field : KinematicField
    ratios : ndarray, shape (ns,)
        Intruder sizes s/s̄.
    base_model : SegregationModel
        The model whose c and τ are searched; the rest of it is held.
    distance : {"kl", "l1", "hellinger"}
    log_c : ndarray, shape (n_c,)
        Evenly spaced scan grid of log c (c in 1/s); its ends bound the search.
    log_tau : ndarray, shape (n_tau,)
        Evenly spaced scan grid of log τ (τ in s); a single value holds τ fixed.
    xatol : float
        Tolerance of the refinement in log c and log τ.
    progress : bool
        Show a progress bar of the scan.
    solve_options : dict, optional
        Keyword arguments of :func:`popbal.steady_intruder` for every model density
        (``resolution``, ``accuracy``, ``scheme``, ...).
    """

    def __init__(
        self,
        field: KinematicField,
        ratios: np.ndarray,
        base_model: SegregationModel,
        distance: Distance,
        log_c: np.ndarray,
        log_tau: np.ndarray,
        xatol: float,
        progress: bool,
        solve_options: dict | None = None,
    ) -> None:
        self.field, self.ratios, self.base_model, self.distance, self.xatol = field, ratios, base_model, distance, xatol
        self.solve_options = dict(solve_options or {})
        self.log_c, self.log_tau = log_c, log_tau
        self.fit_tau = log_tau.size > 1
        self.lower, self.upper = np.array([log_c[0], log_tau[0]]), np.array([log_c[-1], log_tau[-1]])
        self.step = np.array([log_c[1] - log_c[0], log_tau[1] - log_tau[0] if self.fit_tau else 0.0])
        self.solves = 0
        #: Points whose model could not be solved, ``{"c", "tau", "reason"}``: they misfit infinitely.
        self.unresolved: list[dict[str, float | str]] = []
        points = [(a, b) for a in log_c for b in log_tau]
        models = [self.model(np.array(point)) for point in tqdm(points, desc="scan", disable=not progress)]
        self.bank = np.reshape(models, (log_c.size, log_tau.size) + models[0].shape)

    def model(self, theta: np.ndarray) -> np.ndarray:
        """Model cell probabilities (n_active, ns) at ``theta = (log c, log τ)``.

        NaN where the steady system cannot be solved accurately (a drift so strong
        against the diffusion that fluxes underflow) or not to the requested accuracy
        (:class:`~popbal.solvers.adaptive.AccuracyNotReached`): such a point misfits
        infinitely, and is recorded in :attr:`unresolved`, so one hard point never ends a fit.
        """
        self.solves += 1
        c, tau = (float(value) for value in np.exp(theta))
        try:
            result = steady_intruder(self.field, self.ratios, model=replace(self.base_model, c=c, tau=tau), **self.solve_options)
        except (IllConditionedSteadyState, AccuracyNotReached) as error:
            self.unresolved.append({"c": c, "tau": tau, "reason": f"{type(error).__name__}: {str(error).split('. Where')[0]}"})
            return np.full((int(self.field.grid.mask.sum()), self.ratios.size), np.nan)
        return density_probabilities(self.field.grid, result.density_xzs)

    def misfit(self, observed: np.ndarray, theta: np.ndarray) -> float:
        """Total misfit (summed over sizes) of the model at ``theta`` to ``observed`` (n_active, ns).

        An unresolved model's infinite misfit is returned as :data:`UNRESOLVED_MISFIT`, a finite
        value above any real one, so that the refinement's interpolation stays finite.
        """
        distances = unsolved_as_infinite(probability_distance(observed, self.model(theta), self.distance))
        return min(float(distances.sum()), UNRESOLVED_MISFIT)

    def grid_misfit(self, observed: np.ndarray) -> np.ndarray:
        """Distance per size on the scan grid, shape (n_c, n_tau, ns)."""
        return unsolved_as_infinite(probability_distance(observed, self.bank, self.distance, axis=2))

    def fit(self, observed: np.ndarray) -> np.ndarray:
        """``(log c, log τ)`` of the minimum misfit to ``observed`` (n_active, ns).

        Starts from the best scan point and refines within one scan step of it;
        while the refined point lands on an edge of that box that is not a
        bound, the box is re-centred there and the refinement repeated (c and τ
        trade off, so the scan's best τ need not bracket the optimum).
        """
        total = self.grid_misfit(observed).sum(axis=2)
        best = np.unravel_index(np.argmin(total), total.shape)
        theta, value = np.array([self.log_c[best[0]], self.log_tau[best[1]]]), float(total[best])
        for _ in range(self.log_c.size + self.log_tau.size):
            low, high = np.maximum(theta - self.step, self.lower), np.minimum(theta + self.step, self.upper)
            refined, refined_value = self._refine(observed, theta, low, high)
            if refined_value > value:
                break
            theta, value = refined, refined_value
            at_low = (theta - low < 2 * self.xatol) & (low > self.lower)
            at_high = (high - theta < 2 * self.xatol) & (high < self.upper)
            if not np.any(at_low | at_high):
                break
        return theta

    def on_bound(self, theta: np.ndarray) -> bool:
        """Whether a fitted coordinate of ``theta`` lies within the tolerance of a bound of the search."""
        margin = np.minimum(theta - self.lower, self.upper - theta)
        return bool(np.any(margin[: 2 if self.fit_tau else 1] < 2 * self.xatol))

    def _refine(self, observed: np.ndarray, start: np.ndarray, low: np.ndarray, high: np.ndarray) -> tuple[np.ndarray, float]:
        """Bounded Brent search in log c, or a bounded Nelder–Mead simplex in (log c, log τ)."""
        if not self.fit_tau:
            x, value = bounded_brent(lambda t: self.misfit(observed, np.array([t, start[1]])), low[0], high[0], self.xatol)
            return np.array([x, start[1]]), value
        inward = np.where(start <= 0.5 * (low + high), 0.5, -0.5) * self.step
        simplex = start + np.array([[0.0, 0.0], [inward[0], 0.0], [0.0, inward[1]]])
        x, value, _ = nelder_mead(lambda t: self.misfit(observed, t), simplex, list(zip(low, high)), self.xatol, 1e-9)
        return x, value


def bounded_brent(function: Callable[[float], float], low: float, high: float, xatol: float) -> tuple[float, float]:
    """The minimum of ``function`` on ``[low, high]`` by the bounded Brent search: its argument and value.

    Parameters
    ----------
    function : callable
        A misfit of one parameter (here log c).
    low, high : float
        The bracket.
    xatol : float
        Tolerance in the parameter.
    """
    found = minimize_scalar(function, bounds=(low, high), method="bounded", options={"xatol": xatol})
    return float(found.x), float(found.fun)


def nelder_mead(
    function: Callable[[np.ndarray], float],
    simplex: np.ndarray,
    bounds: Sequence[tuple[float, float]],
    xatol: float,
    fatol: float,
    maxfev: int | None = None,
) -> tuple[np.ndarray, float, int]:
    """The minimum of ``function`` by a bounded Nelder–Mead simplex started from ``simplex[0]``: argument, value, evaluations.

    Parameters
    ----------
    function : callable
        A misfit of the parameter vector (here (log c, log τ)).
    simplex : ndarray, shape (n + 1, n)
        The initial simplex; its first vertex is the start.
    bounds : sequence of (float, float)
        Bounds of each parameter.
    xatol, fatol : float
        Tolerances in the parameters and in the misfit.
    maxfev : int, optional
        Largest number of evaluations (scipy's default without).
    """
    options: dict[str, float | int | np.ndarray] = {"xatol": xatol, "fatol": fatol, "initial_simplex": simplex}
    if maxfev is not None:
        options["maxfev"] = maxfev
    found = minimize(function, simplex[0], method="Nelder-Mead", bounds=list(bounds), options=options)
    return found.x, float(found.fun), int(found.nfev)


def unsolved_as_infinite(distances: np.ndarray) -> np.ndarray:
    """Distances with those of models that could not be solved (NaN) set to +inf."""
    return np.where(np.isnan(distances), np.inf, distances)
