"""Ground truth from a discrete-element engine: a LAMMPS perpetual-avalanche cell.

:mod:`popbal.dem.cell` holds the parameters, :mod:`popbal.dem.script` writes the
LAMMPS input, :mod:`popbal.dem.run` runs it and samples it the way PIV does
(:mod:`popbal.dem.sampling`), :mod:`popbal.dem.storage` keeps the reductions,
:mod:`popbal.dem.field` turns them into a :class:`~popbal.fields.KinematicField`
and :mod:`popbal.dem.intruders` into intruder histograms.
"""

from popbal.dem.cell import DEMCell, IntruderSet
from popbal.dem.field import DEMFieldReport, dem_field, half_fields
from popbal.dem.intruders import (
    IntruderHistogram,
    intruder_histogram,
    meeting_fraction,
    save_observations,
)
from popbal.dem.run import DEMRun, RunSamples, default_edges, load_lammps, run_cell
from popbal.dem.script import input_deck, write_input
from popbal.dem.storage import StoredRun, load_run, save_run

__all__ = [
    "DEMCell",
    "DEMFieldReport",
    "DEMRun",
    "IntruderHistogram",
    "IntruderSet",
    "RunSamples",
    "StoredRun",
    "default_edges",
    "dem_field",
    "half_fields",
    "input_deck",
    "intruder_histogram",
    "load_lammps",
    "load_run",
    "meeting_fraction",
    "run_cell",
    "save_observations",
    "save_run",
    "write_input",
]
