"""Result containers of the intruder solvers."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from popbal.closures import SegregationModel
from popbal.fields.grid import RectilinearGrid
from popbal.fields.kinematic import KinematicField
from popbal.fields.remap import remap_density
from popbal.io.result_files import ResultFiles
from popbal.numerics.accuracy import DensityMoments, ErrorEstimate, density_moments
from popbal.numerics.results import SegregationResult, SolveInfo
from popbal.solvers.outputs import steady_files


@dataclass(eq=False)
class IntruderDensity(SegregationResult):
    """Intruder position densities on the (x, z, s) grid.

    The names shared with every result (``field``, ``model``, ``sizes``, ``grids``,
    ``estimates``, ``info``) are those of :class:`popbal.numerics.results.SegregationResult`;
    :attr:`density`, :attr:`size_ratio` and :attr:`error_estimate` give them in the shape the
    size ratio was asked in (one size: unwrapped; a sequence: per size).

    Attributes
    ----------
    field : KinematicField
        The kinematics the densities were computed on.
    size_ratios : ndarray, shape (ns,)
        Intruder sizes s/s̄; also :attr:`sizes`.
    params : SegregationModel
        c, τ, closure and stress scaling used; read it as :attr:`model`.
    density_xzs : ndarray, shape (nx, nz, ns)
        Position density P, 1/m², with ``∫ P dA = 1`` for every size; zero in inactive cells.
    residual : ndarray, shape (ns,)
        ``Σ|Q m| / Σ(|Q| m)``: net over gross probability exchange of the returned state.
    solve_time : ndarray, shape (ns,)
        Wall time per size, s (sizes solved side by side overlap: :mod:`popbal.numerics.solver_threads`).
    info : SolveInfo
        ``method``, ``scheme``; ``extra`` holds ``resolution`` and the per-size ``levels``
        (cells, Picard steps, times). A mapping given here is turned into a :class:`SolveInfo`.
    grids : list of RectilinearGrid
        The grid each size was solved on (non-uniform, subdividing the field's grid).
    native_densities : list of ndarray
        Each size's density on its own grid, 1/m²; ``density_xzs`` is their conservative
        remap onto the field's grid.
    estimates : list of ErrorEstimate
        Estimated discretisation error of each size's native density, one per size (empty if not estimated).
    """

    field: KinematicField
    size_ratios: np.ndarray
    params: SegregationModel
    density_xzs: np.ndarray
    residual: np.ndarray
    solve_time: np.ndarray
    info: SolveInfo | Mapping[str, Any] = field(default_factory=SolveInfo)
    scalar: bool = False
    grids: list[RectilinearGrid] = field(default_factory=list)
    native_densities: list[np.ndarray] = field(default_factory=list)
    estimates: list[ErrorEstimate] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.info = SolveInfo.of(self.info)

    @property
    def sizes(self) -> np.ndarray:
        """Intruder sizes s/s̄, shape (ns,) (the same array as ``size_ratios``)."""
        return self.size_ratios

    @property
    def limit(self) -> list[str | None]:
        """Per size: None where the density is resolved to the accuracy asked, else the limit the physics set.

        ``"point: …"`` where s → ∞ or τ → 0 makes the density narrower than any affordable cell,
        ``"wall layer: …"`` for a layer bound to a wall thinner than that; the text gives where it
        concentrates (x, z in m), its physical width and why. Such a density is that limit on the
        grid of its pilot: its centroid is meaningful (within ``error_estimate``), its widths are
        the cells', not the physical ones. Read from each size's solver ``levels``
        (:func:`popbal.solvers.adaptive.adaptive_steady`).
        """
        per_size = self.info.get("levels", [])
        found: list[str | None] = []
        for k in range(self.size_ratios.size):
            levels = per_size[k] if k < len(per_size) and isinstance(per_size[k], list) else []
            found.append(next((level["limit"] for level in levels if isinstance(level, dict) and level.get("limit")), None))
        return found

    @property
    def error_estimate(self) -> ErrorEstimate | list[ErrorEstimate]:
        """Estimated error against the PDE's solution (L1, centroid, widths), shaped like :attr:`density`.

        One :class:`ErrorEstimate` for one size ratio, the list :attr:`estimates` for a sequence.
        """
        return self.estimates[0] if self.scalar else list(self.estimates)

    def moments(self, k: int = 0) -> DensityMoments:
        """Centroid and standard deviations (m) of the k-th size, on its own grid."""
        return density_moments(self.grids[k], self.native_densities[k])

    def on_grid(self, x_edges: np.ndarray, z_edges: np.ndarray) -> np.ndarray:
        """Densities remapped conservatively onto any rectilinear grid, 1/m².

        Parameters
        ----------
        x_edges, z_edges : array_like
            Strictly increasing cell edges, m.

        Returns
        -------
        ndarray
            (nx, nz) for one size, (nx, nz, ns) for a sequence; probability outside the
            new grid's range is dropped.
        """
        layers = [
            remap_density(np.where(g.mask, d, 0.0), g.x_edges, g.z_edges, x_edges, z_edges)
            for g, d in zip(self.grids, self.native_densities)
        ]
        stacked = np.stack(layers, axis=-1)
        return stacked[..., 0] if self.scalar else stacked

    @property
    def density(self) -> np.ndarray:
        """P, 1/m²: shape (nx, nz) for one size ratio, (nx, nz, ns) for a sequence."""
        return self.density_xzs[..., 0] if self.scalar else self.density_xzs

    @property
    def size_ratio(self) -> float | np.ndarray:
        """s/s̄ as given: a float for one size, an array for a sequence."""
        return float(self.size_ratios[0]) if self.scalar else self.size_ratios

    def total_probability(self) -> np.ndarray:
        """``∫ P dA`` per size (dimensionless), shape (ns,)."""
        return np.einsum("ijk,ij->k", self.density_xzs, self.field.grid.cell_area * self.field.mask)

    def select(self, k: int) -> np.ndarray:
        """Density of the k-th size, 1/m², shape (nx, nz)."""
        return self.density_xzs[..., k]

    def _files(
        self,
        metadata: Mapping[str, Any],
        *,
        title: str | None,
        stem: str | None,
        extras: Sequence[Mapping[str, Any]] | None,
        solution_grids: bool,
    ) -> ResultFiles:
        return steady_files(self, metadata, title=title, stem=stem, extras=extras, solution_grids=solution_grids)
