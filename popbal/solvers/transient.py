"""Implicit (backward Euler) time stepping of the intruder equation."""

from __future__ import annotations

import numbers
import time
from dataclasses import dataclass
from dataclasses import field as dataclass_field
from typing import Any

import numpy as np
import scipy.sparse as sp
from tqdm.auto import tqdm

from popbal.checks import require_choice, require_time_stepping
from popbal.closures import (
    DEFAULT_CORRELATION_TIME,
    DEFAULT_DRAG_RATE,
    Closure,
    SegregationClosure,
    SegregationParameters,
    StressScaling,
)
from popbal.fields.kinematic import KinematicField
from popbal.fields.reconstruction import reconstructed_field, subdivide_edges
from popbal.fields.remap import remap_density
from popbal.memory import require_grid_memory
from popbal.operator import CentralDifferencing
from popbal.operator.transport import IntruderTransport
from popbal.solvers.arguments import require_field, segregation_parameters
from popbal.solvers.corrected import CappedCorrection
from popbal.solvers.initial import initial_density
from popbal.solvers.results import OnField
from popbal.solvers.sparse_lu import OrderedLU

#: Default implicit step, s: 2 000 steps for the paper's 100 s of flow.
DEFAULT_TIME_STEP = 0.05


@dataclass(eq=False)
class IntruderEvolution(OnField):
    """Intruder density over time.

    Attributes
    ----------
    field : KinematicField
    size_ratio : float
        s/s̄.
    params : SegregationParameters
    times : ndarray, shape (nt,)
        Snapshot times, s (the first is 0, the last ``t_end``).
    densities : ndarray, shape (nt, nx, nz)
        P at each snapshot, 1/m².
    mass_error : float
        Largest |∫ P dA − 1| over the snapshots.
    info : dict
        Step size, number of steps, wall time.
    """

    field: KinematicField
    size_ratio: float
    params: SegregationParameters
    times: np.ndarray
    densities: np.ndarray
    mass_error: float
    info: dict[str, Any] = dataclass_field(default_factory=dict)

    @property
    def density(self) -> np.ndarray:
        """Density at ``t_end``, 1/m², shape (nx, nz)."""
        return self.densities[-1]


#: Transient face schemes: exponential fitting (first order at high cell Péclet number) or the
#: capped central correction of :mod:`popbal.solvers.corrected` (second order, non-negative).
TRANSIENT_SCHEMES = ("exponential_fitting", "corrected")

#: The corrected scheme's rates are those of the density at the last refresh; they are refreshed
#: (and the step matrix refactorised) when the density has moved this far from it in L1 ...
CORRECTION_REFRESH = 0.01
#: ... or, after this many steps, when it has moved at all (beyond round-off): so that a run that
#: settles converges to the corrected scheme's own steady state, not to one of lagged rates.
CORRECTION_REFRESH_STEPS = 20
#: L1 change below which the density counts as unchanged (round-off of the steps).
SETTLED = 1e-12


def evolve_intruder(
    field: KinematicField,
    size_ratio: float,
    t_end: float,
    initial: str | np.ndarray = "uniform",
    *,
    dt: float = DEFAULT_TIME_STEP,
    c: float = DEFAULT_DRAG_RATE,
    tau: float = DEFAULT_CORRELATION_TIME,
    closure: Closure = "fick",
    scaling: StressScaling | None = None,
    segregation: SegregationClosure | None = None,
    scheme: str = "corrected",
    refinement: int = 1,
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
    density has moved by :data:`CORRECTION_REFRESH` in L1, and at least every
    :data:`CORRECTION_REFRESH_STEPS` steps while it still moves, so that a settling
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
    c, tau, closure, scaling, segregation
        As in :func:`popbal.steady_intruder`.
    scheme : {"corrected", "exponential_fitting"}
        Face scheme (see above); ``corrected`` by default.
    refinement : int
        Cells of the solution grid per field cell along each axis (≥ 1).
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
    params = segregation_parameters(c, tau, closure, scaling, segregation)
    require_choice("scheme", scheme, TRANSIENT_SCHEMES)
    if isinstance(refinement, bool) or not isinstance(refinement, numbers.Integral) or refinement < 1:
        raise ValueError(f"refinement must be an integer ≥ 1 (cells per field cell along each axis), got {refinement!r}")
    start_density = initial_density(field, initial)
    solution_field = field
    if refinement > 1:
        x_edges = subdivide_edges(field.grid.x_edges, np.full(field.shape[0], int(refinement)))[0]
        z_edges = subdivide_edges(field.grid.z_edges, np.full(field.shape[1], int(refinement)))[0]
        require_grid_memory((x_edges.size - 1, z_edges.size - 1), "evolve")
        solution_field = reconstructed_field(field, x_edges, z_edges)
        start_density = remap_density(start_density, field.grid.x_edges, field.grid.z_edges, x_edges, z_edges)
    transport = IntruderTransport(solution_field)
    low = transport.rates(size_ratio, params)
    correction = None
    if scheme == "corrected":
        correction = CappedCorrection(low, transport.rates(size_ratio, params, CentralDifferencing()), transport.active)
    area = solution_field.grid.cell_area.ravel()[transport.active]
    mass = start_density.ravel()[transport.active] * area
    mass /= mass.sum()

    n_steps = max(1, int(np.ceil(t_end / dt - 1e-9)))
    step = t_end / n_steps
    start = time.perf_counter()
    identity = sp.identity(transport.active.size, format="csc")

    def factorize(reference: np.ndarray) -> OrderedLU:
        generator = low.generator(transport.active) if correction is None else correction.generator(reference)[0]
        return OrderedLU().factorize(identity - step * generator)

    reference, lu, factorizations, refreshed = mass.copy(), factorize(mass), 1, 0
    snapshot_steps = np.unique(np.linspace(0, n_steps, int(n_snapshots)).round().astype(int))
    snapshots = [mass.copy()]
    for n in tqdm(range(1, n_steps + 1), disable=not progress, desc=f"evolve s/s̄={size_ratio:g}", unit="step"):
        if correction is not None:
            moved = float(np.abs(mass - reference).sum())
            if moved > CORRECTION_REFRESH or (n - refreshed >= CORRECTION_REFRESH_STEPS and moved > SETTLED):
                reference, lu, refreshed = mass.copy(), factorize(mass), n
                factorizations += 1
        mass = lu.solve(mass)
        if n in snapshot_steps:
            snapshots.append(mass.copy())
    elapsed = time.perf_counter() - start

    grid = solution_field.grid
    native = np.zeros((len(snapshots), grid.mask.size))
    native[:, transport.active] = np.array(snapshots) / area
    native = native.reshape((len(snapshots),) + grid.shape)
    if refinement > 1:
        densities = np.array(
            [remap_density(d, grid.x_edges, grid.z_edges, field.grid.x_edges, field.grid.z_edges) for d in native]
        )
    else:
        densities = native
    totals = np.array([s.sum() for s in snapshots])
    return IntruderEvolution(
        field=field,
        size_ratio=float(size_ratio),
        params=params,
        times=snapshot_steps * step,
        densities=densities,
        mass_error=float(np.max(np.abs(totals - 1.0))),
        info={
            "method": "backward Euler",
            "scheme": scheme,
            "dt": step,
            "n_steps": n_steps,
            "factorizations": factorizations,
            "solution_shape": list(grid.shape),
            "wall_time": elapsed,
        },
    )
