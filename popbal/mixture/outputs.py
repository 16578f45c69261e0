"""The files of a mixture result: one VTU, PNG maps and the summary that names them.

:meth:`popbal.SegregationResult.write` of every mixture result describes them with
:func:`mixture_files` and :func:`popbal.io.result_files.write_result_files` writes them. The
result classes are named for the type checker only: they import this module.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from functools import partial
from typing import TYPE_CHECKING, Any

import numpy as np

from popbal.io.result_files import FigureFile, ResultFiles, VtuFile
from popbal.mixture.maps import QUANTILES, plot_class_fractions, plot_mean_sizes, plot_size_quantiles

if TYPE_CHECKING:
    from popbal.mixture.results import MixtureComposition


def _json_ready(value: Any) -> Any:
    """``value`` with numpy scalars turned into Python numbers and non-finite floats into ``None``."""
    if isinstance(value, dict):
        return {key: _json_ready(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [_json_ready(item) for item in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def composition_summary(composition: MixtureComposition) -> dict[str, Any]:
    """Per-class inventories and where the mean size is largest and smallest."""
    grid = composition.field.grid
    mean = composition.mean_size
    d50 = composition.size_quantile(0.5)
    largest = np.unravel_index(np.nanargmax(mean), mean.shape)
    smallest = np.unravel_index(np.nanargmin(mean), mean.shape)
    return {
        "classes": [
            {"size": float(s), "bed_fraction": float(f), "inventory_m2": float(i), "inventory_error": float(e)}
            for s, f, i, e in zip(composition.sizes, composition.classes.fractions, composition.inventories, composition.inventory_error)
        ],
        "mean_size_range": [float(np.nanmin(mean)), float(np.nanmax(mean))],
        "d50_range": [float(np.nanmin(d50)), float(np.nanmax(d50))],
        "largest_mean_size_at": [float(grid.x[largest[0]]), float(grid.z[largest[1]])],
        "smallest_mean_size_at": [float(grid.x[smallest[0]]), float(grid.z[smallest[1]])],
        **composition.diagnostics(),
    }


def mixture_files(
    composition: MixtureComposition,
    metadata: Mapping[str, Any],
    *,
    title: str,
    stem: str = "mixture",
) -> ResultFiles:
    """``<stem>.vtu``, ``<stem>_mean_size.png``, ``<stem>_d10_d50_d90.png``, ``<stem>_classes.png`` and the summary.

    The VTU holds the cell data ``phi_<k>`` (one per class), ``mean_size``,
    ``harmonic_mean_size``, ``d10``, ``d50``, ``d90`` (in the unit of the class sizes, zero
    outside the bed) and ``mask``; its metadata (and ``summary.json``) carry the per-class
    error estimate if estimated.

    Parameters
    ----------
    composition : MixtureComposition
        A steady state, the final state of a transient run, or a bare composition.
    metadata : mapping
        Run configuration and versions (see :func:`popbal.io.metadata.run_metadata`).
    title : str
        Figure title prefix.
    stem : str
        File-name stem.

    Returns
    -------
    ResultFiles
        Its summary holds :func:`composition_summary`, the composition's ``solver`` entries
        (:meth:`~popbal.MixtureComposition.solver_summary`), the ``files`` and the entries of ``metadata``.
    """
    grid = composition.field.grid
    cells = {f"phi_{k}": composition.select(k) for k in range(len(composition.sizes))}
    cells["mean_size"] = np.nan_to_num(composition.mean_size)
    cells["harmonic_mean_size"] = np.nan_to_num(composition.harmonic_mean_size)
    for p in QUANTILES:
        cells[f"d{round(100 * p)}"] = np.nan_to_num(composition.size_quantile(p))
    cells["mask"] = grid.mask.astype(float)
    metadata = dict(metadata)
    if composition.estimates:  # a steady state's error estimate travels with its VTU
        metadata["error_estimate"] = _json_ready([e.as_dict() for e in composition.estimates])
    vtu = VtuFile(f"{stem}.vtu", grid, cells, metadata)
    figures = [
        FigureFile(f"{stem}_mean_size.png", partial(plot_mean_sizes, composition=composition, title=title)),
        FigureFile(f"{stem}_classes.png", partial(plot_class_fractions, composition=composition, title=title)),
        FigureFile(f"{stem}_d10_d50_d90.png", partial(plot_size_quantiles, composition=composition, title=title)),
    ]
    summary = _json_ready(
        {
            **composition_summary(composition),
            "solver": composition.solver_summary(),
            "files": {
                "vtk": vtu.name,
                "mean_size_figure": figures[0].name,
                "quantiles_figure": figures[2].name,
                "classes_figure": figures[1].name,
            },
            **metadata,
        }
    )
    return ResultFiles([vtu], figures, summary)
