"""Where the mass of cell probabilities over a DEM field's active cells is: centroid and share in the surface layer."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from popbal.dem.field import DEMFieldReport
from popbal.fields.kinematic import KinematicField
from popbal.fitting.distances import density_probabilities


@dataclass(frozen=True, eq=False)
class ActiveCells:
    """The active cells of a field (its mask, C order), with what the mass summaries need.

    Attributes
    ----------
    x, z : ndarray, shape (n_active,)
        Cell centres, m.
    top : ndarray of bool, shape (n_active,)
        Cells of the surface layer (centre within ``surface_grains`` diameters of the free surface).
    uniform : ndarray, shape (n_active,)
        Cell probabilities of a uniform density (proportional to the cell areas).
    """

    x: np.ndarray
    z: np.ndarray
    top: np.ndarray
    uniform: np.ndarray

    def where(self, p: np.ndarray) -> dict[str, Any]:
        """``{"centroid": [x, z] (m), "surface_layer": share of p in the surface layer}`` of cell probabilities ``p``."""
        return {"centroid": [float(p @ self.x), float(p @ self.z)], "surface_layer": float(p[self.top].sum())}


def active_cells(field: KinematicField, report: DEMFieldReport, diameter: float, surface_grains: float) -> ActiveCells:
    """The :class:`ActiveCells` of a DEM field.

    Parameters
    ----------
    field : KinematicField
    report : DEMFieldReport
        Its free surface (m, one height per cell column).
    diameter : float
        Bulk grain diameter, m.
    surface_grains : float
        Depth of the surface layer, in grain diameters.
    """
    grid = field.grid
    uniform = density_probabilities(grid, np.where(grid.mask, 1.0, 0.0)[..., None])[:, 0]
    x = np.broadcast_to(grid.x[:, None], grid.shape)[grid.mask]
    z = np.broadcast_to(grid.z[None, :], grid.shape)[grid.mask]
    top = grid.z[None, :] > (np.asarray(report.free_surface)[:, None] - surface_grains * diameter)
    return ActiveCells(x, z, np.broadcast_to(top, grid.shape)[grid.mask], uniform)
