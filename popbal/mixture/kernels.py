"""Compiled (numba) rate of change of a mixture, for explicit solvers (py-pde).

The same discretisation as :class:`popbal.mixture.exchange.MixtureExchange`
(which is the numpy reference), evaluated face by face.
"""

from __future__ import annotations

import numba
import numpy as np

from popbal.mixture.exchange import MAX_DRIFT_ITERATIONS
from popbal.operator.scharfetter_gummel import fitted_face

_EPS = float(np.finfo(float).eps)


@numba.njit(cache=True)
def mixture_rate(
    phi: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    length: np.ndarray,
    spacing: np.ndarray,
    velocity: np.ndarray,
    divergence: np.ndarray,
    pressure: np.ndarray,
    lower_weight: np.ndarray,
    upper_weight: np.ndarray,
    total_lower: np.ndarray,
    total_upper: np.ndarray,
    area: np.ndarray,
    inverse_sizes: np.ndarray,
    c: float,
    tau: float,
    class_diffusion: bool,
    out: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """Write ``∂φ/∂t`` (1/s) of the flat fractions ``phi`` (N, nx·nz) into ``out`` (same shape).

    Face arrays are indexed by open face; ``lower``/``upper`` are flat grid
    indices, ``area`` the flat cell areas (m²). Raises if the common drift of a
    face does not converge.
    """
    n_classes = phi.shape[0]
    base = np.empty(n_classes)
    diff = np.empty(n_classes)
    out[:] = 0.0
    for f in range(lower.size):
        lo = lower[f]
        up = upper[f]
        h = spacing[f]
        mu = 0.0
        s_lower = 0.0
        s_upper = 0.0
        for k in range(n_classes):
            mu += inverse_sizes[k] * (lower_weight[f] * phi[k, lo] + upper_weight[f] * phi[k, up])
            s_lower += phi[k, lo]
            s_upper += phi[k, up]
        total = total_lower[f] * s_lower - total_upper[f] * s_upper
        rate_lower = 0.0
        rate_upper = 0.0
        base_max = -np.inf
        base_min = np.inf
        for k in range(n_classes):
            fraction = inverse_sizes[k] / mu
            base[k] = velocity[f] - (1.0 - fraction) * divergence[f] / c
            diff[k] = tau * pressure[f] * (fraction if class_diffusion else 1.0)
            rate_lower += diff[k] / h * phi[k, lo]
            rate_upper += diff[k] / h * phi[k, up]
            base_max = max(base_max, base[k])
            base_min = min(base_min, base[k])
        low = -base_max - max(0.0, (rate_lower - total) / s_upper)
        high = -base_min + max(0.0, (rate_upper + total) / s_lower)
        drift = min(max(0.0, low), high)
        converged = False
        for _ in range(MAX_DRIFT_ITERATIONS):
            excess = -total
            slope = 0.0
            scale = abs(total)
            for k in range(n_classes):
                a, b, da, _ = fitted_face(base[k] + drift, diff[k], h)
                excess += a * phi[k, lo] - b * phi[k, up]
                slope += da * phi[k, lo] - (da - 1.0) * phi[k, up]
                scale += a * phi[k, lo] + b * phi[k, up]
            if excess < 0.0:
                low = drift
            elif excess > 0.0:
                high = drift
            if abs(excess) <= 4 * _EPS * scale or high - low <= 4 * _EPS * abs(drift):
                converged = True
                break
            proposal = drift - excess / slope if slope > 0.0 else 0.5 * (low + high)
            if not (low < proposal < high):
                proposal = 0.5 * (low + high)
            drift = proposal
        if not converged:
            raise FloatingPointError("the common drift of a face did not converge")
        for k in range(n_classes):
            a, b, _, _ = fitted_face(base[k] + drift, diff[k], h)
            flow = length[f] * (a * phi[k, lo] - b * phi[k, up])
            out[k, lo] -= flow / area[lo]
            out[k, up] += flow / area[up]
