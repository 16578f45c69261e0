"""c and τ fitted together to histograms: a full (τ, c) grid of one size's probabilities, refined by a bounded Nelder–Mead simplex.

The solves are those of :class:`popbal.fitting.descending_scan.SteadyProbabilities` (τ replaced
at each grid point), the misfit the KL of :func:`popbal.fitting.descending_scan.kl_misfit`, the
refinement :func:`popbal.fitting.search.nelder_mead` in (log c, log τ).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from popbal.fitting.descending_scan import DescendingScan, SteadyProbabilities, kl_misfit
from popbal.fitting.search import nelder_mead


class JointScan:
    """One size's cell probabilities on a full (τ, c) grid, and at any (c, τ) (cached).

    Parameters
    ----------
    probabilities : SteadyProbabilities
        The solves (their τ is replaced by each grid τ).
    c_grid, tau_grid : ndarray
        Increasing geometric grids of c (1/s) and τ (s).
    """

    def __init__(self, probabilities: SteadyProbabilities, c_grid: np.ndarray, tau_grid: np.ndarray) -> None:
        self.probabilities = probabilities
        self.c_grid, self.tau_grid = np.asarray(c_grid, dtype=float), np.asarray(tau_grid, dtype=float)
        self.cache: dict[tuple[float, float], np.ndarray] = {}
        #: Solves so far.
        self.solves = 0
        rows = []
        for tau in self.tau_grid:
            scan = DescendingScan(probabilities.with_tau(float(tau)), self.c_grid)
            scan.extend_to(0)
            self.solves += len(scan.bank)
            rows.append(np.stack([scan.bank[j] for j in range(self.c_grid.size)]))
        #: Probabilities on the grid, shape (n_tau, n_c, n_active).
        self.bank = np.stack(rows)

    def grid_misfit(self, observed: np.ndarray) -> np.ndarray:
        """KL misfit to ``observed`` (n_active,) on the grid, shape (n_tau, n_c)."""
        return kl_misfit(observed, self.bank)

    def at(self, c: float, tau: float) -> np.ndarray:
        """Cell probabilities (n_active,) at drag rate ``c`` (1/s) and correlation time ``tau`` (s)."""
        key = (float(c), float(tau))
        if key not in self.cache:
            self.cache[key] = self.probabilities.with_tau(tau)(c)
            self.solves += 1
        return self.cache[key]


@dataclass(frozen=True)
class JointEstimate:
    """The (c, τ) of :func:`fit_c_tau`.

    Attributes
    ----------
    c, tau : float
        Refined drag rate (1/s) and correlation time (s); the best grid point's if the
        refinement found nothing better.
    misfit : float
        Summed KL there.
    grid_c, grid_tau, grid_misfit : float
        The best grid point and its misfit.
    on_bound : bool
        The best grid point lies on an edge of the grid.
    grid_failed : int
        Grid points whose summed misfit is infinite (a solve failed).
    evaluations : int
        Misfit evaluations of the refinement.
    tau_profile : list of float
        Lowest grid misfit over c at each grid τ.
    c_at_tau_profile : list of float
        The c of each, 1/s.
    """

    c: float
    tau: float
    misfit: float
    grid_c: float
    grid_tau: float
    grid_misfit: float
    on_bound: bool
    grid_failed: int
    evaluations: int
    tau_profile: list[float]
    c_at_tau_profile: list[float]

    def to_dict(self, *, profile: bool = True) -> dict[str, Any]:
        """The attributes, in order (without the τ profile unless ``profile``)."""
        record = {
            "c": self.c,
            "tau": self.tau,
            "misfit": self.misfit,
            "grid_c": self.grid_c,
            "grid_tau": self.grid_tau,
            "grid_misfit": self.grid_misfit,
            "on_bound": self.on_bound,
            "grid_failed": self.grid_failed,
            "evaluations": self.evaluations,
        }
        if profile:
            record |= {"tau_profile": self.tau_profile, "c_at_tau_profile": self.c_at_tau_profile}
        return record


def fit_c_tau(scans: Sequence[JointScan], observed: Sequence[np.ndarray], *, xatol: float, fatol: float, maxfev: int) -> JointEstimate:
    """(c, τ) minimising the summed KL: the best grid point, then a bounded Nelder–Mead simplex in (log c, log τ) from it.

    Parameters
    ----------
    scans : sequence of JointScan
        One per size, on the same grids.
    observed : sequence of ndarray, each (n_active,)
    xatol, fatol : float
        Tolerances of the simplex in (log c, log τ) and in the misfit.
    maxfev : int
        Largest number of misfit evaluations of the simplex.
    """
    grid = sum(scan.grid_misfit(obs) for scan, obs in zip(scans, observed, strict=True))
    it, ic = np.unravel_index(int(np.argmin(grid)), grid.shape)
    c_grid, tau_grid = scans[0].c_grid, scans[0].tau_grid
    on_bound = bool(it in (0, tau_grid.size - 1) or ic in (0, c_grid.size - 1))
    log_c, log_tau = np.log(c_grid), np.log(tau_grid)
    step = (log_c[1] - log_c[0], log_tau[1] - log_tau[0])
    start = np.array([log_c[ic], log_tau[it]])

    def misfit(theta: np.ndarray) -> float:
        c, tau = math.exp(theta[0]), math.exp(theta[1])
        return float(sum(kl_misfit(obs, scan.at(c, tau)) for scan, obs in zip(scans, observed)))

    simplex = np.array([start, start + [step[0], 0.0], start + [0.0, step[1]]])
    bounds = [(log_c[0], log_c[-1]), (log_tau[0], log_tau[-1])]
    x, value, evaluations = nelder_mead(misfit, simplex, bounds, xatol, fatol, maxfev)
    best = x if value <= grid[it, ic] else start
    return JointEstimate(
        c=float(math.exp(best[0])),
        tau=float(math.exp(best[1])),
        misfit=float(min(value, grid[it, ic])),
        grid_c=float(c_grid[ic]),
        grid_tau=float(tau_grid[it]),
        grid_misfit=float(grid[it, ic]),
        on_bound=on_bound,
        grid_failed=int(np.sum(~np.isfinite(grid))),
        evaluations=evaluations,
        tau_profile=[float(v) for v in np.min(grid, axis=1)],
        c_at_tau_profile=[float(c_grid[k]) for k in np.argmin(grid, axis=1)],
    )
