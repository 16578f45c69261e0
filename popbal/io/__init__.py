"""File formats: atomic writes, VTU files, stored fields, time series, the files of a result.

A result's files (:mod:`popbal.io.result_files`, :mod:`popbal.io.intruder_outputs`) are
written by the results themselves (:meth:`popbal.SegregationResult.write`); run files
(:mod:`popbal.io.runfile`) and stored states (:mod:`popbal.io.state_storage`) build on the
solvers. All of these are imported from their modules.
"""

from popbal.io.atomic import atomic_path, write_atomic, write_text_atomic
from popbal.io.field_files import load_field, save_field
from popbal.io.vtk import read_grid_vtu, read_vtu_metadata, write_grid_vtu
from popbal.io.xdmf import read_time_series, write_time_series

__all__ = [
    "atomic_path",
    "load_field",
    "read_grid_vtu",
    "read_time_series",
    "read_vtu_metadata",
    "save_field",
    "write_atomic",
    "write_grid_vtu",
    "write_text_atomic",
    "write_time_series",
]
