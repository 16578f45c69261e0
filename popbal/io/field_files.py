"""Kinematic fields stored on disk: a VTU file carrying its provenance, plus a JSON copy of it."""

from __future__ import annotations

import json
import os
from pathlib import Path

from popbal.fields.grid import RectilinearGrid
from popbal.fields.kinematic import KinematicField
from popbal.io.atomic import write_text_atomic
from popbal.io.vtk import read_grid_vtu, read_vtu_metadata, write_grid_vtu


def provenance_path(path: str | os.PathLike) -> Path:
    """The human-readable copy of a field's provenance stored beside it (``name.vtu`` → ``name.json``)."""
    return Path(path).with_suffix(".json")


def save_field(field: KinematicField, path: str | os.PathLike) -> Path:
    """Write ``field`` to a VTU file and its metadata to the JSON record beside it.

    The velocity is stored as the corner stream function (point data
    ``stream_function``), from which the face velocities are recovered exactly;
    the kinetic stress and the derived fields are cell data.
    """
    ux, uz = field.cell_velocity
    cell_data = {
        "K_xx": field.Kxx,
        "K_xz": field.Kxz,
        "K_zz": field.Kzz,
        "kinetic_pressure": field.kinetic_pressure,
        "u_x": ux,
        "u_z": uz,
        "mask": field.mask.astype(float),
    }
    path = write_grid_vtu(
        path, field.grid, cell_data, {"stream_function": field.stream_function()}, metadata=field.metadata
    )
    write_text_atomic(provenance_path(path), json.dumps(field.metadata, indent=2, sort_keys=True) + "\n")
    return path


def load_field(path: str | os.PathLike) -> KinematicField:
    """Read a field written by :func:`save_field`."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no kinematic field file at {path}")
    x_edges, z_edges, cells, points = read_grid_vtu(path)
    missing = sorted({"K_xx", "K_xz", "K_zz", "mask"} - set(cells)) + sorted({"stream_function"} - set(points))
    if missing:
        raise ValueError(f"{path} lacks the arrays {missing} of a popbal kinematic field")
    metadata = read_vtu_metadata(path)
    metadata.pop("versions", None)  # the versions that wrote the file, not those of this run
    metadata["file"] = path.name
    grid = RectilinearGrid(x_edges, z_edges, cells["mask"] > 0.5)
    return KinematicField.from_stream_function(
        grid, points["stream_function"], cells["K_xx"], cells["K_xz"], cells["K_zz"], metadata=metadata
    )

