"""The files of intruder densities: one VTU per size, one figure and the summary that names them.

:func:`intruder_files` describes them from plain densities and velocities on a grid; the
intruder results build those from themselves (:meth:`popbal.SegregationResult.write`), the
marker runs from their histograms (:meth:`popbal.LagrangianIntruder.write`), and
:func:`popbal.io.result_files.write_result_files` writes them.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from functools import partial
from typing import Any

import numpy as np

from popbal.fields.grid import RectilinearGrid
from popbal.io.result_files import FigureFile, ResultFiles, VtuFile
from popbal.plotting import plot_density_panels
from popbal.statistics import density_summary


def size_label(size_ratio: float) -> str:
    """File-name label of a size ratio: 3.4 → ``s3p4``.

    >>> size_label(3.4), size_label(12.0)
    ('s3p4', 's12')
    """
    return "s" + f"{size_ratio:g}".replace(".", "p")


def intruder_files(
    grid: RectilinearGrid,
    size_ratios: Sequence[float],
    densities: Sequence[np.ndarray],
    velocities: Sequence[tuple[np.ndarray, np.ndarray]],
    per_size: Sequence[Mapping[str, Any]],
    metadata: Mapping[str, Any],
    *,
    title: str,
    stem: str,
) -> ResultFiles:
    """``<stem>_<size>.vtu`` per size, ``<stem>.png`` and the summary, not yet written.

    Parameters
    ----------
    grid : RectilinearGrid
        The grid of the densities.
    size_ratios : sequence of float
        Intruder sizes s/s̄.
    densities : sequence of ndarray, each (nx, nz)
        Position densities, 1/m².
    velocities : sequence of (u_x, u_z)
        Cell-centred intruder velocity ``ū + û``, m/s.
    per_size : sequence of mapping
        Extra per-size entries for the summary and the VTU metadata (residual, solve time,
        error estimate, ...).
    metadata : mapping
        Run configuration and versions (see :func:`popbal.io.metadata.run_metadata`).
    title : str
        Figure title prefix; each panel adds ``, s/s̄ = <size>``.
    stem : str
        File-name stem.

    Returns
    -------
    ResultFiles
        Its summary holds ``sizes`` (per size: ``size_ratio``, the peak and spread of
        :func:`popbal.statistics.density_summary` in m, ``per_size``'s entries and the ``vtk``
        file name), ``figure`` and the entries of ``metadata``.
    """
    mask = grid.mask.astype(float)
    vtu, sizes = [], []
    for ratio, density, (vx, vz), extra in zip(size_ratios, densities, velocities, per_size):
        name = f"{stem}_{size_label(ratio)}.vtu"
        cells = {"density": density, "intruder_velocity_x": vx, "intruder_velocity_z": vz, "mask": mask}
        vtu.append(VtuFile(name, grid, cells, {**metadata, "size_ratio": float(ratio), **extra}))
        sizes.append({"size_ratio": float(ratio), **density_summary(grid, density), **extra, "vtk": name})
    titles = [f"{title}, s/s̄ = {r:g}" for r in size_ratios]
    draw = partial(plot_density_panels, grid=grid, densities=list(densities), titles=titles, velocities=list(velocities))
    figure = FigureFile(f"{stem}.png", draw)
    return ResultFiles(vtu, [figure], {"sizes": sizes, "figure": figure.name, **metadata})
