"""Kinematic fields with exact steady states: a column at rest and a closed rotating cell.

In both the kinetic stress is isotropic, ``K = p I``, and the bulk flow (none, or a rotation)
runs along the level sets of the kinetic pressure p, so the intruder's zero-flux state is
also the steady state of the full equation: ``P ∝ p^n``
(:func:`popbal.verification.states.power_law_exponent`).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from popbal.fields.grid import RectilinearGrid
from popbal.fields.kinematic import KinematicField


def column_field(pressure: Callable[[np.ndarray], np.ndarray], n: int, depth: float = 0.1) -> KinematicField:
    """1D column: one cell 0.01 m wide, ``n`` cells deep, at rest, with ``K = p(z) I``.

    Parameters
    ----------
    pressure : callable
        Kinetic pressure p(z), m²/s², of the heights z (m); evaluated at the cell centres.
    n : int
        Number of cells along z.
    depth : float
        Column height, m.

    Returns
    -------
    KinematicField
        Shape (1, n), zero velocity, ``K_xx = K_zz = p``, ``K_xz = 0``.

    Examples
    --------
    >>> field = column_field(lambda z: 5e-3 * np.exp(-z / 0.04), 20)
    >>> field.shape, float(np.abs(field.ux_face).max())
    ((1, 20), 0.0)
    >>> bool(np.allclose(field.kinetic_pressure[0], 5e-3 * np.exp(-field.z / 0.04)))
    True
    """
    grid = RectilinearGrid(np.array([0.0, 0.01]), np.linspace(0.0, depth, n + 1))
    p = pressure(grid.z)[None, :]
    return KinematicField.from_stream_function(grid, np.zeros((2, n + 1)), p, np.zeros_like(p), p)


def rotating_cell_pressure(
    x: np.ndarray, z: np.ndarray, length: float = 0.2, depth: float = 0.1, p0: float = 1e-3, a: float = 1.0
) -> np.ndarray:
    """Kinetic pressure of the rotating cell, ``p = p₀ (1 + a S)`` with ``S = sin(πx/L) sin(πz/H)``, m²/s².

    Parameters
    ----------
    x, z : ndarray
        Positions along and normal to the belt, m, shape (nx,) and (nz,).
    length, depth : float
        The cell's extent L and H, m.
    p0 : float
        Kinetic pressure at the walls, m²/s².
    a : float
        Relative rise towards the centre (dimensionless).

    Returns
    -------
    ndarray, shape (nx, nz)

    Examples
    --------
    >>> p = rotating_cell_pressure(np.array([0.0, 0.1]), np.array([0.05]))
    >>> [round(float(v), 12) for v in p[:, 0]]
    [0.001, 0.002]
    """
    shape = np.outer(np.sin(np.pi * np.asarray(x) / length), np.sin(np.pi * np.asarray(z) / depth))
    return p0 * (1.0 + a * shape)


def rotating_cell_field(
    shape: tuple[int, int], length: float = 0.2, depth: float = 0.1, psi0: float = 3e-4, p0: float = 1e-3, a: float = 1.0
) -> KinematicField:
    """Closed cell whose flow circulates along the level sets of the kinetic pressure.

    ``ψ = ψ₀ S`` and ``p = p₀ (1 + a S)`` with ``S = sin(πx/L) sin(πz/H)``: the bulk
    velocity is tangent to the walls and to the level sets of p, so the exact fick
    steady state is ``P ∝ p^n`` (drift ``û = D ∇ ln P`` plus a rotation along the level
    sets of P; :func:`popbal.verification.states.power_law_exponent` gives n).

    Parameters
    ----------
    shape : (int, int)
        Cells along x and z of the uniform grid.
    length, depth : float
        The cell's extent L and H, m.
    psi0 : float
        Amplitude of the stream function, m²/s (the largest speed is about ``π ψ₀ / H``, m/s).
    p0 : float
        Kinetic pressure at the walls, m²/s².
    a : float
        Relative rise of the kinetic pressure towards the centre (dimensionless).

    Returns
    -------
    KinematicField
        ``K_xx = K_zz = p`` (:func:`rotating_cell_pressure` at the cell centres), ``K_xz = 0``.

    Examples
    --------
    >>> field = rotating_cell_field((20, 10))
    >>> field.shape, bool(field.mask.all())
    ((20, 10), True)
    >>> bool(np.allclose(field.kinetic_pressure, rotating_cell_pressure(field.x, field.z)))
    True
    """
    grid = RectilinearGrid.uniform(shape, length, depth)
    psi = psi0 * np.outer(np.sin(np.pi * grid.x_edges / length), np.sin(np.pi * grid.z_edges / depth))
    p = rotating_cell_pressure(grid.x, grid.z, length, depth, p0, a)
    return KinematicField.from_stream_function(grid, psi, p, np.zeros_like(p), p)
