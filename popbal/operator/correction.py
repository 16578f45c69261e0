r"""The capped correction of a positive face flux towards a higher-order one: the one definition.

On a face between a lower cell L and an upper cell U, a positive scheme
(exponential fitting) gives the flux ``a_e P_L − b_e P_U`` and a higher-order
one (central differencing) ``a_c P_L − b_c P_U``. Their difference at the
values ``P_L, P_U``

.. math::
    C = (a_c - a_e) P_L - (b_c - b_e) P_U

is limited smoothly to ``ℓ = cap (a_e + b_e) P_d``, with ``P_d`` the value of its
donor cell (the cell it flows out of): ``Ĉ = ℓ tanh(C/ℓ)``. Written as a rate out
of the donor, ``Ĉ/P_L`` added to ``a_e`` when ``Ĉ > 0`` or ``−Ĉ/P_U`` added to
``b_e`` when ``Ĉ < 0``, it is never negative: the corrected flux is that of a
positive scheme whose coefficients depend on the values. Where a face is resolved
(``|C| ≪ ℓ``) the flux is the higher-order one to ``O(C³/ℓ²)``; the cap acts only
where the values change by a large factor from one cell to the next (the far tails).

:func:`capped_correction` (compiled scalar) is the only definition.
:func:`capped_donor_rates` applies it to arrays, for the intruder's generators
(:class:`popbal.solvers.corrected.CappedCorrection`, rates in 1/s) and the
mixture's frozen exchange coefficients (:mod:`popbal.mixture.correction`, m/s):
the formula is scale-free, so each passes its own units.
"""

from __future__ import annotations

import math

import numba
import numpy as np

#: Cap of the correction flow, as a multiple of the positive scheme's coefficients ``a_e + b_e``
#: times the donor value.
CORRECTION_CAP = 1.0


@numba.njit(cache=True)
def capped_correction(
    extra_lower: float, extra_upper: float, positive_total: float, value_lower: float, value_upper: float, cap: float
) -> float:  # pragma: no cover - compiled
    """``Ĉ`` on one face: ``extra_lower = a_c − a_e``, ``extra_upper = b_c − b_e``, ``positive_total = a_e + b_e``."""
    correction = extra_lower * value_lower - extra_upper * value_upper
    limit = cap * positive_total * (value_lower if correction > 0.0 else value_upper)
    if not limit > 0.0:
        return 0.0
    return limit * math.tanh(correction / limit)


@numba.njit(cache=True)
def _capped_values(extra_lower, extra_upper, positive_total, value_lower, value_upper, cap, out) -> None:  # pragma: no cover
    for i in range(extra_lower.size):
        out[i] = capped_correction(extra_lower[i], extra_upper[i], positive_total[i], value_lower[i], value_upper[i], cap)


def capped_donor_rates(
    extra_lower: np.ndarray,
    extra_upper: np.ndarray,
    positive_total: np.ndarray,
    value_lower: np.ndarray,
    value_upper: np.ndarray,
    cap: float = CORRECTION_CAP,
) -> tuple[np.ndarray, np.ndarray, float]:
    """Non-negative extra coefficients that carry the capped correction ``Ĉ`` from its donor cell.

    Parameters
    ----------
    extra_lower, extra_upper : ndarray
        ``a_c − a_e`` and ``b_c − b_e`` on each face (any sign; the unit of the coefficients).
    positive_total : ndarray
        ``a_e + b_e`` of the positive scheme (≥ 0, same unit).
    value_lower, value_upper : ndarray
        Values (≥ 0) in the lower and upper cell of each face.
    cap : float
        Cap of the correction, multiple of ``positive_total`` times the donor value (> 0).

    Returns
    -------
    forward, backward : ndarray
        Extra coefficients (≥ 0) to add to ``a_e`` and ``b_e``.
    saturated : float
        Fraction of faces where the cap is more than half used (``|Ĉ| > ℓ tanh ½``).

    Examples
    --------
    A resolved face gets the higher-order flux; a face where the value jumps by
    a large factor is capped, and no coefficient is ever negative:

    >>> forward, backward, _ = capped_donor_rates(
    ...     np.array([-0.01, -5.0]), np.array([0.01, 5.0]), np.array([2.0, 2.0]),
    ...     np.array([1.0, 1.0]), np.array([1.0, 100.0]))
    >>> bool(abs(backward[0] - 0.02) < 1e-5 and forward[0] == 0.0)
    True
    >>> bool(backward[1] <= 2.0 and (forward >= 0).all() and (backward >= 0).all())
    True
    """
    inputs = (extra_lower, extra_upper, positive_total, value_lower, value_upper)
    arrays = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in inputs))
    flat = [np.ascontiguousarray(a).ravel() for a in arrays]
    capped = np.empty_like(flat[0])
    _capped_values(*flat, float(cap), capped)
    capped = capped.reshape(arrays[0].shape)
    low, up = arrays[3], arrays[4]
    limit = cap * arrays[2] * np.where(capped > 0, low, up)
    saturated = float(np.mean(np.abs(capped) > math.tanh(0.5) * limit)) if capped.size else 0.0
    tiny = np.finfo(float).tiny
    forward = np.where(capped > 0, capped / np.maximum(low, tiny), 0.0)
    backward = np.where(capped < 0, -capped / np.maximum(up, tiny), 0.0)
    return forward, backward, saturated
