"""Figures of a mixture: maps of the mean grain sizes, of d10/d50/d90 and of every class's volume fraction."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from popbal.fields.grid import RectilinearGrid
from popbal.plotting import new_figure, save_figure

if TYPE_CHECKING:  # the results write their files with these maps (popbal.mixture.outputs)
    from popbal.mixture.results import MixtureComposition

#: Passing fractions of the local size maps: d10, d50, d90.
QUANTILES = (0.1, 0.5, 0.9)


def plot_maps(
    path: str | os.PathLike,
    grid: RectilinearGrid,
    maps: Sequence[np.ndarray],
    titles: Sequence[str],
    labels: Sequence[str],
    *,
    columns: int = 1,
) -> Path:
    """Maps of cell values (each (nx, nz), NaN outside the bed) in a grid of panels, one colour bar each.

    Parameters
    ----------
    path : path-like
        PNG file, written atomically.
    grid : RectilinearGrid
    maps : sequence of ndarray
    titles, labels : sequence of str
        Panel titles and colour-bar labels.
    columns : int
        Panels per row.
    """
    n = len(maps)
    rows = int(np.ceil(n / columns))
    aspect = (grid.x_edges[-1] - grid.x_edges[0]) / (grid.z_edges[-1] - grid.z_edges[0])
    width = 8.0 * min(columns, 2)
    panel_height = width / columns / aspect * 1.3 + 0.3
    fig = new_figure((width, rows * panel_height + 0.5))
    axes = fig.subplots(rows, columns, squeeze=False)
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    for ax, values, title, label in zip(axes.ravel(), maps, titles, labels):
        image = ax.pcolormesh(grid.x_edges, grid.z_edges, np.where(grid.mask, values, np.nan).T, cmap="viridis", shading="flat")
        fig.colorbar(image, ax=ax, label=label, pad=0.01)
        ax.set_title(title, fontsize=9)
        ax.set_aspect("equal")
        ax.set_xlim(grid.x_edges[0], grid.x_edges[-1])
        ax.set_ylim(grid.z_edges[0], grid.z_edges[-1])
        ax.set_xlabel("x (m)", fontsize=8)
        ax.set_ylabel("z (m)", fontsize=8)
    return save_figure(fig, path)


def plot_mean_sizes(path: str | os.PathLike, composition: MixtureComposition, title: str) -> Path:
    """Two panels: the local mean size ``Σ φ_k s_k`` and harmonic mean size ``1/Σ φ_k/s_k``."""
    return plot_maps(
        path,
        composition.field.grid,
        [composition.mean_size, composition.harmonic_mean_size],
        [f"{title}: mean size Σ φ_k s_k", f"{title}: harmonic mean size 1/Σ(φ_k/s_k)"],
        [r"$\bar s$", r"$\bar s_H$"],
    )


def plot_size_quantiles(path: str | os.PathLike, composition: MixtureComposition, title: str) -> Path:
    """Three panels: the local d10, d50 and d90 (sizes that 10, 50 and 90 % of the local volume pass)."""
    return plot_maps(
        path,
        composition.field.grid,
        [composition.size_quantile(p) for p in QUANTILES],
        [f"{title}: d{round(100 * p)} (local size that {100 * p:.0f} % of the volume passes)" for p in QUANTILES],
        [f"$d_{{{round(100 * p)}}}$" for p in QUANTILES],
    )


def plot_class_fractions(path: str | os.PathLike, composition: MixtureComposition, title: str) -> Path:
    """One panel per size class: its volume fraction φ_k."""
    n = len(composition.sizes)
    return plot_maps(
        path,
        composition.field.grid,
        [composition.select(k) for k in range(n)],
        [f"{title}: class {k}, s = {s:.3g}" for k, s in enumerate(composition.sizes)],
        [r"$\phi_k$"] * n,
        columns=1 if n <= 3 else 2,
    )
