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

:func:`capped_donor_rates` is the only definition, for the intruder's generators
(:class:`popbal.numerics.corrected.CappedCorrection`, rates in 1/s) and the
mixture's frozen exchange coefficients (:mod:`popbal.mixture.correction`, m/s):
the formula is scale-free, so each passes its own units.
"""

from __future__ import annotations

import numpy as np

#: Cap of the correction flow, as a multiple of the positive scheme's coefficients ``a_e + b_e``
#: times the donor value.
CORRECTION_CAP = 1.0


def _correction_ratio(
    extra_lower: np.ndarray,
    extra_upper: np.ndarray,
    positive_total: np.ndarray,
    value_lower: np.ndarray,
    value_upper: np.ndarray,
    cap: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The correction ``C``, its cap ``ℓ`` (from the donor cell: lower where ``C > 0``) and ``C/ℓ`` (0 where ℓ = 0)."""
    correction = extra_lower * value_lower - extra_upper * value_upper
    limit = cap * positive_total * np.where(correction > 0, value_lower, value_upper)
    with np.errstate(over="ignore"):
        ratio = np.divide(correction, limit, out=np.zeros_like(limit), where=limit > 0)
    return correction, limit, ratio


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
        Fraction of faces where the cap is more than half used (``|C| > ℓ/2``).

    Examples
    --------
    A resolved face gets the higher-order flux; a face where the value jumps by
    a large factor is capped, and no coefficient is ever negative:

    >>> forward, backward, _ = capped_donor_rates(
    ...     np.array([-0.01, -5.0]), np.array([0.01, 500.0]), np.array([2.0, 2.0]),
    ...     np.array([1.0, 1.0]), np.array([1.0, 100.0]))
    >>> bool(abs(backward[0] - 0.02) < 1e-5 and forward[0] == 0.0)
    True
    >>> bool(backward[1] <= 2.0 and (forward >= 0).all() and (backward >= 0).all())
    True
    """
    correction, limit, ratio = _correction_ratio(extra_lower, extra_upper, positive_total, value_lower, value_upper, cap)
    saturated = float(np.mean(np.abs(correction) > 0.5 * limit)) if correction.size else 0.0
    # Ĉ / P_d = cap (a_e + b_e) tanh(C/ℓ): the rate needs no division by the donor value, so it stays
    # finite for subnormal values; C/ℓ may overflow there, and tanh(±inf) = ±1 is its limit
    rate = cap * positive_total * np.tanh(ratio)
    forward = np.where(rate > 0, rate, 0.0)
    backward = np.where(rate < 0, -rate, 0.0)
    return forward, backward, saturated


def capped_correction_slopes(
    extra_lower: np.ndarray,
    extra_upper: np.ndarray,
    positive_total: np.ndarray,
    value_lower: np.ndarray,
    value_upper: np.ndarray,
    cap: float = CORRECTION_CAP,
) -> tuple[np.ndarray, np.ndarray]:
    """Derivatives of the capped correction ``Ĉ`` of :func:`capped_donor_rates` in the two cell values.

    With ``r = C/ℓ``, ``dĈ = sech²(r) dC + (tanh r − r sech² r) dℓ``, where
    ``dC = (a_c − a_e) dP_L − (b_c − b_e) dP_U`` and ``dℓ = cap (a_e + b_e) dP_d``
    (coefficients held fixed). Returns ``(s_L, s_U)`` with ``dĈ = s_L dP_L − s_U dP_U``
    (any sign, the unit of the coefficients): the central difference of the
    coefficients where the cap is idle, the cap's own slope where it binds, zero
    where the donor value is zero. Same parameters as :func:`capped_donor_rates`.

    Examples
    --------
    >>> s_lower, s_upper = capped_correction_slopes(
    ...     np.array([-0.01, -5.0]), np.array([0.01, 500.0]), np.array([2.0, 2.0]),
    ...     np.array([1.0, 1.0]), np.array([1.0, 100.0]))
    >>> bool(abs(s_lower[0] + 0.01) < 1e-6 and abs(s_upper[0] - 0.01) < 1e-6)   # idle cap: the difference
    True
    >>> bool(abs(s_upper[1] - 2.0) < 1e-6 and abs(s_lower[1]) < 1e-6)          # binding cap: Ĉ ≈ −ℓ(P_U)
    True
    """
    correction, limit, ratio = _correction_ratio(extra_lower, extra_upper, positive_total, value_lower, value_upper, cap)
    forward = correction > 0
    with np.errstate(over="ignore", invalid="ignore"):
        # sech² r = 1 − tanh² r; r sech² r → 0 for |r| → ∞ (and is 0 beyond any float's reach)
        tanh = np.tanh(ratio)
        sech2 = 1.0 - tanh * tanh
        cap_slope = cap * positive_total * (tanh - np.where(np.abs(ratio) < 40.0, ratio * sech2, 0.0))
    live = limit > 0
    slope_lower = np.where(live, sech2 * extra_lower + np.where(forward, cap_slope, 0.0), 0.0)
    slope_upper = np.where(live, sech2 * extra_upper - np.where(forward, 0.0, cap_slope), 0.0)
    return slope_lower, slope_upper
