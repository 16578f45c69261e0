r"""Grain-size distributions as discrete size classes, and the mean sizes of a mixture.

A continuous volume-fraction distribution ``φ(s)`` on ``[s_min, s_max]`` is cut
into N bins. Class k carries the volume fraction of its bin, and its size is the
*harmonic* mean over the bin,

.. math::
    \Phi_k = \int_{\text{bin}} \phi\, ds, \qquad
    s_k = \Phi_k \Big/ \int_{\text{bin}} \frac{\phi}{s}\, ds,

so that the discrete ``s̄_H = 1/Σ_k (Φ_k/s_k)`` equals the continuous harmonic
mean of the (truncated) distribution: the kinetic-stress scaling ``f = s̄_H/s``
sees the same mixture.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.special import ndtr

from popbal.checks import require_positive

#: Largest |Σ fractions − 1| accepted; within it the fractions are divided by their sum.
FRACTION_SUM_TOLERANCE = 1e-6
#: Log-normal distributions are truncated at ``median · exp(±SPAN σ)``.
LOGNORMAL_SPAN = 3.0


@dataclass(frozen=True, eq=False)
class SizeClasses:
    """Discrete size classes of a mixture.

    Attributes
    ----------
    sizes : ndarray, shape (N,)
        Distinct class sizes s_k > 0, in any length unit (only ratios matter).
    fractions : ndarray, shape (N,)
        Volume fractions Φ_k > 0 of the whole bed, summing to one.
    description : str
        How the classes were made (for metadata).
    """

    sizes: np.ndarray
    fractions: np.ndarray
    description: str = "explicit"

    def __len__(self) -> int:
        return int(self.sizes.size)

    @property
    def harmonic_mean_size(self) -> float:
        """``1 / Σ_k Φ_k / s_k`` of the whole bed."""
        return float(1.0 / np.sum(self.fractions / self.sizes))

    @property
    def mean_size(self) -> float:
        """``Σ_k Φ_k s_k`` of the whole bed."""
        return float(np.sum(self.fractions * self.sizes))


def _explicit(sizes: Sequence[float] | np.ndarray, fractions: Sequence[float] | np.ndarray) -> SizeClasses:
    sizes = np.atleast_1d(np.asarray(sizes, dtype=float))
    fractions = np.atleast_1d(np.asarray(fractions, dtype=float))
    if sizes.ndim != 1 or sizes.size == 0:
        raise ValueError(f"sizes must be a non-empty 1D sequence, got shape {sizes.shape}")
    if fractions.shape != sizes.shape:
        raise ValueError(
            f"sizes and fractions must have the same length, got {sizes.size} sizes and {fractions.size} fractions"
        )
    for s in sizes:
        require_positive("every size", s)
    if np.unique(sizes).size != sizes.size:
        raise ValueError(f"sizes must be distinct, got {sizes.tolist()}")
    if not np.all(np.isfinite(fractions)) or np.any(fractions <= 0):
        raise ValueError(f"fractions must be finite and > 0 (leave out empty classes), got {fractions.tolist()}")
    total = float(fractions.sum())
    if abs(total - 1.0) > FRACTION_SUM_TOLERANCE:
        raise ValueError(f"fractions must sum to 1, got {total:.9g}")
    return SizeClasses(sizes, fractions / total)


def _binned(mass: np.ndarray, inverse_mass: np.ndarray, description: str) -> SizeClasses:
    """Classes from per-bin volume fractions and per-bin integrals of φ/s (same normalisation)."""
    return SizeClasses(mass / inverse_mass, mass / mass.sum(), description)


def _lognormal(median: float, sigma: float, n: int) -> SizeClasses:
    median = require_positive("log-normal median", median)
    sigma = require_positive("log-normal sigma", sigma)
    mu = np.log(median)
    log_edges = np.linspace(mu - LOGNORMAL_SPAN * sigma, mu + LOGNORMAL_SPAN * sigma, n + 1)
    mass = np.diff(ndtr((log_edges - mu) / sigma))
    # ∫ φ/s ds over a bin = exp(σ²/2 − μ) × (mass of the bin under a log-normal of mean log μ − σ²)
    inverse_mass = np.exp(0.5 * sigma**2 - mu) * np.diff(ndtr((log_edges - mu + sigma**2) / sigma))
    return _binned(mass, inverse_mass, f"log-normal: median {median:g}, sigma {sigma:g}, {n} classes")


def _uniform(low: float, high: float, n: int) -> SizeClasses:
    low = require_positive("uniform lower size", low)
    high = require_positive("uniform upper size", high)
    if high <= low:
        raise ValueError(f"uniform distribution needs low < high, got {low:g} and {high:g}")
    edges = np.linspace(low, high, n + 1)
    mass = np.diff(edges)
    return _binned(mass, np.log(edges[1:] / edges[:-1]), f"uniform on [{low:g}, {high:g}], {n} classes")


def size_classes(
    sizes: Sequence[float] | np.ndarray | None = None,
    fractions: Sequence[float] | np.ndarray | None = None,
    *,
    lognormal: tuple[float, float] | None = None,
    uniform: tuple[float, float] | None = None,
    n: int | None = None,
) -> SizeClasses:
    """Size classes, explicit or discretised from a continuous distribution.

    Give exactly one of: ``sizes`` with ``fractions`` (explicit classes),
    ``lognormal=(median, sigma)`` (volume fractions log-normal in s, σ of ln s,
    truncated at ±3σ, N bins equal in ln s), or ``uniform=(low, high)``
    (volume fractions uniform in s, N equal bins).

    Parameters
    ----------
    sizes : sequence of float, optional
        Distinct class sizes, > 0.
    fractions : sequence of float, optional
        Volume fractions of the bed, > 0, summing to 1 (to 1e-6; then rescaled).
    lognormal : (float, float), optional
        Median size and σ of ln s.
    uniform : (float, float), optional
        Smallest and largest size.
    n : int, optional
        Number of classes of a continuous distribution.

    Examples
    --------
    >>> classes = size_classes(lognormal=(1.0, 0.3), n=8)
    >>> len(classes), round(float(classes.fractions.sum()), 12)
    (8, 1.0)
    """
    given = [sizes is not None or fractions is not None, lognormal is not None, uniform is not None]
    if sum(given) != 1:
        raise ValueError("give exactly one of: sizes and fractions, lognormal=(median, sigma), uniform=(low, high)")
    if given[0]:
        if sizes is None or fractions is None:
            raise ValueError("explicit classes need both sizes and fractions")
        if n is not None:
            raise ValueError("n applies only to continuous distributions (lognormal or uniform)")
        return _explicit(sizes, fractions)
    if n is None or int(n) != n or int(n) < 1:
        raise ValueError(f"n (number of classes) must be a positive integer, got {n!r}")
    if lognormal is not None:
        return _lognormal(*lognormal, int(n))
    return _uniform(*uniform, int(n))  # type: ignore[misc]


def harmonic_mean_size(phi: np.ndarray, sizes: np.ndarray) -> np.ndarray:
    """Local harmonic mean size ``s̄_H = 1 / Σ_k φ_k / s_k`` of fractions ``phi`` (..., N)."""
    return 1.0 / (np.asarray(phi) @ (1.0 / np.asarray(sizes, dtype=float)))


def mean_size(phi: np.ndarray, sizes: np.ndarray) -> np.ndarray:
    """Local volume-weighted mean size ``s̄ = Σ_k φ_k s_k`` of fractions ``phi`` (..., N)."""
    return np.asarray(phi) @ np.asarray(sizes, dtype=float)
