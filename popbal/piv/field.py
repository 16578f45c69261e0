"""A :class:`~popbal.KinematicField` from a PIV time series: read, check the units, reduce, project."""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from popbal.fields.kinematic import KinematicField
from popbal.fields.projection import DEFAULT_PROJECTION_THRESHOLD
from popbal.piv.bed import bed_mask, free_surface
from popbal.piv.ensemble import CellStatistics
from popbal.piv.reduction import PIVFormat, iter_frames, piv_files, reduce_frames, resolve_format
from popbal.piv.report import PIVReport
from popbal.piv.transform import ImageTransform

#: Default minimum number of valid samples for a cell to belong to the bed.
DEFAULT_MIN_SAMPLES = 20

#: Without an explicit transform, a mean speed above this (m/s) is taken for pixel units.
MAX_PLAUSIBLE_SPEED = 10.0
#: Without an explicit transform, a grid longer than this (m) is taken for pixel units.
MAX_PLAUSIBLE_EXTENT = 10.0


def require_plausible_units(
    x_edges: np.ndarray, z_edges: np.ndarray, mean_x: np.ndarray, mean_z: np.ndarray, where: str
) -> None:
    """Refuse an ensemble whose size or speed reads as pixels, not metres (used when no transform is given).

    Parameters
    ----------
    x_edges, z_edges : ndarray
        Cell edges, file length units taken as m.
    mean_x, mean_z : ndarray
        Cell mean velocities, file velocity units taken as m/s (NaN without samples).
    where : str
        The first frame's location, for the message.

    Raises
    ------
    ValueError
        If the grid is longer than :data:`MAX_PLAUSIBLE_EXTENT` or a mean speed
        exceeds :data:`MAX_PLAUSIBLE_SPEED`.
    """
    extent = max(float(np.ptp(x_edges)), float(np.ptp(z_edges)))
    speeds = np.hypot(mean_x, mean_z)
    speed = float(np.nanmax(speeds)) if np.isfinite(speeds).any() else 0.0
    if extent <= MAX_PLAUSIBLE_EXTENT and speed <= MAX_PLAUSIBLE_SPEED:
        return
    raise ValueError(
        f"{where}: without a transform the vectors are taken to be in m and m/s, but they span "
        f"{np.ptp(x_edges):.4g} × {np.ptp(z_edges):.4g} m (limit {MAX_PLAUSIBLE_EXTENT:g} m) with mean speeds up "
        f"to {speed:.3g} m/s (limit {MAX_PLAUSIBLE_SPEED:g} m/s): these look like pixel units. Pass "
        "transform=ImageTransform.from_pixels(metres_per_pixel, pair_spacing, origin=..., flip_y=True), "
        "or transform=ImageTransform() if the files really are in m and m/s"
    )


def field_from_piv(
    source: str | os.PathLike | Sequence[str | os.PathLike],
    format: PIVFormat = "auto",
    *,
    transform: ImageTransform | None = None,
    min_samples: int = DEFAULT_MIN_SAMPLES,
    x_edges: ArrayLike | None = None,
    z_edges: ArrayLike | None = None,
    metadata: Mapping[str, Any] | None = None,
    progress: bool = False,
    projection_threshold: float = DEFAULT_PROJECTION_THRESHOLD,
    solid_fraction: ArrayLike | None = None,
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
    format : {"auto", "pivlab", "openpiv", "npz"}
        File format (see :mod:`popbal.piv.pivlab`, :mod:`popbal.piv.openpiv`,
        :mod:`popbal.piv.npz`). ``"auto"`` reads it from the headers (see
        :mod:`popbal.piv.detect`) and, for a directory, looks at ``*.txt``,
        ``*.vec`` and ``*.npz``. A named format whose header says otherwise is refused.
    transform : ImageTransform, optional
        Image axes and units → popbal's x along the belt and z normal to it, m and
        m/s. Without one the files must already be in popbal axes and SI units:
        a grid longer than :data:`MAX_PLAUSIBLE_EXTENT` or a mean speed above
        :data:`MAX_PLAUSIBLE_SPEED` is taken for pixel units and refused (give
        ``ImageTransform.from_pixels(...)``, or ``ImageTransform()`` to accept it).
    min_samples : int
        Valid samples a cell needs to belong to the bed (≥ 2).
    x_edges, z_edges : array_like, optional
        Cell edges to bin the vectors on, m. By default the cells are centred on
        the vector positions (which must then form an axis-aligned lattice).
    metadata : mapping, optional
        Extra provenance for the field's metadata.
    progress : bool
        Show a progress bar over the files.
    projection_threshold : float
        Relative RMS change of the velocity by the projection above which a
        :class:`~popbal.fields.projection.ProjectionWarning` names the cells
        changed most (default 5 %; see :meth:`KinematicField.from_arrays`).
    solid_fraction : array_like, shape (nx, nz), optional
        Fraction of each cell covered by grains, in (0, 1] in the bed (e.g. from the
        images' grey levels), on the cells of the binned grid (give ``x_edges`` and
        ``z_edges`` to fix them); needed by
        :class:`~popbal.closures.DensityWeightedSegregation`.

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
        A malformed file (truncated or short rows, a row whose column count
        disagrees with the header, a frame on another PIV grid, an all-invalid
        frame), a header that contradicts ``format`` or, for ``"auto"``, names
        none; the message names file and line.
    ValueError
        Pixel-sized data without a transform (see above).

    Warns
    -----
    ProjectionWarning
        If the projection changed the mean velocity by more than ``projection_threshold``.
    """
    explicit_transform = transform is not None
    transform = transform or ImageTransform()
    if int(min_samples) != min_samples or min_samples < 2:
        raise ValueError(f"min_samples must be an integer ≥ 2 (a variance needs two samples), got {min_samples!r}")
    if (x_edges is None) != (z_edges is None):
        raise ValueError("give both x_edges and z_edges, or neither")
    edges = (None, None) if x_edges is None else (np.asarray(x_edges, float), np.asarray(z_edges, float))
    files = piv_files(source, format)
    format = resolve_format(files, format)
    reduction = reduce_frames(iter_frames(files, format, progress=progress), transform, *edges)
    shape = (reduction.x_edges.size - 1, reduction.z_edges.size - 1)
    stats = reduction.statistics
    grid_arrays = {name: getattr(stats, name).reshape(shape) for name in CellStatistics.__dataclass_fields__}
    if not explicit_transform:
        require_plausible_units(
            reduction.x_edges, reduction.z_edges, grid_arrays["mean_x"], grid_arrays["mean_z"], reduction.first
        )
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
        projection_threshold=projection_threshold,
        solid_fraction=solid_fraction,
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
