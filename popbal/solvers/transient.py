"""Implicit (backward Euler) time stepping of the intruder equation."""

from __future__ import annotations

import numbers
import os
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp
from tqdm.auto import tqdm

from popbal.checks import require_time_stepping
from popbal.closures import Closure, SegregationClosure, SegregationModel, StressScaling, resolve_model
from popbal.errors import InputError, InputTypeError
from popbal.fields.grid import RectilinearGrid
from popbal.fields.kinematic import KinematicField, require_field
from popbal.fields.reconstruction import reconstructed_field, subdivide_edges
from popbal.fields.remap import remap_density
from popbal.io.result_files import ResultFiles, write_result_files
from popbal.memory import require_grid_memory
from popbal.numerics.accuracy import ErrorEstimate, richardson_estimate, second_resolution_field
from popbal.numerics.corrected import CappedCorrection
from popbal.numerics.refresh import correction_is_stale
from popbal.numerics.results import SegregationResult, SolveInfo
from popbal.numerics.solver_threads import map_in_threads
from popbal.numerics.sparse_lu import OrderedLU
from popbal.operator.schemes import CorrectedScheme, SolutionScheme, solution_scheme
from popbal.operator.transport import IntruderTransport
from popbal.solvers.initial import initial_density
from popbal.solvers.outputs import evolution_files
from popbal.threads import limited_threads

#: Default implicit step, s: 2 000 steps for the paper's 100 s of flow.
DEFAULT_TIME_STEP = 0.05


@dataclass(eq=False, init=False)
class IntruderEvolution(SegregationResult):
    """Intruder density over time, from :func:`popbal.evolve_intruder`; :attr:`density` is the one at ``t_end``.

    The names shared with every result (``field``, ``model``, ``sizes``, ``grids``,
    ``estimates``, ``info``) are those of :class:`popbal.numerics.results.SegregationResult`.

    Attributes
    ----------
    field : KinematicField
    size_ratio : float
        s/s̄; :attr:`sizes` is ``[size_ratio]``.
    params : SegregationModel
        The model used; read it as :attr:`model`.
    times : ndarray, shape (nt,)
        Snapshot times, s (the first is 0, the last ``t_end``).
    densities : ndarray, shape (nt, nx, nz)
        P at each snapshot, 1/m², on the field's grid.
    mass_error : float
        Largest ``|∫ P dA − 1|`` over the snapshots.
    info : SolveInfo
        ``method``, ``scheme``, ``factorisations``, ``wall_time`` (s); ``extra`` holds the step
        ``dt`` (s), ``n_steps`` and the ``solution_shape``.
    snapshot_estimates : list of ErrorEstimate
        Estimated spatial error of each snapshot after the first (empty if not estimated);
        :attr:`estimates` holds the last one.
    """

    field: KinematicField
    size_ratio: float
    params: SegregationModel
    times: np.ndarray
    densities: np.ndarray
    mass_error: float
    info: SolveInfo
    snapshot_estimates: list[ErrorEstimate]

    def __init__(
        self,
        field: KinematicField,
        size_ratio: float,
        params: SegregationModel,
        times: np.ndarray,
        densities: np.ndarray,
        mass_error: float,
        info: SolveInfo | Mapping[str, Any] | None = None,
        snapshot_estimates: list[ErrorEstimate] | None = None,
    ) -> None:
        self.field = field
        self.size_ratio = size_ratio
        self.params = params
        self.times = times
        self.densities = densities
        self.mass_error = mass_error
        self.info = SolveInfo.of(info)
        self.snapshot_estimates = list(snapshot_estimates or [])

    @property
    def sizes(self) -> np.ndarray:
        """``[size_ratio]``, shape (1,)."""
        return np.array([self.size_ratio])

    @property
    def grids(self) -> list[RectilinearGrid]:
        """The grid of the stored densities: the field's (a refined solution grid's shape is ``info["solution_shape"]``)."""
        return [self.field.grid]

    @property
    def estimates(self) -> list[ErrorEstimate]:
        """Estimated spatial error of the density at ``t_end``: one (the size's) or none if not estimated."""
        return self.snapshot_estimates[-1:]

    @property
    def error_estimate(self) -> ErrorEstimate | None:
        """Estimated spatial error (L1, centroid, widths) of the density at ``t_end``; None if not estimated."""
        return self.snapshot_estimates[-1] if self.snapshot_estimates else None

    @property
    def density(self) -> np.ndarray:
        """Density at ``t_end``, 1/m², shape (nx, nz)."""
        return self.densities[-1]

    @staticmethod
    def write_runs(
        runs: Sequence[IntruderEvolution],
        folder: str | os.PathLike,
        metadata: Mapping[str, Any] | None = None,
        *,
        title: str | None = None,
        stem: str | None = None,
        extras: Sequence[Mapping[str, Any]] | None = None,
    ) -> dict[str, Any]:
        """Write transient runs of one size each as one result: a VTU per size, one figure, one ``summary.json``.

        ``popbal evolve --ratio 4.9,1.2`` writes its runs so; :meth:`write` writes one run
        alone. Each size's summary entry holds ``size_ratio``, the peak and spread of the
        density at ``t_end`` (m), ``mass_error``, ``solve_time_s`` (s), ``n_steps``,
        ``error_estimate`` if estimated, and the name of its ``vtk`` file.

        Parameters
        ----------
        runs : sequence of IntruderEvolution
            The runs, on one field: their densities at ``t_end`` are written on the first run's field.
        folder : path-like
            Output folder, created if missing.
        metadata : mapping, optional
            Run configuration and versions; by default an empty configuration and the first
            run's field provenance.
        title : str, optional
            Figure title prefix; ``"after <t_end> s"`` of the first run by default.
        stem : str, optional
            File-name stem; ``evolve`` by default.
        extras : sequence of mapping, optional
            Further entries for each size's summary entry and VTU metadata, one per run.

        Returns
        -------
        dict
            The summary that was written.

        Raises
        ------
        InputTypeError
            If ``runs`` is empty or holds anything but :class:`IntruderEvolution` runs, or
            ``extras`` does not hold one mapping per run.
        """
        runs = list(runs)
        if not runs or not all(isinstance(run, IntruderEvolution) for run in runs):
            raise InputTypeError(f"write_runs writes IntruderEvolution runs only, got {[type(run).__name__ for run in runs]}")
        files = evolution_files(runs, runs[0]._run_metadata(metadata), title=title, stem=stem, extras=extras)
        return write_result_files(folder, files)

    def _files(
        self,
        metadata: Mapping[str, Any],
        *,
        title: str | None,
        stem: str | None,
        extras: Sequence[Mapping[str, Any]] | None,
        solution_grids: bool,
    ) -> ResultFiles:
        if solution_grids:
            raise InputTypeError("solution_grids serves steady intruder results only")
        return evolution_files([self], metadata, title=title, stem=stem, extras=extras)


@limited_threads
def evolve_intruder(
    field: KinematicField,
    size_ratio: float,
    t_end: float,
    initial: str | np.ndarray = "uniform",
    *,
    dt: float = DEFAULT_TIME_STEP,
    c: float | None = None,
    tau: float | None = None,
    closure: Closure | None = None,
    scaling: StressScaling | None = None,
    segregation: SegregationClosure | None = None,
    model: SegregationModel | None = None,
    scheme: str | SolutionScheme = "corrected",
    refinement: int = 1,
    estimate_error: bool = True,
    n_snapshots: int = 11,
    progress: bool = False,
) -> IntruderEvolution:
    """Advance the intruder density from ``initial`` to ``t_end`` by backward Euler.

    Each step solves ``(I − Δt Q) m^{n+1} = m^n``. ``Q`` has non-negative
    off-diagonal rates and columns that sum to zero, so ``I − Δt Q`` is an M-matrix
    whose columns sum to one: every step conserves probability to round-off and
    keeps it non-negative. First order in Δt.

    With ``scheme="exponential_fitting"`` Q is fixed and one LU serves every step.
    With ``scheme="corrected"`` Q carries the capped central correction of the
    steady solver (second order in space, still a positive generator), evaluated
    at the density of its last refresh; it is refreshed, and refactorised, when the
    density has moved by :data:`popbal.numerics.CORRECTION_REFRESH` in L1, and at least every
    :data:`popbal.numerics.CORRECTION_REFRESH_STEPS` steps while it still moves, so that a settling
    run converges to the corrected scheme's steady state. ``refinement`` solves on
    the field's cells split ``refinement`` times in each direction, with the
    kinematics rebuilt there (:func:`popbal.fields.reconstruction.reconstructed_field`);
    the densities are remapped conservatively onto the field's grid.

    Parameters
    ----------
    field : KinematicField
    size_ratio : float
        Intruder size s/s̄ (> 0).
    t_end : float
        Duration of flow, s (> 0).
    initial : "uniform" or ndarray, shape (nx, nz)
        Initial density on the field's grid; renormalised.
    dt : float
        Step, s; shortened so that a whole number of steps reaches ``t_end``.
    c, tau, closure, scaling, segregation, model
        The model, or keywords that build it, as in :func:`popbal.steady_intruder`.
    scheme : CorrectedScheme or ExponentialFitting, or their names
        Face scheme (see above); ``corrected`` by default.
    refinement : int
        Cells of the solution grid per field cell along each axis (≥ 1).
    estimate_error : bool
        Estimate the spatial error of every snapshot (after t = 0) from a second run
        on the solution grid twice as coarse (on masked beds, twice as fine):
        :func:`popbal.numerics.accuracy.richardson_estimate`, order 2 for the corrected
        scheme, 1 for exponential fitting. The time-stepping error (first order in
        Δt) is not included. The two runs go side by side on the cores
        (:mod:`popbal.numerics.solver_threads`).
    n_snapshots : int
        Number of stored, equally spaced snapshots (≥ 2, including t = 0 and ``t_end``).
    progress : bool
        Show a tqdm progress bar.

    Returns
    -------
    IntruderEvolution
        ``info`` holds the step, the number of steps and of factorisations, the
        solution grid's shape and the wall time.
    """
    field = require_field(field)
    t_end, dt, n_snapshots = require_time_stepping(t_end, dt, n_snapshots)
    params = resolve_model(model, c=c, tau=tau, closure=closure, scaling=scaling, segregation=segregation)
    scheme = solution_scheme(scheme)
    if isinstance(refinement, bool) or not isinstance(refinement, numbers.Integral) or refinement < 1:
        raise InputError(f"refinement must be an integer ≥ 1 (cells per field cell along each axis), got {refinement!r}")
    start_density = initial_density(field, initial)
    solution_field = field
    if refinement > 1:
        x_edges = subdivide_edges(field.grid.x_edges, np.full(field.shape[0], int(refinement)))[0]
        z_edges = subdivide_edges(field.grid.z_edges, np.full(field.shape[1], int(refinement)))[0]
        require_grid_memory((x_edges.size - 1, z_edges.size - 1), "evolve")
        solution_field = reconstructed_field(field, x_edges, z_edges)
    n_steps = max(1, int(np.ceil(t_end / dt - 1e-9)))
    step = t_end / n_steps
    snapshot_steps = np.unique(np.linspace(0, n_steps, int(n_snapshots)).round().astype(int))
    stepping = dict(size_ratio=size_ratio, params=params, scheme=scheme, n_steps=n_steps, step=step, snapshot_steps=snapshot_steps)
    # the estimate's second run beside the answer's (:mod:`popbal.numerics.solver_threads`)
    other_field, which = second_resolution_field(solution_field) if estimate_error else (None, None)
    runs = [(solution_field, progress)] + ([(other_field, False)] if other_field is not None else [])
    outcomes = map_in_threads(lambda task: _evolve_on(task[0], start_density, field.grid, progress=task[1], **stepping), runs)
    native, mass_error, run = outcomes[0]
    grid = solution_field.grid
    if refinement > 1:
        densities = np.array([remap_density(d, grid.x_edges, grid.z_edges, field.grid.x_edges, field.grid.z_edges) for d in native])
    else:
        densities = native
    estimates: list[ErrorEstimate] = []
    if other_field is not None:
        other = outcomes[1][0]
        order = scheme.order
        pairs = [(grid, native[i], other_field.grid, other[i]) for i in range(1, len(native))]
        estimates = [
            richardson_estimate(*(pair if which == "fine" else (pair[2], pair[3], pair[0], pair[1])), order=order, of=which)
            for pair in pairs
        ]
    return IntruderEvolution(
        field=field,
        size_ratio=float(size_ratio),
        params=params,
        times=snapshot_steps * step,
        densities=densities,
        mass_error=mass_error,
        info={
            "method": "backward Euler",
            "scheme": scheme.name,
            "dt": step,
            "n_steps": n_steps,
            "solution_shape": list(grid.shape),
            **run,
        },
        snapshot_estimates=estimates,
    )


def _evolve_on(
    solution_field: KinematicField,
    start_density: np.ndarray,
    start_grid: RectilinearGrid,
    *,
    size_ratio: float,
    params: SegregationModel,
    scheme: SolutionScheme,
    n_steps: int,
    step: float,
    snapshot_steps: np.ndarray,
    progress: bool,
) -> tuple[np.ndarray, float, dict[str, Any]]:
    """Backward-Euler steps on the grid of ``solution_field`` from ``start_density`` (1/m², on ``start_grid``).

    Returns the snapshots on the solution grid (nt, nx, nz; 1/m²), the largest
    ``|∫P dA − 1|`` and the run's factorisations and wall time.
    """
    grid = solution_field.grid
    start_density = remap_density(start_density, start_grid.x_edges, start_grid.z_edges, grid.x_edges, grid.z_edges)
    transport = IntruderTransport(solution_field)
    correction = None
    if isinstance(scheme, CorrectedScheme):
        low = transport.rates(size_ratio, params, scheme.positive_scheme)
        correction = CappedCorrection(low, transport.rates(size_ratio, params, scheme.higher_order_scheme), transport.active)
    else:
        low = transport.rates(size_ratio, params, scheme)
    area = grid.cell_area.ravel()[transport.active]
    mass = start_density.ravel()[transport.active] * area
    mass /= mass.sum()
    start = time.perf_counter()
    identity = sp.identity(transport.active.size, format="csc")

    def factorize(reference: np.ndarray) -> OrderedLU:
        generator = low.generator(transport.active) if correction is None else correction.generator(reference)[0]
        return OrderedLU().factorize(identity - step * generator)

    reference, lu, factorisations, refreshed = mass.copy(), factorize(mass), 1, 0
    snapshots = [mass.copy()]
    for n in tqdm(range(1, n_steps + 1), disable=not progress, desc=f"evolve s/s̄={size_ratio:g}", unit="step"):
        if correction is not None:
            moved = float(np.abs(mass - reference).sum())
            if correction_is_stale(moved, n - refreshed):
                reference, lu, refreshed = mass.copy(), factorize(mass), n
                factorisations += 1
        mass = lu.solve(mass)
        if n in snapshot_steps:
            snapshots.append(mass.copy())
    elapsed = time.perf_counter() - start
    native = np.zeros((len(snapshots), grid.mask.size))
    native[:, transport.active] = np.array(snapshots) / area
    totals = np.array([s.sum() for s in snapshots])
    run = {"factorisations": factorisations, "wall_time": elapsed}
    return native.reshape((len(snapshots),) + grid.shape), float(np.max(np.abs(totals - 1.0))), run
