"""Steady state of the intruder equation: the public entry point and the field-grid solve."""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Literal, get_args

import numpy as np

from popbal.checks import require_choice, require_positive
from popbal.closures import Closure, SegregationClosure, SegregationModel, StressScaling, resolve_model
from popbal.errors import InputError
from popbal.fields.kinematic import KinematicField, require_field
from popbal.fields.reconstruction import reconstructed_field, subdivide_edges
from popbal.fields.remap import remap_density
from popbal.numerics.accuracy import ErrorEstimate, richardson_estimate
from popbal.numerics.backends import SOLVERS, Solver, choose_solver, make_factorizer
from popbal.numerics.grid_design import DEFAULT_ACCURACY
from popbal.numerics.multilevel import multilevel_stationary_distribution
from popbal.numerics.solver_threads import map_in_threads
from popbal.numerics.stationary import relative_residual, stationary_distribution
from popbal.operator.schemes import ExponentialFitting, SolutionScheme, solution_scheme
from popbal.operator.transport import IntruderTransport
from popbal.solvers.adaptive import GridSolve, adaptive_steady, solve_on_grid
from popbal.solvers.arguments import size_ratio_array
from popbal.solvers.results import IntruderDensity
from popbal.threads import limited_threads

Resolution = Literal["auto", "field"]
RESOLUTIONS: tuple[str, ...] = get_args(Resolution)


@limited_threads
def steady_intruder(
    field: KinematicField,
    size_ratio: float | Sequence[float],
    *,
    c: float | None = None,
    tau: float | None = None,
    closure: Closure | None = None,
    scaling: StressScaling | None = None,
    segregation: SegregationClosure | None = None,
    model: SegregationModel | None = None,
    solver: Solver = "auto",
    resolution: Resolution = "auto",
    scheme: str | SolutionScheme = "corrected",
    accuracy: float = DEFAULT_ACCURACY,
    estimate_error: bool = True,
) -> IntruderDensity:
    """Steady position density of a single intruder, converged to the PDE's solution.

    By default each size is solved on a grid of its own that subdivides the field's
    cells where the probability lives (:mod:`popbal.solvers.adaptive`), with the
    kinematics rebuilt there, by a second-order scheme that keeps densities
    non-negative (:mod:`popbal.numerics.corrected`); the grid is refined until the
    Richardson estimate of the width error is below ``accuracy``.

    Parameters
    ----------
    field : KinematicField
        Bulk kinematics (e.g. :func:`popbal.default_field`).
    size_ratio : float or sequence of float
        Intruder size s/s̄ (> 0). A sequence gives a (nx, nz, ns) density.
    c, tau, closure, scaling, segregation : optional
        Model keywords, a convenience that builds a :class:`~popbal.SegregationModel`
        (drag rate c in 1/s, correlation time τ in s, ``"fick"`` or ``"ito"``, the
        stress scaling, the segregation law); unset ones take the model's defaults.
    model : SegregationModel, optional
        Every physical choice at once; not together with the model keywords.
    solver : {"auto", "superlu", "pardiso", "iterative"}
        ``superlu``: direct sparse LU (non-negative results). ``pardiso``: the optional
        pypardiso package. ``iterative``: aggregation cascade with ILU-GMRES, for grids
        whose LU does not fit in memory (``resolution="field"`` with exponential fitting
        only). ``auto``: SuperLU unless its estimated memory exceeds half the available memory.
    resolution : {"auto", "field"}
        ``auto``: a solution grid per size, refined to ``accuracy``. ``field``: the
        field's own grid (fast; not converged at high cell Péclet number).
    scheme : CorrectedScheme or ExponentialFitting, or their names
        ``"corrected"`` (:class:`~popbal.operator.CorrectedScheme`): second order,
        non-negative (default). ``"exponential_fitting"``: Scharfetter–Gummel alone
        (first order at high cell Péclet number).
    accuracy : float
        Largest estimated relative error of the widths (``resolution="auto"``).
    estimate_error : bool
        With ``resolution="field"``, also solve on the field's grid refined by 2 to
        estimate the error (4× the cost); ``resolution="auto"`` always estimates it.

    Returns
    -------
    IntruderDensity
        ``.density`` in 1/m² on the field's grid (conservative remap) with
        ``∫ density dA = 1``; ``.grids`` and ``.native_densities`` per size;
        ``.error_estimate``; ``.residual`` per size.

    Raises
    ------
    AccuracyNotReached
        If ``accuracy`` needs a grid beyond the memory budget.

    Examples
    --------
    >>> import popbal
    >>> result = popbal.steady_intruder(popbal.perpetual_avalanche((62, 12)), 3.4)
    >>> round(float(result.total_probability()[0]), 12)
    1.0
    >>> result.error_estimate.relative_width <= 0.02
    True
    """
    field = require_field(field)
    ratios, scalar = size_ratio_array(size_ratio)
    params = resolve_model(model, c=c, tau=tau, closure=closure, scaling=scaling, segregation=segregation)
    require_choice("resolution", resolution, RESOLUTIONS)
    scheme = solution_scheme(scheme)
    accuracy = require_positive("accuracy", accuracy)
    require_choice("solver", solver, SOLVERS)
    if resolution == "field" and isinstance(scheme, ExponentialFitting):
        result = _steady_on_field_grid(field, ratios, params, solver, scalar)
        if estimate_error:
            result.estimates.extend(_field_grid_estimate(result, scheme, k) for k in range(ratios.size))
        return result
    if solver == "iterative":
        raise InputError(
            "solver='iterative' (the aggregation cascade) serves only resolution='field' with "
            "scheme='exponential_fitting'; use solver='superlu' or 'auto' here, or ask for that solve"
        )
    solver = "superlu" if solver == "auto" else solver
    density = np.zeros(field.shape + (ratios.size,))
    residual, elapsed = np.zeros(ratios.size), np.zeros(ratios.size)
    info = {"method": solver, "scheme": scheme.name, "resolution": resolution, "levels": []}
    result = IntruderDensity(field, ratios, params, density, residual, elapsed, info, scalar)

    def solved(ratio: float) -> tuple[GridSolve, list, ErrorEstimate | None, float]:
        start = time.perf_counter()
        if resolution == "auto":
            solution = adaptive_steady(field, ratio, params, accuracy=accuracy, scheme=scheme, solver=solver)
            return solution.solve, solution.levels, solution.error_estimate, time.perf_counter() - start
        solve = solve_on_grid(field, ratio, params, scheme, solver=solver)
        return solve, [solve.info], None, time.perf_counter() - start

    # the sizes side by side on the cores (SuperLU releases the GIL; pypardiso's solver is one per process)
    outcomes = map_in_threads(solved, list(ratios)) if solver == "superlu" else [solved(ratio) for ratio in ratios]
    for k, (solve, levels, estimate, seconds) in enumerate(outcomes):
        if estimate is not None:
            result.estimates.append(estimate)
        elapsed[k] = seconds
        residual[k] = solve.residual
        result.grids.append(solve.grid)
        result.native_densities.append(solve.density)
        result.info["levels"].append(levels)
        density[..., k] = remap_density(solve.density, solve.grid.x_edges, solve.grid.z_edges, field.grid.x_edges, field.grid.z_edges)
        if resolution == "field" and estimate_error:
            result.estimates.append(_field_grid_estimate(result, scheme, k))
    return result


def _steady_on_field_grid(
    field: KinematicField, ratios: np.ndarray, params: SegregationModel, solver: str, scalar: bool
) -> IntruderDensity:
    """Exponential fitting on the field's own grid (direct, PARDISO or the multilevel solver)."""
    transport = IntruderTransport(field)
    area = field.grid.cell_area.ravel()[transport.active]
    solver = choose_solver(solver, int(transport.active.size))
    lu = make_factorizer(solver) if solver != "iterative" else None
    info: dict = {"method": solver, "scheme": "exponential_fitting", "resolution": "field"}
    density = np.zeros(field.shape + (ratios.size,))
    residual = np.zeros(ratios.size)
    elapsed = np.zeros(ratios.size)
    for k, ratio in enumerate(ratios):
        start = time.perf_counter()
        generator = transport.generator(ratio, params)
        if lu is None:
            mass, levels = multilevel_stationary_distribution(generator, field.grid)
            info.setdefault("levels", []).append(levels)
        else:
            mass = stationary_distribution(generator, lu)
        elapsed[k] = time.perf_counter() - start
        residual[k] = relative_residual(generator, mass)
        layer = np.zeros(field.grid.mask.size)
        layer[transport.active] = mass / area
        density[..., k] = layer.reshape(field.shape)
    grids = [field.grid] * ratios.size
    natives = [density[..., k] for k in range(ratios.size)]
    return IntruderDensity(field, ratios, params, density, residual, elapsed, info, scalar, grids, natives)


def _field_grid_estimate(result: IntruderDensity, scheme: SolutionScheme, k: int) -> ErrorEstimate:
    """Error of the k-th field-grid density from a second solve on the grid refined by 2."""
    field = result.field
    nx, nz = field.shape
    x_edges = subdivide_edges(field.grid.x_edges, np.full(nx, 2))[0]
    z_edges = subdivide_edges(field.grid.z_edges, np.full(nz, 2))[0]
    finer = reconstructed_field(field, x_edges, z_edges)
    fine = solve_on_grid(finer, float(result.size_ratios[k]), result.params, scheme)
    return richardson_estimate(fine.grid, fine.density, field.grid, result.native_densities[k], order=scheme.order, of="coarse")
