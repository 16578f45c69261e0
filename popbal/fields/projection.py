"""Projection of face fluxes onto the discretely divergence-free space of a masked grid."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy import ndimage
from scipy.sparse.linalg import spsolve

from popbal.fields.grid import RectilinearGrid


@dataclass(frozen=True)
class ProjectionReport:
    """How much divergence a projection removed.

    Attributes
    ----------
    max_removed_divergence : float
        Largest |∇·u| of the input face velocities over the active cells, 1/s.
    mean_removed_divergence : float
        Area-weighted mean of |∇·u| of the input, 1/s.
    max_remaining_divergence : float
        Largest |∇·u| after projection, 1/s (round-off).
    relative_velocity_change : float
        RMS change of the face velocities divided by their RMS value.
    """

    max_removed_divergence: float
    mean_removed_divergence: float
    max_remaining_divergence: float
    relative_velocity_change: float


def face_fluxes(grid: RectilinearGrid, ux_face: np.ndarray, uz_face: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Volume fluxes per unit depth through x- and z-faces, m²/s."""
    return ux_face * grid.dz[None, :], uz_face * grid.dx[:, None]


def flux_divergence(grid: RectilinearGrid, qx: np.ndarray, qz: np.ndarray) -> np.ndarray:
    """Net outward flux of each cell divided by its area, 1/s, shape (nx, nz)."""
    return (np.diff(qx, axis=0) + np.diff(qz, axis=1)) / grid.cell_area


def velocity_divergence(grid: RectilinearGrid, ux_face: np.ndarray, uz_face: np.ndarray) -> np.ndarray:
    """Discrete divergence of face-normal velocities, 1/s, shape (nx, nz)."""
    return flux_divergence(grid, *face_fluxes(grid, ux_face, uz_face))


def project_divergence_free(
    grid: RectilinearGrid, ux_face: np.ndarray, uz_face: np.ndarray
) -> tuple[np.ndarray, np.ndarray, ProjectionReport]:
    """Closest discretely divergence-free face velocities with zero flux through closed faces.

    Minimises the kinetic energy of the change, Σ_f a_f h_f (u_f − u⁰_f)², subject to a
    vanishing net flux out of every active cell. The Lagrange multiplier solves a
    finite-volume Poisson problem with one pinned cell per connected piece.

    Parameters
    ----------
    grid : RectilinearGrid
    ux_face : ndarray, shape (nx + 1, nz)
        Normal velocity on x-faces, m/s; values on closed faces are ignored.
    uz_face : ndarray, shape (nx, nz + 1)
        Normal velocity on z-faces, m/s; values on closed faces are ignored.

    Returns
    -------
    ux_face, uz_face : ndarray
        Projected face velocities, m/s, zero on closed faces.
    report : ProjectionReport
    """
    ux0 = np.where(grid.open_x_faces, ux_face, 0.0)
    uz0 = np.where(grid.open_z_faces, uz_face, 0.0)
    qx, qz = face_fluxes(grid, ux0, uz0)
    divergence = np.where(grid.mask, flux_divergence(grid, qx, qz), 0.0)

    faces = grid.faces
    n = grid.mask.size
    conductance = faces.length / faces.spacing
    lower, upper = faces.lower, faces.upper
    laplacian = sp.coo_matrix(
        (
            np.concatenate((conductance, conductance, -conductance, -conductance)),
            (np.concatenate((lower, upper, lower, upper)), np.concatenate((lower, upper, upper, lower))),
        ),
        shape=(n, n),
    ).tocsr()
    rhs = (divergence * grid.cell_area).ravel()

    # pin one cell per connected piece; inactive cells are decoupled and pinned too
    labels, count = ndimage.label(grid.mask)
    pinned = np.zeros(n, dtype=bool)
    pinned[~grid.mask.ravel()] = True
    for piece in range(1, count + 1):
        pinned[np.flatnonzero(labels.ravel() == piece)[0]] = True
    free = ~pinned
    potential = np.zeros(n)
    if free.any():
        potential[free] = spsolve(laplacian[free][:, free].tocsc(), rhs[free])

    # optimality: q = q0 + (a/h)(λ_upper − λ_lower) on every open face
    correction_x, correction_z = faces.scatter(conductance * (potential[upper] - potential[lower]), grid.shape)
    ux_new = (qx + correction_x) / grid.dz[None, :]
    uz_new = (qz + correction_z) / grid.dx[:, None]
    qx_new, qz_new = face_fluxes(grid, ux_new, uz_new)

    remaining = np.where(grid.mask, flux_divergence(grid, qx_new, qz_new), 0.0)
    active_area = grid.integrate(np.ones(grid.shape))
    change = np.concatenate(((ux_new - ux0).ravel(), (uz_new - uz0).ravel()))
    scale = np.concatenate((ux0.ravel(), uz0.ravel()))
    scale_rms = float(np.sqrt(np.mean(scale**2)))
    report = ProjectionReport(
        max_removed_divergence=float(np.max(np.abs(divergence))),
        mean_removed_divergence=grid.integrate(np.abs(divergence)) / active_area,
        max_remaining_divergence=float(np.max(np.abs(remaining))),
        relative_velocity_change=float(np.sqrt(np.mean(change**2)) / scale_rms) if scale_rms > 0 else 0.0,
    )
    return ux_new, uz_new, report
