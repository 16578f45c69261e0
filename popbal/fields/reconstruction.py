"""Kinematics of a field reconstructed on a finer grid that subdivides its cells.

The solution grid of a steady state is decoupled from the grid of the
kinematic data: each data cell is split into ``r_x × r_z`` equal sub-cells
(integer factors per column and per row), sub-cells inherit the mask, and

- the velocity comes from the field's discrete stream function at the data
  corners, interpolated by a bicubic spline to the new corners, so that the new
  face velocities are differences of one stream function and divergence-free to
  round-off. Along walls and mask edges (closed data faces) ψ is interpolated
  linearly between the two data corners, which keeps it constant there: no flux
  through a wall;
- each kinetic-stress component is interpolated by a bicubic spline through the
  cell-centre values and limited to the range of the data in the 3 × 3 block
  around the parent cell, so that Kxx, Kzz stay non-negative; Kxz is then held
  within ±√(Kxx Kzz) (positive semi-definite K).

Inactive data cells are filled with their nearest active value before the
splines are built, so that values near mask edges do not feel the zeros outside.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike
from scipy import ndimage
from scipy.interpolate import RectBivariateSpline

from popbal.fields.grid import RectilinearGrid
from popbal.fields.kinematic import KinematicField


def subdivision_factors(values: ArrayLike, n: int, name: str) -> np.ndarray:
    """Validated integer factors (≥ 1), one per data cell along an axis."""
    factors = np.asarray(values)
    if factors.shape != (n,) or not np.issubdtype(factors.dtype, np.integer) or np.any(factors < 1):
        raise ValueError(f"{name} must be {n} integers ≥ 1 (one per data cell), got {values!r}")
    return factors.astype(int)


def subdivide_edges(edges: np.ndarray, factors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Edges with each cell split into ``factors[i]`` equal parts, and each new cell's parent index."""
    pieces = [np.linspace(edges[i], edges[i + 1], r + 1)[:-1] for i, r in enumerate(factors)]
    new_edges = np.concatenate(pieces + [edges[-1:]])
    parent = np.repeat(np.arange(factors.size), factors)
    return new_edges, parent


def subdivided_grid(
    grid: RectilinearGrid, x_factors: ArrayLike, z_factors: ArrayLike
) -> tuple[RectilinearGrid, np.ndarray, np.ndarray]:
    """Grid whose cell (i, j) of ``grid`` is split into ``x_factors[i] × z_factors[j]`` sub-cells.

    Returns
    -------
    grid : RectilinearGrid
        The finer grid; sub-cells inherit the parent's mask.
    parent_x, parent_z : ndarray of int
        Data cell index of each new column and row.
    """
    nx, nz = grid.shape
    rx = subdivision_factors(x_factors, nx, "x_factors")
    rz = subdivision_factors(z_factors, nz, "z_factors")
    x_edges, parent_x = subdivide_edges(grid.x_edges, rx)
    z_edges, parent_z = subdivide_edges(grid.z_edges, rz)
    mask = grid.mask[np.ix_(parent_x, parent_z)]
    return RectilinearGrid(x_edges, z_edges, mask), parent_x, parent_z


def _spline(x: np.ndarray, z: np.ndarray, values: np.ndarray, bbox: list[float]) -> RectBivariateSpline:
    return RectBivariateSpline(x, z, values, kx=min(3, x.size - 1), ky=min(3, z.size - 1), s=0, bbox=bbox)


def _stream_function_on(field: KinematicField, grid: RectilinearGrid, rx: np.ndarray, rz: np.ndarray) -> np.ndarray:
    old = field.grid
    psi = field.stream_function()
    bbox = [old.x_edges[0], old.x_edges[-1], old.z_edges[0], old.z_edges[-1]]
    psi_new = _spline(old.x_edges, old.z_edges, psi, bbox)(grid.x_edges, grid.z_edges)
    # corners of the old grid keep their values exactly
    x_at = np.concatenate(([0], np.cumsum(rx)))
    z_at = np.concatenate(([0], np.cumsum(rz)))
    psi_new[np.ix_(x_at, z_at)] = psi
    # linear along closed data faces, so that walls stay streamlines
    closed_x = ~old.open_x_faces  # (nx + 1, nz): segment x = x_i, z in [z_j, z_j+1]
    for i, j in zip(*np.nonzero(closed_x)):
        t = np.linspace(0.0, 1.0, rz[j] + 1)
        psi_new[x_at[i], z_at[j] : z_at[j + 1] + 1] = (1 - t) * psi[i, j] + t * psi[i, j + 1]
    closed_z = ~old.open_z_faces  # (nx, nz + 1): segment z = z_j, x in [x_i, x_i+1]
    for i, j in zip(*np.nonzero(closed_z)):
        t = np.linspace(0.0, 1.0, rx[i] + 1)
        psi_new[x_at[i] : x_at[i + 1] + 1, z_at[j]] = (1 - t) * psi[i, j] + t * psi[i + 1, j]
    return psi_new


def _stress_on(
    values: np.ndarray, old: RectilinearGrid, grid: RectilinearGrid, parent_x: np.ndarray, parent_z: np.ndarray
) -> np.ndarray:
    filled = values
    if not old.mask.all():
        _, (ii, jj) = ndimage.distance_transform_edt(~old.mask, return_indices=True)
        filled = values[ii, jj]
    if min(old.shape) < 2:
        return filled[np.ix_(parent_x, parent_z)]
    bbox = [old.x_edges[0], old.x_edges[-1], old.z_edges[0], old.z_edges[-1]]
    smooth = _spline(old.x, old.z, filled, bbox)(grid.x, grid.z)
    low = ndimage.minimum_filter(filled, size=3, mode="nearest")[np.ix_(parent_x, parent_z)]
    high = ndimage.maximum_filter(filled, size=3, mode="nearest")[np.ix_(parent_x, parent_z)]
    # beyond the outermost data centres the spline extrapolates: only non-negativity is imposed there
    outside = (grid.x < old.x[0]) | (grid.x > old.x[-1])
    low[outside] = np.minimum(low[outside], 0.0)
    high[outside] = np.inf
    outside = (grid.z < old.z[0]) | (grid.z > old.z[-1])
    low[:, outside] = np.minimum(low[:, outside], 0.0)
    high[:, outside] = np.inf
    return np.clip(smooth, low, high)


def reconstructed_field(field: KinematicField, x_factors: ArrayLike, z_factors: ArrayLike) -> KinematicField:
    """The kinematics of ``field`` on its grid subdivided by the given factors.

    Parameters
    ----------
    field : KinematicField
        The data (any rectilinear grid and mask).
    x_factors : array_like of int, shape (nx,)
        Sub-cells per data column (≥ 1).
    z_factors : array_like of int, shape (nz,)
        Sub-cells per data row (≥ 1).

    Returns
    -------
    KinematicField
        Divergence-free to round-off, zero flux through walls and mask edges, K
        positive semi-definite; all factors 1 returns ``field`` itself.

    Examples
    --------
    >>> import numpy as np, popbal
    >>> coarse = popbal.perpetual_avalanche((31, 10))
    >>> fine = reconstructed_field(coarse, np.full(31, 2), np.full(10, 3))
    >>> fine.shape
    (62, 30)
    >>> bool(np.abs(fine.velocity_divergence()).max() < 1e-10)
    True
    """
    old = field.grid
    grid, parent_x, parent_z = subdivided_grid(old, x_factors, z_factors)
    if grid.shape == old.shape:
        return field
    rx = np.bincount(parent_x, minlength=old.shape[0])
    rz = np.bincount(parent_z, minlength=old.shape[1])
    psi = _stream_function_on(field, grid, rx, rz)
    ux_face = np.diff(psi, axis=1) / grid.dz[None, :]
    uz_face = -np.diff(psi, axis=0) / grid.dx[:, None]
    ux_face = np.where(grid.open_x_faces, ux_face, 0.0)
    uz_face = np.where(grid.open_z_faces, uz_face, 0.0)
    stress = [_stress_on(k, old, grid, parent_x, parent_z) for k in (field.Kxx, field.Kzz, field.Kxz)]
    kxx, kzz, kxz = stress
    bound = np.sqrt(kxx * kzz)
    kxz = np.clip(kxz, -bound, bound)
    metadata = dict(field.metadata)
    metadata["reconstructed_from"] = {"shape": list(old.shape), "x_factors": rx.tolist(), "z_factors": rz.tolist()}
    return KinematicField(grid, ux_face, uz_face, kxx, kxz, kzz, metadata=metadata)
