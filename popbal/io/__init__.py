"""Outputs and inputs: atomic writes, VTU files, stored fields, time series, run files."""

from popbal.io.atomic import atomic_path, write_atomic, write_text_atomic
from popbal.io.field_files import load_field, save_field
from popbal.io.runfile import load_run_file
from popbal.io.state_storage import read_states, state_storage, write_states
from popbal.io.vtk import read_grid_vtu, read_vtu_metadata, write_grid_vtu
from popbal.io.xdmf import read_time_series, write_time_series

__all__ = [
    "atomic_path",
    "load_field",
    "load_run_file",
    "read_grid_vtu",
    "read_states",
    "read_time_series",
    "read_vtu_metadata",
    "save_field",
    "state_storage",
    "write_atomic",
    "write_grid_vtu",
    "write_states",
    "write_text_atomic",
    "write_time_series",
]
