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
    aspect = (grid.x_edges[-1] - grid.x_edges[0]) / (grid.z_edges[-1] - grid.z_edges[0])
    fig, axes = plt.subplots(n, 1, figsize=(8.0, 8.0 / aspect * n * 1.25 + 0.6), squeeze=False, constrained_layout=True)
    for k, (ax, density, title) in enumerate(zip(axes[:, 0], densities, titles)):
        values = np.where(grid.mask, density, np.nan)
        if normalise:
            values = values / np.nanmax(values)
        image = ax.pcolormesh(grid.x_edges, grid.z_edges, values.T, cmap="viridis", shading="flat")
        fig.colorbar(image, ax=ax, label="P / max P" if normalise else "P (1/m²)", pad=0.01)
        if velocities is not None and grid.is_uniform:
            ux, uz = velocities[k]
            ax.streamplot(grid.x, grid.z, ux.T, uz.T, color="white", density=1.0, linewidth=0.6, arrowsize=0.6)
        ax.set_title(title, fontsize=9)
        ax.set_aspect("equal")
        ax.set_xlim(grid.x_edges[0], grid.x_edges[-1])
        ax.set_ylim(grid.z_edges[0], grid.z_edges[-1])
        ax.set_ylabel("z (m)")
    axes[-1, 0].set_xlabel("x (m)")
    result = write_atomic(path, lambda tmp: fig.savefig(tmp, dpi=130, format="png"))
    plt.close(fig)
    return result
