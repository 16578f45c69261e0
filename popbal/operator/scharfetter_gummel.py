r"""Exponentially fitted (Scharfetter–Gummel) advection–diffusion face fluxes: the one definition.

For a face between a lower cell L and an upper cell U at distance h, with normal
drift v and face diffusivity D, the flux per unit face length is

.. math::
    F = \frac{D}{h}\,\bigl[B(-\mathrm{Pe})\,P_L - B(\mathrm{Pe})\,P_U\bigr],
    \qquad \mathrm{Pe} = \frac{v h}{D}, \qquad B(x) = \frac{x}{e^x - 1}

(``fick``). For ``ito`` the same fit is applied to ``D P``: the flux is
``(1/h)[B(−Pe) D_L P_L − B(Pe) D_U P_U]``. Where D = 0 the flux is upwind.
Both coefficients are non-negative, so the generator is an M-matrix.

The scalar functions :func:`bernoulli_scalar`, :func:`bernoulli_slope_scalar`
and :func:`fitted_face` are compiled with numba and are the only definition:
the array functions below loop over them, and the compiled mixture kernel calls
them face by face, so the intruder, the mixture and the explicit (py-pde)
paths share one implementation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from popbal.checks import require_choice
from popbal.closures import CLOSURES

#: Below this |x|, B(x) is evaluated from its Taylor series 1 − x/2 + x²/12.
_SERIES_THRESHOLD = 1e-5
#: Below this |x|, B'(x) is evaluated from its Taylor series.
_SLOPE_SERIES_THRESHOLD = 1e-2


@numba.njit(cache=True)
def bernoulli_scalar(x: float) -> float:  # pragma: no cover - compiled
    """``B(x) = x / (e^x − 1)`` of one number, without overflow or cancellation."""
    if abs(x) < _SERIES_THRESHOLD:
        return 1.0 - x / 2.0 + x * x / 12.0
    if x < 0.0:
        return x / math.expm1(x)
    return x * math.exp(-x) / -math.expm1(-x)


@numba.njit(cache=True)
def _slope_of(x: float, value: float) -> float:  # pragma: no cover - compiled
    """``B'(x)`` from ``value = B(x)``: ``B (1 − B − x) / x``, a series near zero."""
    if abs(x) < _SLOPE_SERIES_THRESHOLD:
        x2 = x * x
        return -0.5 + x * (1.0 / 6.0 - x2 * (1.0 / 180.0 - x2 / 5040.0))
    return value * (1.0 - value - x) / x


@numba.njit(cache=True)
def bernoulli_slope_scalar(x: float) -> float:  # pragma: no cover - compiled
    """``B'(x)`` of one number, in [−1, 0]."""
    return _slope_of(x, bernoulli_scalar(x))


#: Cell Péclet number beyond which a fitted face is upwind (``e^{−745}`` underflows to zero).
UPWIND_PECLET = 745.0


@numba.njit(cache=True)
def fitted_face(velocity: float, diffusivity: float, spacing: float) -> tuple[float, float, float, float]:  # pragma: no cover
    """Coefficients ``a``, ``b`` (m/s), ``∂a/∂v`` and ``∂a/∂D = ∂b/∂D`` (1/m) of one fitted face flux.

    Upwind where the diffusivity is zero (``∂a/∂v`` is then the step function, ½ at v = 0) and
    where the cell Péclet number ``|v h / D|`` exceeds :data:`UPWIND_PECLET`: there ``e^{−|x|}``
    underflows, so upwind is the fitted flux in floating point, and ``v h / D`` itself would
    overflow for a subnormal D. One exponential serves both coefficients: ``B(−x) = B(x) + x``, with the
    smaller of the two evaluated and ``|x|`` added to it (no cancellation), and ``B'`` from ``B``.
    """
    if diffusivity > 0.0 and abs(velocity) * spacing < UPWIND_PECLET * diffusivity:
        x = velocity * spacing / diffusivity
        scale = diffusivity / spacing
        if x >= 0.0:
            upper = bernoulli_scalar(x)
            lower = upper + x
        else:
            lower = bernoulli_scalar(-x)
            upper = lower - x
        slope = _slope_of(x, upper)
        return scale * lower, scale * upper, 1.0 + slope, (upper - x * slope) / spacing
    if velocity > 0.0:
        return velocity, 0.0, 1.0, 0.0
    if velocity < 0.0:
        return 0.0, -velocity, 0.0, 0.0
    return 0.0, 0.0, 0.5, 0.0


@numba.njit(cache=True)
def _bernoulli_values(x: np.ndarray, slope: bool, out: np.ndarray) -> None:  # pragma: no cover - compiled
    for i in range(x.size):
        out[i] = bernoulli_slope_scalar(x[i]) if slope else bernoulli_scalar(x[i])


@numba.njit(cache=True)
def _fitted_values(velocity, diffusivity, spacing, a, b, da_dv, d_dD) -> None:  # pragma: no cover - compiled
    for i in range(velocity.size):
        a[i], b[i], da_dv[i], d_dD[i] = fitted_face(velocity[i], diffusivity[i], spacing[i])


def _flat(x: np.ndarray) -> tuple[np.ndarray, tuple[int, ...]]:
    array = np.asarray(x, dtype=float)
    return np.ascontiguousarray(array).ravel(), array.shape


def bernoulli(x: np.ndarray) -> np.ndarray:
    """Bernoulli function ``B(x) = x / (e^x − 1)`` without overflow or cancellation.

    Parameters
    ----------
    x : ndarray
        Any finite real values.

    Returns
    -------
    ndarray
        ``B(x) > 0``; ``B(0) = 1``; ``B(x) ≈ −x`` for x → −∞; ``B(x) ≈ x e^{−x}`` for x → +∞.

    Examples
    --------
    >>> float(bernoulli(np.array([0.0]))[0]), round(float(bernoulli(np.array([1.0]))[0]), 6)
    (1.0, 0.581977)
    """
    flat, shape = _flat(x)
    out = np.empty_like(flat)
    _bernoulli_values(flat, False, out)
    return out.reshape(shape)


def bernoulli_derivative(x: np.ndarray) -> np.ndarray:
    """``B'(x)`` of the Bernoulli function, in [−1, 0] (error below 1e-19 near zero)."""
    flat, shape = _flat(x)
    out = np.empty_like(flat)
    _bernoulli_values(flat, True, out)
    return out.reshape(shape)


@dataclass(frozen=True, eq=False)
class FittedCoefficients:
    """Face coefficients ``a``, ``b`` (m/s) and their derivatives.

    Attributes
    ----------
    a, b : ndarray
        Coefficients of the lower and upper value, ≥ 0, m/s.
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

    ``spacing`` (m) broadcasts against the other two; see :func:`fitted_face`.
    """
    velocity, diffusivity, spacing = np.broadcast_arrays(
        np.asarray(velocity, float), np.asarray(diffusivity, float), np.asarray(spacing, float)
    )
    shape = velocity.shape
    v, d, h = (np.ascontiguousarray(array).ravel() for array in (velocity, diffusivity, spacing))
    a, b, da_dv, d_dD = (np.empty_like(v) for _ in range(4))
    _fitted_values(v, d, h, a, b, da_dv, d_dD)
    return FittedCoefficients(
        a=a.reshape(shape), b=b.reshape(shape), da_dv=da_dv.reshape(shape), db_dv=(da_dv - 1.0).reshape(shape), d_dD=d_dD.reshape(shape)
    )


def face_coefficients(
    velocity: np.ndarray,
    face_diffusivity: np.ndarray,
    lower_diffusivity: np.ndarray,
    upper_diffusivity: np.ndarray,
    spacing: np.ndarray,
    closure: str = "fick",
) -> tuple[np.ndarray, np.ndarray]:
    """Coefficients ``(a, b)`` of the face flux ``F = a P_L − b P_U`` (m/s each).

    Parameters
    ----------
    velocity : ndarray
        Drift normal to the face, positive from L to U, m/s.
    face_diffusivity : ndarray
        Diffusivity interpolated to the face, m²/s.
    lower_diffusivity, upper_diffusivity : ndarray
        Diffusivity in the cells either side, m²/s (used by ``ito``).
    spacing : ndarray
        Distance between the two cell centres, m.
    closure : {"fick", "ito"}

    Returns
    -------
    a, b : ndarray
        Non-negative coefficients, m/s.
    """
    require_choice("closure", closure, CLOSURES)
    diffusive = face_diffusivity > 0
    peclet = np.divide(velocity * spacing, face_diffusivity, out=np.zeros_like(velocity), where=diffusive)
    if closure == "fick":
        # evaluate the smaller coefficient and get the other from a − b = v, so that a
        # uniform density carries exactly the flux v P (the well-mixed condition)
        small = face_diffusivity / spacing * bernoulli(np.abs(peclet))
        a = np.where(velocity > 0, small + velocity, small)
        b = np.where(velocity > 0, small, small - velocity)
    else:
        a = lower_diffusivity / spacing * bernoulli(-peclet)
        b = upper_diffusivity / spacing * bernoulli(peclet)
    a = np.where(diffusive, a, np.maximum(velocity, 0.0))
    b = np.where(diffusive, b, np.maximum(-velocity, 0.0))
    return a, b
