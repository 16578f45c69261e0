"""Compiled (numba) evaluation of the finite-volume exchange, for explicit solvers."""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True)
def density_rate(
    density: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    forward: np.ndarray,
    backward: np.ndarray,
    area: np.ndarray,
    out: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """Write ``dP/dt`` of the flat density ``P`` (1/m²) into ``out`` (1/(m² s)).

    Each face moves ``forward · P_L V_L − backward · P_U V_U`` probability per
    second from its lower to its upper cell (see ``TransferRates``); ``area``
    holds the flat cell areas V (m²).
    """
    out[:] = 0.0
    for f in range(lower.size):
        lo = lower[f]
        up = upper[f]
        flow = forward[f] * density[lo] * area[lo] - backward[f] * density[up] * area[up]
        out[lo] -= flow
        out[up] += flow
    for i in range(out.size):
        out[i] /= area[i]
