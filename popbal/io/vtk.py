"""VTK (VTU) files of cell and corner data on a rectilinear grid, written with meshio."""

from __future__ import annotations

import os
from pathlib import Path

import meshio
import numpy as np

from popbal.fields.grid import RectilinearGrid
from popbal.io.atomic import write_atomic


def _points(grid: RectilinearGrid) -> np.ndarray:
    """Corner coordinates (x, z, 0) in C order of the (nx + 1, nz + 1) corner array."""
    X, Z = np.meshgrid(grid.x_edges, grid.z_edges, indexing="ij")
    return np.column_stack((X.ravel(), Z.ravel(), np.zeros(X.size)))


def _quads(grid: RectilinearGrid) -> np.ndarray:
    nx, nz = grid.shape
    corner = np.arange((nx + 1) * (nz + 1)).reshape(nx + 1, nz + 1)
    return np.column_stack(
        (corner[:-1, :-1].ravel(), corner[1:, :-1].ravel(), corner[1:, 1:].ravel(), corner[:-1, 1:].ravel())
    )


def write_grid_vtu(
    path: str | os.PathLike,
    grid: RectilinearGrid,
    cell_data: dict[str, np.ndarray],
    point_data: dict[str, np.ndarray] | None = None,
) -> Path:
    """Write cell data (each (nx, nz)) and corner data (each (nx + 1, nz + 1)) to a VTU file.

    The grid is written as quadrilaterals in the x–y plane of ParaView (popbal's z
    is ParaView's y). The file appears only when complete.
    """
    nx, nz = grid.shape
    cells = {}
    for name, values in cell_data.items():
        values = np.asarray(values)
        if values.shape != (nx, nz):
            raise ValueError(f"cell data {name!r} must have shape {(nx, nz)}, got {values.shape}")
        cells[name] = [values.ravel().astype(float)]
    points = {}
    for name, values in (point_data or {}).items():
        values = np.asarray(values)
        if values.shape != (nx + 1, nz + 1):
            raise ValueError(f"point data {name!r} must have shape {(nx + 1, nz + 1)}, got {values.shape}")
        points[name] = values.ravel().astype(float)
    mesh = meshio.Mesh(_points(grid), [("quad", _quads(grid))], point_data=points, cell_data=cells)
    return write_atomic(path, lambda tmp: meshio.write(tmp, mesh, file_format="vtu"))


def read_grid_vtu(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Read a file written by :func:`write_grid_vtu`.

    Returns
    -------
    x_edges, z_edges : ndarray
        Cell edges, m.
    cell_data : dict of ndarray, each (nx, nz)
    point_data : dict of ndarray, each (nx + 1, nz + 1)
    """
    path = Path(path)
    try:
        mesh = meshio.read(path, file_format="vtu")
    except Exception as error:  # meshio raises several types for malformed files
        raise ValueError(f"cannot read {path}: {error}") from error
    x_edges = np.unique(mesh.points[:, 0])
    z_edges = np.unique(mesh.points[:, 1])
    nx, nz = x_edges.size - 1, z_edges.size - 1
    if mesh.points.shape[0] != (nx + 1) * (nz + 1):
        raise ValueError(f"{path} is not a rectilinear grid written by popbal")
    cell_data = {name: np.asarray(values[0]).reshape(nx, nz) for name, values in mesh.cell_data.items()}
    point_data = {name: np.asarray(values).reshape(nx + 1, nz + 1) for name, values in mesh.point_data.items()}
    return x_edges, z_edges, cell_data, point_data
