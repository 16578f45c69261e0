"""Implicit (backward Euler) time stepping of the intruder equation."""

from __future__ import annotations

import time
from dataclasses import dataclass
from dataclasses import field as dataclass_field
from typing import Any

import numpy as np
import scipy.sparse as sp
from tqdm.auto import tqdm

from popbal.checks import require_time_stepping
from popbal.closures import (
    DEFAULT_CORRELATION_TIME,
    DEFAULT_DRAG_RATE,
    Closure,
    SegregationClosure,
    SegregationParameters,
    StressScaling,
)
from popbal.fields.kinematic import KinematicField
from popbal.operator.transport import IntruderTransport
from popbal.solvers.arguments import require_field, segregation_parameters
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
    n_snapshots: int = 11,
    progress: bool = False,
) -> IntruderEvolution:
    """Advance the intruder density from ``initial`` to ``t_end`` by backward Euler.

    Each step solves ``(I − Δt Q) m^{n+1} = m^n`` with one LU factorisation
    reused for all steps. ``I − Δt Q`` is an M-matrix whose columns sum to one, so
    every step conserves probability and keeps it non-negative. First order in Δt.

    Parameters
    ----------
    field : KinematicField
    size_ratio : float
        Intruder size s/s̄ (> 0).
    t_end : float
        Duration of flow, s (> 0).
    initial : "uniform" or ndarray, shape (nx, nz)
        Initial density; renormalised.
    dt : float
        Step, s; shortened so that a whole number of steps reaches ``t_end``.
    c, tau, closure, scaling, segregation
        As in :func:`popbal.steady_intruder`.
    n_snapshots : int
        Number of stored, equally spaced snapshots (≥ 2, including t = 0 and ``t_end``).
    progress : bool
        Show a tqdm progress bar.

    Returns
    -------
    IntruderEvolution
    """
    field = require_field(field)
    t_end, dt, n_snapshots = require_time_stepping(t_end, dt, n_snapshots)
    params = segregation_parameters(c, tau, closure, scaling, segregation)
    transport = IntruderTransport(field)
    generator = transport.generator(size_ratio, params)
    area = field.grid.cell_area.ravel()[transport.active]
    mass = initial_density(field, initial).ravel()[transport.active] * area

    n_steps = max(1, int(np.ceil(t_end / dt - 1e-9)))
    step = t_end / n_steps
    start = time.perf_counter()
    lu = OrderedLU().factorize(sp.identity(generator.shape[0], format="csc") - step * generator)
    snapshot_steps = np.unique(np.linspace(0, n_steps, int(n_snapshots)).round().astype(int))
    snapshots = [mass.copy()]
    for n in tqdm(range(1, n_steps + 1), disable=not progress, desc=f"evolve s/s̄={size_ratio:g}", unit="step"):
        mass = lu.solve(mass)
        if n in snapshot_steps:
            snapshots.append(mass.copy())
    elapsed = time.perf_counter() - start

    densities = np.zeros((len(snapshots),) + field.shape)
    flat = densities.reshape(len(snapshots), -1)
    flat[:, transport.active] = np.array(snapshots) / area
    totals = np.array([s.sum() for s in snapshots])
    return IntruderEvolution(
        field=field,
        size_ratio=float(size_ratio),
        params=params,
        times=snapshot_steps * step,
        densities=densities,
        mass_error=float(np.max(np.abs(totals - 1.0))),
        info={"method": "backward Euler", "dt": step, "n_steps": n_steps, "wall_time": elapsed},
    )
