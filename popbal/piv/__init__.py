"""Measured kinematics in: PIV time series reduced to a :class:`~popbal.KinematicField`.

Readers for PIVlab ASCII exports (:mod:`~popbal.piv.pivlab`), OpenPIV text
files (:mod:`~popbal.piv.openpiv`) and NumPy stacks (:mod:`~popbal.piv.npz`);
the image → popbal transform (:mod:`~popbal.piv.transform`); the streaming
ensemble (:mod:`~popbal.piv.ensemble`); and synthetic PIV for tests
(:mod:`~popbal.piv.synthetic`).
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from scipy import ndimage

from popbal.fields.kinematic import KinematicField
from popbal.fields.projection import ProjectionReport
from popbal.piv.ensemble import CellStatistics, EnsembleAccumulator
from popbal.piv.frames import Frame, PIVFormatError
from popbal.piv.reduction import PIV_FORMATS, PIVFormat, iter_frames, piv_files, reduce_frames
from popbal.piv.transform import ImageTransform

#: Default minimum number of valid samples for a cell to belong to the bed.
DEFAULT_MIN_SAMPLES = 20


@dataclass(frozen=True, eq=False)
class PIVReport:
    """What a PIV ensemble held, cell by cell. Arrays have the grid shape (nx, nz).

    Attributes
    ----------
    x_edges, z_edges : ndarray
        Cell edges, m.
    counts : ndarray of int
        Valid samples per cell.
    mean_velocity : (ndarray, ndarray)
        Ensemble mean ``(ū_x, ū_z)`` before projection, m/s (NaN without samples).
    velocity_standard_error : (ndarray, ndarray)
        Standard errors of ``ū_x, ū_z``, m/s.
    kinetic_stress : (ndarray, ndarray, ndarray)
        ``(K_xx, K_xz, K_zz)``, m²/s² (NaN with fewer than two samples).
    stress_standard_error : (ndarray, ndarray, ndarray)
        Standard errors of ``K_xx, K_xz, K_zz``, m²/s².
    mask : ndarray of bool
        The bed: the largest face-connected set of cells with ``≥ min_samples`` samples.
    free_surface : ndarray, shape (nx,)
        Top of the bed in each column, m (NaN in empty columns).
    min_samples : int
    detached_cells : int
        Cells with enough samples that are cut off from the bed (dropped from the mask).
    n_files, n_frames, n_vectors, n_valid, n_outside : int
        Files and frames read; vectors read, used, and valid but outside the grid.
    projection : ProjectionReport
        Divergence removed by the projection onto divergence-free face velocities.

    Notes
    -----
    Standard errors treat samples as independent (see :mod:`popbal.piv.ensemble`).
    """

    x_edges: np.ndarray
    z_edges: np.ndarray
    counts: np.ndarray
    mean_velocity: tuple[np.ndarray, np.ndarray]
    velocity_standard_error: tuple[np.ndarray, np.ndarray]
    kinetic_stress: tuple[np.ndarray, np.ndarray, np.ndarray]
    stress_standard_error: tuple[np.ndarray, np.ndarray, np.ndarray]
    mask: np.ndarray
    free_surface: np.ndarray
    min_samples: int
    detached_cells: int
    n_files: int
    n_frames: int
    n_vectors: int
    n_valid: int
    n_outside: int
    projection: ProjectionReport

    def summary(self) -> dict[str, Any]:
        """Scalar facts of the ensemble, for run metadata."""
        active = self.counts[self.mask]
        return {
            "n_files": self.n_files,
            "n_frames": self.n_frames,
            "n_vectors": self.n_vectors,
            "n_valid": self.n_valid,
            "n_outside_grid": self.n_outside,
            "min_samples": self.min_samples,
            "active_cells": int(self.mask.sum()),
            "detached_cells": self.detached_cells,
            "samples_per_active_cell": {
                "min": int(active.min()),
                "median": float(np.median(active)),
                "max": int(active.max()),
            },
            "projection": asdict(self.projection),
        }

    def cell_data(self) -> dict[str, np.ndarray]:
        """Arrays for a VTK file (:func:`popbal.io.vtk.write_grid_vtu`), named after the physics."""
        names = ("u_x", "u_z")
        stress = ("K_xx", "K_xz", "K_zz")
        data = {"sample_count": self.counts.astype(float), "mask": self.mask.astype(float)}
        data.update({f"{name}_piv": value for name, value in zip(names, self.mean_velocity)})
        data.update({f"{name}_standard_error": value for name, value in zip(names, self.velocity_standard_error)})
        data.update({f"{name}_piv": value for name, value in zip(stress, self.kinetic_stress)})
        data.update({f"{name}_standard_error": value for name, value in zip(stress, self.stress_standard_error)})
        return data


def bed_mask(counts: np.ndarray, min_samples: int) -> tuple[np.ndarray, int]:
    """Largest face-connected region of cells with ``≥ min_samples`` samples, and the cells left out."""
    candidates = counts >= min_samples
    labels, n_pieces = ndimage.label(candidates)
    if n_pieces == 0:
        raise ValueError(
            f"no cell has {min_samples} valid samples (the most any cell has is {int(counts.max())}); "
            "lower min_samples or read more frames"
        )
    sizes = np.bincount(labels.ravel())[1:]
    mask = labels == 1 + int(np.argmax(sizes))
    return mask, int(candidates.sum() - mask.sum())


def free_surface(z_edges: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Top edge of the highest active cell in each column, m (NaN where a column is empty)."""
    nz = mask.shape[1]
    top = nz - 1 - np.argmax(mask[:, ::-1], axis=1)
    return np.where(mask.any(axis=1), z_edges[top + 1], np.nan)


def field_from_piv(
    source: str | os.PathLike | Sequence[str | os.PathLike],
    format: PIVFormat = "pivlab",
    *,
    transform: ImageTransform | None = None,
    min_samples: int = DEFAULT_MIN_SAMPLES,
    x_edges: ArrayLike | None = None,
    z_edges: ArrayLike | None = None,
    metadata: Mapping[str, Any] | None = None,
    progress: bool = False,
) -> tuple[KinematicField, PIVReport]:
    """Kinematic field from a time series of PIV vector fields, reduced streaming.

    Every valid vector (finite, not flagged, not masked) is a sample of the cell
    containing it. Cells with at least ``min_samples`` samples form the bed (the
    largest face-connected set of them), which also locates the free surface.
    The ensemble mean velocity is projected onto the divergence-free space of
    the bed with zero flux through its edges.

    Parameters
    ----------
    source : path-like or sequence of path-like
        A directory of frames, one file, or a list of files.
    format : {"pivlab", "openpiv", "npz"}
        File format (see :mod:`popbal.piv.pivlab`, :mod:`popbal.piv.openpiv`, :mod:`popbal.piv.npz`).
    transform : ImageTransform, optional
        Image axes and units → popbal's x along the belt and z normal to it, m and
        m/s. The identity by default (files already in popbal axes and SI units).
    min_samples : int
        Valid samples a cell needs to belong to the bed (≥ 2).
    x_edges, z_edges : array_like, optional
        Cell edges to bin the vectors on, m. By default the cells are centred on
        the vector positions (which must then form an axis-aligned lattice).
    metadata : mapping, optional
        Extra provenance for the field's metadata.
    progress : bool
        Show a progress bar over the files.

    Returns
    -------
    field : KinematicField
        Its ``projection`` reports the removed divergence; its metadata holds the
        ensemble summary and the transform.
    report : PIVReport
        Sample counts, raw means, standard errors, mask and free surface.

    Raises
    ------
    PIVFormatError
        A malformed file (truncated or short rows, wrong column count, a frame on
        another PIV grid, an all-invalid frame); the message names file and line.
    """
    transform = transform or ImageTransform()
    if int(min_samples) != min_samples or min_samples < 2:
        raise ValueError(f"min_samples must be an integer ≥ 2 (a variance needs two samples), got {min_samples!r}")
    if (x_edges is None) != (z_edges is None):
        raise ValueError("give both x_edges and z_edges, or neither")
    edges = (None, None) if x_edges is None else (np.asarray(x_edges, float), np.asarray(z_edges, float))
    files = piv_files(source, format)
    reduction = reduce_frames(iter_frames(files, format, progress=progress), transform, *edges)
    shape = (reduction.x_edges.size - 1, reduction.z_edges.size - 1)
    stats = reduction.statistics
    grid_arrays = {name: getattr(stats, name).reshape(shape) for name in CellStatistics.__dataclass_fields__}
    mask, detached = bed_mask(grid_arrays["count"], int(min_samples))
    piv_metadata = {
        "source": "piv",
        "format": format,
        "first_frame": reduction.first,
        "last_frame": reduction.last,
        "transform": transform.to_dict(),
        **dict(metadata or {}),
    }
    field = KinematicField.from_arrays(
        reduction.x_edges,
        reduction.z_edges,
        grid_arrays["mean_x"],
        grid_arrays["mean_z"],
        grid_arrays["Kxx"],
        grid_arrays["Kxz"],
        grid_arrays["Kzz"],
        mask,
        metadata=piv_metadata,
    )
    report = PIVReport(
        x_edges=reduction.x_edges,
        z_edges=reduction.z_edges,
        counts=grid_arrays["count"],
        mean_velocity=(grid_arrays["mean_x"], grid_arrays["mean_z"]),
        velocity_standard_error=(grid_arrays["se_mean_x"], grid_arrays["se_mean_z"]),
        kinetic_stress=(grid_arrays["Kxx"], grid_arrays["Kxz"], grid_arrays["Kzz"]),
        stress_standard_error=(grid_arrays["se_Kxx"], grid_arrays["se_Kxz"], grid_arrays["se_Kzz"]),
        mask=mask,
        free_surface=free_surface(reduction.z_edges, mask),
        min_samples=int(min_samples),
        detached_cells=detached,
        n_files=len(files),
        n_frames=reduction.n_frames,
        n_vectors=reduction.n_vectors,
        n_valid=reduction.n_valid,
        n_outside=reduction.n_outside,
        projection=field.projection,
    )
    field.metadata["piv"] = report.summary()
    return field, report


__all__ = [
    "DEFAULT_MIN_SAMPLES",
    "PIV_FORMATS",
    "CellStatistics",
    "EnsembleAccumulator",
    "Frame",
    "ImageTransform",
    "PIVFormat",
    "PIVFormatError",
    "PIVReport",
    "bed_mask",
    "field_from_piv",
    "free_surface",
]
