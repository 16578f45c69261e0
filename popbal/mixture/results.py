"""Result containers of the mixture solvers: volume fractions φ(x, z, s) and their diagnostics."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from dataclasses import field as dataclass_field
from typing import Any

import numpy as np

from popbal.closures import SegregationModel
from popbal.errors import InputError, InputTypeError
from popbal.fields.grid import RectilinearGrid
from popbal.fields.kinematic import KinematicField
from popbal.io.result_files import ResultFiles
from popbal.mixture.distribution import LocalDistribution, class_edges, size_quantiles
from popbal.mixture.outputs import mixture_files
from popbal.mixture.size_classes import SizeClasses, harmonic_mean_size, mean_size
from popbal.numerics.accuracy import ErrorEstimate
from popbal.numerics.results import SegregationResult, SolveInfo


@dataclass(eq=False)
class MixtureComposition(SegregationResult):
    """Volume fractions of every size class on the grid of a field.

    The names shared with every result (``field``, ``model``, ``sizes``, ``grids``,
    ``estimates``, ``info``) are those of :class:`popbal.numerics.results.SegregationResult`.

    Attributes
    ----------
    field : KinematicField
    classes : SizeClasses
        Sizes (also :attr:`sizes`) and bed-wide volume fractions.
    params : SegregationModel
        The model used; read it as :attr:`model`.
    phi : ndarray, shape (nx, nz, N)
        Volume fractions, zero in inactive cells.
    initial_inventories : ndarray, shape (N,)
        ``∫ φ_k dA`` of the initial composition, m².
    estimates : list of ErrorEstimate
        Estimated spatial error of each class map ``φ_k / ∫φ_k`` against the PDE's
        solution, one per class (empty if not estimated); :attr:`error_estimate` returns them.
    info : SolveInfo
        Solve diagnostics (empty for a bare composition); a mapping given here is turned into one.
    """

    field: KinematicField
    classes: SizeClasses
    params: SegregationModel
    phi: np.ndarray
    initial_inventories: np.ndarray
    estimates: list[ErrorEstimate] = dataclass_field(default_factory=list)
    info: SolveInfo | Mapping[str, Any] = dataclass_field(default_factory=SolveInfo)

    def __post_init__(self) -> None:
        self.info = SolveInfo.of(self.info)

    @property
    def error_estimate(self) -> list[ErrorEstimate]:
        """Estimated errors (L1, centroid, widths) of the class maps, one per class: :attr:`estimates`."""
        return list(self.estimates)

    @property
    def sizes(self) -> np.ndarray:
        """Class sizes s_k, shape (N,)."""
        return self.classes.sizes

    @property
    def grids(self) -> list[RectilinearGrid]:
        """The grid of every class map: the field's, N times."""
        return [self.field.grid] * len(self.sizes)

    def _active_map(self, values: np.ndarray) -> np.ndarray:
        out = np.full(self.field.shape, np.nan)
        out[self.field.mask] = values
        return out

    @property
    def mean_size(self) -> np.ndarray:
        """Local mean size ``Σ_k φ_k s_k``, shape (nx, nz), NaN outside the bed."""
        return self._active_map(mean_size(self.phi[self.field.mask], self.sizes))

    @property
    def harmonic_mean_size(self) -> np.ndarray:
        """Local harmonic mean size ``1 / Σ_k φ_k/s_k``, shape (nx, nz), NaN outside the bed."""
        return self._active_map(harmonic_mean_size(self.phi[self.field.mask], self.sizes))

    @property
    def inventories(self) -> np.ndarray:
        """``∫ φ_k dA`` per class, m², shape (N,)."""
        return np.einsum("ijk,ij->k", self.phi, self.field.grid.cell_area * self.field.mask)

    @property
    def inventory_error(self) -> np.ndarray:
        """``|∫ φ_k dA − I_k⁰| / I_k⁰`` per class (dimensionless), shape (N,)."""
        return np.abs(self.inventories - self.initial_inventories) / self.initial_inventories

    @property
    def sum_error(self) -> float:
        """``max |Σ_k φ_k − 1|`` over the active cells."""
        return float(np.max(np.abs(self.phi[self.field.mask].sum(axis=-1) - 1.0)))

    @property
    def min_fraction(self) -> float:
        """Smallest φ_k over the active cells and classes."""
        return float(self.phi[self.field.mask].min())

    def select(self, k: int) -> np.ndarray:
        """φ of class k, shape (nx, nz)."""
        return self.phi[..., k]

    def distribution_at(self, x: float, z: float) -> LocalDistribution:
        """The local grain-size distribution of the active cell that contains ``(x, z)`` (m).

        Raises
        ------
        ValueError
            If the point lies outside the grid or in an inactive cell.
        """
        grid = self.field.grid
        i = int(np.searchsorted(grid.x_edges, x, side="right")) - 1
        j = int(np.searchsorted(grid.z_edges, z, side="right")) - 1
        if not (0 <= i < grid.shape[0] and 0 <= j < grid.shape[1]) or not self.field.mask[i, j]:
            raise InputError(f"(x, z) = ({x:g}, {z:g}) m is not in an active cell of the bed")
        edges, order = class_edges(self.classes)
        return LocalDistribution(self.sizes[order], self.phi[i, j, order], edges, (float(grid.x[i]), float(grid.z[j])))

    def size_quantile(self, passing: float) -> np.ndarray:
        """Local size ``d_p`` that the volume fraction ``passing`` passes (0.5: d50), shape (nx, nz), NaN outside.

        The local cumulative distribution is linear in ln s inside each class's bin
        (:mod:`popbal.mixture.distribution`).
        """
        edges, order = class_edges(self.classes)
        return self._active_map(size_quantiles(self.phi[self.field.mask][:, order], edges, float(passing)))

    def diagnostics(self) -> dict[str, Any]:
        """Conservation and bound checks, JSON-ready."""
        return {
            "inventory_error": [float(e) for e in self.inventory_error],
            "max_inventory_error": float(self.inventory_error.max()),
            "sum_error": self.sum_error,
            "min_fraction": self.min_fraction,
            **self._estimate_summary(),
        }

    def _estimate_summary(self) -> dict[str, Any]:
        if not self.estimates:
            return {}
        return {
            "error_estimate": [e.as_dict() for e in self.estimates],
            "max_estimated_l1": max(e.l1 for e in self.estimates),
            "max_estimated_relative_width": max(e.relative_width for e in self.estimates),
        }

    def solver_summary(self) -> dict[str, Any]:
        """The ``solver`` entry of ``summary.json``: the :class:`SolveInfo` entries."""
        return dict(self.info)

    def _default_title(self) -> str:
        return "steady state"

    def _files(
        self,
        metadata: Mapping[str, Any],
        *,
        title: str | None,
        stem: str | None,
        extras: Sequence[Mapping[str, Any]] | None,
        solution_grids: bool,
    ) -> ResultFiles:
        if extras is not None or solution_grids:
            raise InputTypeError("extras and solution_grids serve intruder results only")
        return mixture_files(self, metadata, title=title or self._default_title(), stem=stem or "mixture")


@dataclass(eq=False)
class MixtureState(MixtureComposition):
    """Steady mixture found by :func:`popbal.steady_mixture`.

    Attributes
    ----------
    residual : float
        ``Σ|net outflow| / Σ gross exchange`` of the returned state (dimensionless).
    iterations : int
        Accepted Newton steps.
    info : SolveInfo
        ``method``, ``scheme``, ``wall_time`` (s), ``factorisations``, and ``iterations`` and
        ``residual`` as above; ``extra`` holds Picard steps, rejected steps, GMRES iterations,
        timings, history. A mapping given here is turned into a :class:`SolveInfo`.
    """

    residual: float = np.nan
    iterations: int = 0

    def __post_init__(self) -> None:
        self.info = SolveInfo.of(self.info, iterations=int(self.iterations), residual=float(self.residual))

    def solver_summary(self) -> dict[str, Any]:
        """The ``solver`` entry of ``summary.json``: ``residual``, ``newton_iterations`` and the other :class:`SolveInfo` entries."""
        rest = {key: value for key, value in self.info.items() if key not in ("residual", "iterations")}
        return {"residual": self.residual, "newton_iterations": self.iterations, **rest}


@dataclass(eq=False)
class MixtureEvolution(MixtureComposition):
    """Mixture over time, from :func:`popbal.evolve_mixture`; :attr:`phi` is the final state.

    Attributes
    ----------
    times : ndarray, shape (nt,)
        Snapshot times, s.
    snapshots : ndarray, shape (nt, nx, nz, N)
        φ at each snapshot.
    info : SolveInfo
        ``method``, ``scheme``, ``wall_time`` (s), ``factorisations``; ``extra`` holds the step
        ``dt`` (s), ``n_steps``, Newton iterations, halvings, correction refreshes. A mapping
        given here is turned into a :class:`SolveInfo`.

    Its :attr:`estimates` are those of the state at ``t_end``, one per class.
    """

    times: np.ndarray = dataclass_field(default_factory=lambda: np.zeros(0))
    snapshots: np.ndarray = dataclass_field(default_factory=lambda: np.zeros((0, 0, 0, 0)))

    def at(self, index: int) -> MixtureComposition:
        """The composition of snapshot ``index``."""
        return MixtureComposition(self.field, self.classes, self.params, self.snapshots[index], self.initial_inventories)

    def solver_summary(self) -> dict[str, Any]:
        """The ``solver`` entry of ``summary.json``: the :class:`SolveInfo` entries and :meth:`worst_over_time`."""
        return {**self.info, **self.worst_over_time()}

    def _default_title(self) -> str:
        return f"after {self.times[-1]:g} s"

    def worst_over_time(self) -> dict[str, float]:
        """Largest inventory and sum errors and smallest fraction over all snapshots."""
        states = [self.at(i) for i in range(len(self.times))]
        return {
            "max_inventory_error": float(max(s.inventory_error.max() for s in states)),
            "sum_error": float(max(s.sum_error for s in states)),
            "min_fraction": float(min(s.min_fraction for s in states)),
        }
