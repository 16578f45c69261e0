"""The paper's fig. 4: the intruder velocity field with streamlines, and its FTLE map."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from popbal.fields.grid import RectilinearGrid
from popbal.lagrangian.ftle import FTLEField
from popbal.plotting import new_figure, save_figure


def plot_velocity_and_ftle(
    path: str | os.PathLike,
    grid: RectilinearGrid,
    velocity: tuple[np.ndarray, np.ndarray],
    result: FTLEField,
    title: str,
) -> Path:
    """Two stacked panels: speed of ``ū + û`` with streamlines, and the FTLE map (PNG, written atomically).

    Parameters
    ----------
    path : path-like
        PNG file.
    grid : RectilinearGrid
        Grid of the velocity (uniform, for the streamlines).
    velocity : (u_x, u_z), each (nx, nz)
        Cell-centred intruder velocity, m/s.
    result : FTLEField
        FTLE on its seed grid, 1/s.
    title : str
        Figure title.
    """
    from matplotlib.colors import TwoSlopeNorm

    ux, uz = velocity
    aspect = (grid.x_edges[-1] - grid.x_edges[0]) / (grid.z_edges[-1] - grid.z_edges[0])
    fig = new_figure((8.0, 2 * 8.0 / aspect * 1.3 + 0.8))
    axes = fig.subplots(2, 1)
    speed = np.where(grid.mask, np.hypot(ux, uz), np.nan)
    image = axes[0].pcolormesh(grid.x_edges, grid.z_edges, speed.T, cmap="magma", shading="flat")
    fig.colorbar(image, ax=axes[0], label="|ū + û| (m/s)", pad=0.01)
    if min(grid.shape) >= 2:  # streamplot needs two cells per axis
        axes[0].streamplot(grid.x, grid.z, ux.T, uz.T, color="white", density=1.2, linewidth=0.6, arrowsize=0.6)
    axes[0].set_title(f"{title}: intruder velocity ū + û", fontsize=9)
    exponent = result.exponent
    finite = exponent[np.isfinite(exponent)]
    # the 1st–99th percentile range, so that a few capped, strongly contracting seeds do not wash out the map
    bound = float(np.max(np.abs(np.percentile(finite, [1, 99])))) if finite.size else 1.0
    norm = TwoSlopeNorm(vmin=-bound, vcenter=0.0, vmax=bound)
    seeds = result.seeds
    image = axes[1].pcolormesh(seeds.x_edges, seeds.z_edges, exponent.T, cmap="RdBu_r", norm=norm, shading="flat")
    fig.colorbar(image, ax=axes[1], label="FTLE (1/s)", pad=0.01)
    axes[1].set_title(f"{result.direction} FTLE over T = {result.horizon:g} s", fontsize=9)
    for ax in axes:
        ax.set_aspect("equal")
        ax.set_xlim(grid.x_edges[0], grid.x_edges[-1])
        ax.set_ylim(grid.z_edges[0], grid.z_edges[-1])
        ax.set_ylabel("z (m)")
    axes[-1].set_xlabel("x (m)")
    return save_figure(fig, path)
