"""The observed order of convergence of a grid study."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike


def observed_order(spacing: ArrayLike, errors: ArrayLike) -> float:
    """Least-squares slope of log(error) against log(h): the observed convergence order.

    Parameters
    ----------
    spacing : array_like
        Grid spacings h (any unit, e.g. m or 1/cells), one per grid.
    errors : array_like
        The error on each grid (in any unit, the same for all).

    Returns
    -------
    float
        The order p of ``error ≈ C h^p`` (dimensionless).

    Examples
    --------
    >>> h = np.array([0.1, 0.05, 0.025])
    >>> round(observed_order(h, 3.0 * h**2), 12)
    2.0
    """
    return float(np.polyfit(np.log(np.asarray(spacing, dtype=float)), np.log(np.asarray(errors, dtype=float)), 1)[0])
