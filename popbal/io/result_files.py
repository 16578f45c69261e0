"""The files of a result, described before they are written, and the one function that writes them.

Every result writes its files through :meth:`popbal.SegregationResult.write`: the result
describes them as :class:`ResultFiles` (its VTU files, its figures and the summary) and
:func:`write_result_files` writes them. The description holds plain arrays, grids, mappings
and figure-drawing callables, so this module needs nothing above the fields and the file
formats; that is why the results, in the solver layers, can call it without an upward import
(``tests/test_layers.py``), and why figures stay optional here: a result passes the functions
that draw them (:func:`popbal.plotting.plot_density_panels`, :mod:`popbal.mixture.maps`).

Every file is written atomically (to a temporary file beside it, then renamed), and
``summary.json`` last, so a folder with a summary holds every file it names.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from popbal.fields.grid import RectilinearGrid
from popbal.io.atomic import write_text_atomic
from popbal.io.vtk import write_grid_vtu

#: Name of the summary every result writes beside its files.
SUMMARY_NAME = "summary.json"


@dataclass(frozen=True)
class VtuFile:
    """One VTU file of cell data on a grid.

    Attributes
    ----------
    name : str
        File name inside the output folder (``steady_s4p9.vtu``).
    grid : RectilinearGrid
    cells : mapping of str to ndarray, each (nx, nz)
        Cell data, in the units of each quantity (density 1/m², velocity m/s, sizes as given).
    metadata : mapping
        The run metadata and the entries of this file (:func:`popbal.io.metadata.run_metadata`).
    """

    name: str
    grid: RectilinearGrid
    cells: Mapping[str, np.ndarray]
    metadata: Mapping[str, Any]


@dataclass(frozen=True)
class FigureFile:
    """One figure, drawn when the files are written.

    Attributes
    ----------
    name : str
        File name inside the output folder (``steady.png``).
    draw : callable
        ``draw(path)`` writes the figure to ``path`` atomically and returns the path.
    """

    name: str
    draw: Callable[[Path], Path]


@dataclass(frozen=True)
class ResultFiles:
    """Every file of a result: VTU files, figures and the JSON-ready summary that names them.

    Attributes
    ----------
    vtu : sequence of VtuFile
    figures : sequence of FigureFile
    summary : dict
        Written as ``summary.json`` (indented JSON) after every other file.
    """

    vtu: Sequence[VtuFile]
    figures: Sequence[FigureFile]
    summary: dict[str, Any]


def write_result_files(folder: str | os.PathLike, files: ResultFiles) -> dict[str, Any]:
    """Write ``files`` into ``folder`` (created if missing), each atomically, ``summary.json`` last.

    Parameters
    ----------
    folder : path-like
        Output folder.
    files : ResultFiles
        What to write.

    Returns
    -------
    dict
        The summary that was written.
    """
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    for vtu in files.vtu:
        write_grid_vtu(out / vtu.name, vtu.grid, dict(vtu.cells), metadata=vtu.metadata)
    for figure in files.figures:
        figure.draw(out / figure.name)
    write_text_atomic(out / SUMMARY_NAME, json.dumps(files.summary, indent=2) + "\n")
    return files.summary
