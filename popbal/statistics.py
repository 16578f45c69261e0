"""Summary statistics of position densities."""

from __future__ import annotations

import numpy as np

from popbal.fields.grid import RectilinearGrid

#: Radius of the disc around the peak whose probability is reported, m (3 cm).
PEAK_RADIUS = 0.03


def peak_location(grid: RectilinearGrid, density: np.ndarray) -> tuple[float, float]:
    """Cell centre ``(x, z)`` (m) of the largest density."""
    i, j = np.unravel_index(np.argmax(np.where(grid.mask, density, -np.inf)), grid.shape)
    return float(grid.x[i]), float(grid.z[j])


def mass_within(grid: RectilinearGrid, density: np.ndarray, centre: tuple[float, float], radius: float) -> float:
    """Probability in the cells whose centres lie within ``radius`` (m) of ``centre``."""
    dx = grid.x[:, None] - centre[0]
    dz = grid.z[None, :] - centre[1]
    inside = (dx**2 + dz**2 <= radius**2) & grid.mask
    return float(np.sum(density * grid.cell_area * inside))


def l1_distance(grid: RectilinearGrid, first: np.ndarray, second: np.ndarray) -> float:
    """``∫ |P₁ − P₂| dA`` over the active cells (0 … 2 for two probability densities)."""
    return grid.integrate(np.abs(first - second))


def density_summary(grid: RectilinearGrid, density: np.ndarray, radius: float = PEAK_RADIUS) -> dict[str, float]:
    """Peak location, probability within ``radius`` of it, and the extreme densities.

    Returns
    -------
    dict
        ``peak_x``, ``peak_z`` (m), ``peak_density`` and ``min_density`` (1/m²),
        ``mass_within_3cm`` (dimensionless; the radius is ``radius``) and ``total_probability``.
    """
    peak = peak_location(grid, density)
    active = density[grid.mask]
    return {
        "peak_x": peak[0],
        "peak_z": peak[1],
        "peak_density": float(active.max()),
        "min_density": float(active.min()),
        "mass_within_3cm": mass_within(grid, density, peak, radius),
        "total_probability": grid.integrate(density),
    }
