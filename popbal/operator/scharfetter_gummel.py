r"""Exponentially fitted (Scharfetter–Gummel) advection–diffusion face fluxes.

For a face between a lower cell L and an upper cell U at distance h, with normal
drift v and face diffusivity D, the flux per unit face length is

.. math::
    F = \frac{D}{h}\,\bigl[B(-\mathrm{Pe})\,P_L - B(\mathrm{Pe})\,P_U\bigr],
    \qquad \mathrm{Pe} = \frac{v h}{D}, \qquad B(x) = \frac{x}{e^x - 1}

(``fick``). For ``ito`` the same fit is applied to ``D P``: the flux is
``(1/h)[B(−Pe) D_L P_L − B(Pe) D_U P_U]``. Where D = 0 the flux is upwind.
Both coefficients are non-negative, so the generator is an M-matrix.
"""

from __future__ import annotations

import numpy as np

from popbal.checks import require_choice
from popbal.closures import CLOSURES

#: Below this |x|, B(x) is evaluated from its Taylor series 1 − x/2 + x²/12.
_SERIES_THRESHOLD = 1e-5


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
    """
    x = np.asarray(x, dtype=float)
    out = np.empty_like(x)
    small = np.abs(x) < _SERIES_THRESHOLD
    negative = (x < 0) & ~small
    positive = (x > 0) & ~small
    out[small] = 1.0 - x[small] / 2.0 + x[small] ** 2 / 12.0
    out[negative] = x[negative] / np.expm1(x[negative])
    xp = x[positive]
    out[positive] = xp * np.exp(-xp) / -np.expm1(-xp)
    return out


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
