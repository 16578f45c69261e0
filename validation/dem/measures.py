"""Measures of the DEM comparison: centroids, peaks, block L1, the zero-velocity line, kinetic-pressure profiles."""

from __future__ import annotations

from typing import Any

import numpy as np


def block_l1(counts: np.ndarray, probabilities: np.ndarray, block: int) -> float:
    """L1 distance between counts and model cell probabilities summed over ``block × block`` cells."""

    def coarse(values: np.ndarray) -> np.ndarray:
        nx, nz = (-(-n // block) * block for n in values.shape)
        padded = np.zeros((nx, nz))
        padded[: values.shape[0], : values.shape[1]] = values
        return padded.reshape(nx // block, block, nz // block, block).sum(axis=(1, 3))

    observed = coarse(counts)
    return float(np.abs(observed / observed.sum() - coarse(probabilities)).sum())


def zero_velocity_height(field: Any, x: float) -> float:
    """Height of the first sign change of ū_x above the belt in the column at ``x``, m (the recirculation's centre line)."""
    grid = field.grid
    i = int(np.clip(np.searchsorted(grid.x_edges, x) - 1, 0, grid.shape[0] - 1))
    ux = field.cell_velocity[0][i][grid.mask[i]]
    z = grid.z[grid.mask[i]]
    change = np.flatnonzero(np.diff(np.sign(ux)) != 0)
    if change.size == 0:
        return float("nan")
    k = change[0]
    return float(z[k] - ux[k] * (z[k + 1] - z[k]) / (ux[k + 1] - ux[k]))


def peak(grid: Any, density: np.ndarray) -> dict[str, float]:
    """Position (m) and cell probability of the most probable cell of a density."""
    i, j = np.unravel_index(np.argmax(density), density.shape)
    return {
        "x": float(grid.x[i]),
        "z": float(grid.z[j]),
        "probability": float(density[i, j] * grid.cell_area[i, j]),
    }


def kinetic_pressure_profile(field: Any, x: float) -> dict[str, float]:
    """p = tr K / 2 (m²/s²) in the column at ``x``: lowest bed cell, median over the bed, highest bed cell."""
    grid = field.grid
    i = int(np.clip(np.searchsorted(grid.x_edges, x) - 1, 0, grid.shape[0] - 1))
    column = field.kinetic_pressure[i][grid.mask[i]]
    return {
        "x": float(grid.x[i]),
        "bottom": float(column[0]),
        "median": float(np.median(column)),
        "top": float(column[-1]),
    }


def centroid(grid: Any, weights: np.ndarray) -> tuple[float, float]:
    """Mean (x, z) of cell weights (counts or density × area), m."""
    total = weights.sum()
    x, z = np.meshgrid(grid.x, grid.z, indexing="ij")
    return float((weights * x).sum() / total), float((weights * z).sum() / total)
