r"""Exponentially fitted face coefficients and their derivatives, for Newton's method.

For drift v, diffusivity D and centre distance h the Scharfetter–Gummel flux of
a fraction φ is ``a φ_L − b φ_U`` with

.. math::
    a = \frac{D}{h} B(-x), \qquad b = \frac{D}{h} B(x), \qquad x = \frac{v h}{D},
    \qquad a - b = v,

falling back to upwind (``a = v⁺``, ``b = v⁻``) where D = 0 (MODEL.md §5).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from popbal.operator.scharfetter_gummel import bernoulli

#: Below this |x|, B'(x) is evaluated from its Taylor series.
_SERIES_THRESHOLD = 1e-2


def bernoulli_derivative(x: np.ndarray) -> np.ndarray:
    """``B'(x)`` of the Bernoulli function ``B(x) = x / (e^x − 1)``, in [−1, 0].

    Uses ``B' = B (1 − B − x) / x`` away from zero and
    ``−1/2 + x/6 − x³/180 + x⁵/5040`` near it (error below 1e-19 there).
    """
    x = np.asarray(x, dtype=float)
    small = np.abs(x) < _SERIES_THRESHOLD
    safe = np.where(small, 1.0, x)
    value = bernoulli(safe)
    x2 = x * x
    series = -0.5 + x * (1.0 / 6.0 - x2 * (1.0 / 180.0 - x2 / 5040.0))
    return np.where(small, series, value * (1.0 - value - safe) / safe)


@dataclass(frozen=True, eq=False)
class FittedCoefficients:
    """Face coefficients ``a``, ``b`` (m/s) and their derivatives.

    Attributes
    ----------
    a, b : ndarray
        Coefficients of the lower and upper fraction, ≥ 0, m/s.
    da_dv, db_dv : ndarray
        ``∂a/∂v ∈ [0, 1]`` and ``∂b/∂v = ∂a/∂v − 1`` (dimensionless).
    d_dD : ndarray
        ``∂a/∂D = ∂b/∂D = (B(x) − x B'(x)) / h``, 1/m (zero for upwind faces).
    """

    a: np.ndarray
    b: np.ndarray
    da_dv: np.ndarray
    db_dv: np.ndarray
    d_dD: np.ndarray


def fitted_coefficients(velocity: np.ndarray, diffusivity: np.ndarray, spacing: np.ndarray) -> FittedCoefficients:
    """Scharfetter–Gummel coefficients of a drift ``velocity`` (m/s) and ``diffusivity`` (m²/s).

    ``spacing`` (m) broadcasts against the other two. Where the diffusivity is
    zero the coefficients are upwind and ``∂a/∂v`` is the step function (½ at v = 0).
    """
    velocity, diffusivity, spacing = np.broadcast_arrays(velocity, diffusivity, spacing)
    diffusive = diffusivity > 0
    scale = np.divide(diffusivity, spacing)
    x = np.divide(velocity * spacing, diffusivity, out=np.zeros(velocity.shape), where=diffusive)
    upper = bernoulli(x)
    lower = bernoulli(-x)  # not upper + x, which cancels for x ≪ 0
    slope = bernoulli_derivative(x)
    step = np.where(velocity > 0, 1.0, np.where(velocity < 0, 0.0, 0.5))
    da_dv = np.where(diffusive, 1.0 + slope, step)
    return FittedCoefficients(
        a=np.where(diffusive, scale * lower, np.maximum(velocity, 0.0)),
        b=np.where(diffusive, scale * upper, np.maximum(-velocity, 0.0)),
        da_dv=da_dv,
        db_dv=da_dv - 1.0,
        d_dD=np.where(diffusive, (upper - x * slope) / spacing, 0.0),
    )
