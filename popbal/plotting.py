"""Figures: density maps with streamlines of the intruder velocity (the paper's fig. 3 style)."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from popbal.fields.grid import RectilinearGrid  # noqa: E402
from popbal.io.atomic import write_atomic  # noqa: E402


def plot_density_panels(
    path: str | os.PathLike,
    grid: RectilinearGrid,
    densities: Sequence[np.ndarray],
    titles: Sequence[str],
    velocities: Sequence[tuple[np.ndarray, np.ndarray]] | None = None,
    *,
    normalise: bool = True,
) -> Path:
    """One panel per density, stacked top to bottom, with optional white streamlines.

    Parameters
    ----------
    path : path-like
        PNG file, written atomically.
    grid : RectilinearGrid
    densities : sequence of ndarray, each (nx, nz)
        Position densities, 1/m².
    titles : sequence of str
    velocities : sequence of (u_x, u_z), each (nx, nz), optional
        Cell-centred intruder velocity, m/s, drawn as streamlines (uniform grids only).
    normalise : bool
        Scale each map by its maximum, as the paper's normalised histograms.
    """
    n = len(densities)
    fig, axes = plt.subplots(
        n, 1, figsize=_figure_size(grid, n, 1), squeeze=False, constrained_layout=True
    )
    for k, (ax, density, title) in enumerate(zip(axes[:, 0], densities, titles)):
        _draw_density(
            fig,
            ax,
            grid,
            density,
            title,
            normalise,
            None if velocities is None else velocities[k],
        )
    return _save(fig, path)


def plot_density_comparison(
    path: str | os.PathLike,
    grid: RectilinearGrid,
    columns: Sequence[Sequence[np.ndarray]],
    titles: Sequence[Sequence[str]],
    velocities: Sequence[Sequence[tuple[np.ndarray, np.ndarray] | None]] | None = None,
) -> Path:
    """Maps side by side, one column per source (e.g. observed | model), one row per intruder size.

    Parameters
    ----------
    path : path-like
        PNG file, written atomically.
    grid : RectilinearGrid
    columns : sequence of sequence of ndarray, each (nx, nz)
        ``columns[j][k]``: position density (1/m²) or counts of row ``k`` in column ``j``;
        each map is scaled by its maximum, as the paper's normalised histograms.
    titles : sequence of sequence of str
        ``titles[j][k]``: title of each panel.
    velocities : sequence of sequence of (u_x, u_z) or None, optional
        ``velocities[j][k]``: cell-centred velocity (m/s) drawn as white streamlines, or None.
    """
    n_rows, n_columns = len(columns[0]), len(columns)
    fig, axes = plt.subplots(
        n_rows,
        n_columns,
        figsize=_figure_size(grid, n_rows, n_columns),
        squeeze=False,
        constrained_layout=True,
    )
    for j, (maps, names) in enumerate(zip(columns, titles)):
        for k, (density, title) in enumerate(zip(maps, names)):
            velocity = None if velocities is None else velocities[j][k]
            _draw_density(fig, axes[k, j], grid, density, title, True, velocity)
    return _save(fig, path)


def _figure_size(
    grid: RectilinearGrid, n_rows: int, n_columns: int
) -> tuple[float, float]:
    aspect = (grid.x_edges[-1] - grid.x_edges[0]) / (grid.z_edges[-1] - grid.z_edges[0])
    return 8.0 * n_columns, 8.0 / aspect * n_rows * 1.25 + 0.6


def _draw_density(
    fig: plt.Figure,
    ax: plt.Axes,
    grid: RectilinearGrid,
    density: np.ndarray,
    title: str,
    normalise: bool,
    velocity: tuple[np.ndarray, np.ndarray] | None,
) -> None:
    """One density map on ``ax``: masked outside the bed, optionally normalised, with streamlines."""
    values = np.where(grid.mask, density, np.nan)
    if normalise:
        values = values / np.nanmax(values)
    image = ax.pcolormesh(
        grid.x_edges, grid.z_edges, values.T, cmap="viridis", shading="flat"
    )
    fig.colorbar(image, ax=ax, label="P / max P" if normalise else "P (1/m²)", pad=0.01)
    if velocity is not None and grid.is_uniform:
        ax.streamplot(
            grid.x,
            grid.z,
            velocity[0].T,
            velocity[1].T,
            color="white",
            density=1.0,
            linewidth=0.6,
            arrowsize=0.6,
        )
    ax.set_title(title, fontsize=9)
    ax.set_aspect("equal")
    ax.set_xlim(grid.x_edges[0], grid.x_edges[-1])
    ax.set_ylim(grid.z_edges[0], grid.z_edges[-1])
    ax.set_ylabel("z (m)")
    ax.set_xlabel("x (m)")


def _save(fig: plt.Figure, path: str | os.PathLike) -> Path:
    result = write_atomic(path, lambda tmp: fig.savefig(tmp, dpi=130, format="png"))
    plt.close(fig)
    return result
