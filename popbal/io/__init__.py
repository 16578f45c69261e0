"""Outputs and inputs: atomic writes, VTU files, stored fields, run summaries."""

from popbal.io.atomic import atomic_path, write_atomic, write_text_atomic
from popbal.io.field_files import load_field, save_field
from popbal.io.vtk import read_grid_vtu, write_grid_vtu

__all__ = [
    "atomic_path",
    "load_field",
    "read_grid_vtu",
    "save_field",
    "write_atomic",
    "write_grid_vtu",
    "write_text_atomic",
]
