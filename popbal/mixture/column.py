r"""Exact zero-flux steady states of a mixture in a 1D column at rest (``ū = 0``, ``K = p(z) I``).

With zero flux of every class, ``φ_k (û_k + W) = D_k φ_k'`` (MODEL.md §4), and
``û_k = −(1 − s̄_H/s_k) p'/c``.

*Class diffusion* (``D_k = s̄_H τ p / s_k``) gives ``(ln φ_k)' = s_k Λ(z) + p'/(c τ p)``
with Λ common to all classes, so

.. math::
    \phi_k = \phi_k^0 \exp\bigl(s_k X(z) - (q(z) - q_0)\bigr), \qquad q = -\frac{\ln p}{c \tau},

*common diffusion* (``D = τ p``) gives ``(ln φ_k)' = −(1 − s̄_H/s_k) p'/(c τ p)``, so

.. math::
    \phi_k = \phi_k^0 \exp\bigl(X(z)/s_k + (q(z) - q_0)\bigr),

where ``φ⁰`` are the fractions at a reference height ``z_0`` (``q_0 = q(z_0)``,
``X(z_0) = 0``), which play the role of the inventories, and ``X(z)`` is fixed
by ``Σ_k φ_k = 1``: ``log Σ_k φ⁰_k e^{σ_k X} = ±(q − q_0)`` with ``σ_k = s_k`` or
``1/s_k``, increasing in X, so X is unique. If p falls with height, q rises,
X rises (class) or falls (common), and in both the large classes gain weight
upwards.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.polynomial.legendre import leggauss

from popbal.checks import require_choice
from popbal.mixture.exchange import DIFFUSION_OPTIONS

#: Gauss–Legendre points per cell for exact inventories.
_QUADRATURE_POINTS = 12


def _solve_log_sum(log_weights: np.ndarray, rates: np.ndarray, target: np.ndarray) -> np.ndarray:
    """X with ``log Σ_k exp(log_weights_k + rates_k X) = target`` (each target entry), by Newton.

    The left side is increasing and convex in X; Newton from a point where it
    exceeds the target decreases monotonically onto the root.
    """
    x = np.min((target[:, None] - log_weights[None, :]) / rates[None, :], axis=1)
    for _ in range(200):
        exponents = log_weights[None, :] + rates[None, :] * x[:, None]
        top = exponents.max(axis=1, keepdims=True)
        terms = np.exp(exponents - top)
        value = top[:, 0] + np.log(terms.sum(axis=1)) - target
        slope = (terms * rates).sum(axis=1) / terms.sum(axis=1)
        step = value / slope
        x -= step
        if np.all(np.abs(step) <= 1e-15 * (1.0 + np.abs(x))):
            return x
    raise FloatingPointError("the column normalisation did not converge")


def exact_column_fractions(
    z: np.ndarray,
    pressure: Callable[[np.ndarray], np.ndarray],
    sizes: np.ndarray,
    reference_fractions: np.ndarray,
    reference_height: float,
    c: float,
    tau: float,
    diffusion: str,
) -> np.ndarray:
    """Exact φ_k(z) of the zero-flux column, shape (z.size, N).

    Parameters
    ----------
    z : ndarray
        Heights, m.
    pressure : callable
        Kinetic pressure p(z) > 0, m²/s².
    sizes : ndarray, shape (N,)
        Class sizes.
    reference_fractions : ndarray, shape (N,)
        ``φ⁰ > 0`` (summing to 1) at ``reference_height`` (m): selects one state of the family.
    c, tau : float
        Drag rate (1/s) and correlation time (s).
    diffusion : {"class", "common"}
    """
    require_choice("diffusion", diffusion, DIFFUSION_OPTIONS)
    sizes = np.asarray(sizes, dtype=float)
    log_weights = np.log(np.asarray(reference_fractions, dtype=float))
    q = (np.log(pressure(np.array([float(reference_height)]))) - np.log(pressure(np.asarray(z, dtype=float)))) / (
        c * tau
    )
    sign = 1.0 if diffusion == "class" else -1.0
    rates = sizes if diffusion == "class" else 1.0 / sizes
    x = _solve_log_sum(log_weights, rates, sign * q)
    return np.exp(log_weights[None, :] + rates[None, :] * x[:, None] - sign * q[:, None])


def exact_column_inventories(
    z_edges: np.ndarray,
    pressure: Callable[[np.ndarray], np.ndarray],
    sizes: np.ndarray,
    reference_fractions: np.ndarray,
    reference_height: float,
    c: float,
    tau: float,
    diffusion: str,
) -> np.ndarray:
    """``∫ φ_k dz`` over the column (m), by Gauss–Legendre quadrature in every cell, shape (N,)."""
    nodes, quadrature_weights = leggauss(_QUADRATURE_POINTS)
    lower, upper = np.asarray(z_edges[:-1]), np.asarray(z_edges[1:])
    half = 0.5 * (upper - lower)
    points = (0.5 * (upper + lower))[:, None] + half[:, None] * nodes[None, :]
    phi = exact_column_fractions(
        points.ravel(), pressure, sizes, reference_fractions, reference_height, c, tau, diffusion
    )
    return np.einsum("cq,cqk->k", half[:, None] * quadrature_weights[None, :], phi.reshape(points.shape + (-1,)))
