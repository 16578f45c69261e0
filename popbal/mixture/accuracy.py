"""Error estimates of steady class maps from a second resolution (Richardson)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from popbal.fields.kinematic import KinematicField
from popbal.fields.reconstruction import reconstructed_field, subdivide_edges
from popbal.mixture.results import MixtureComposition
from popbal.solvers.accuracy import ErrorEstimate, richardson_estimate
from popbal.solvers.adaptive import every_other_edge

#: A grid is coarsened for the estimate only if the coarse grid keeps at least this many cells along each axis.
MIN_COARSE_CELLS = 4


def class_density(state: MixtureComposition, k: int) -> np.ndarray:
    """Map of class k as a density, ``φ_k / ∫ φ_k dA`` (1/m², zero outside the bed)."""
    grid = state.field.grid
    phi = np.where(grid.mask, state.phi[..., k], 0.0)
    return phi / grid.integrate(phi)


def second_field(field: KinematicField) -> tuple[KinematicField, str]:
    """The kinematics for the second solve, and which solution the estimate is for.

    Without a mask, the grid twice as coarse (every other edge) along each axis
    that keeps at least :data:`MIN_COARSE_CELLS` cells (``"fine"``: the given
    field's solution is the finer of the pair; a column of one cell keeps its
    width). With a mask, or too few cells, the grid twice as fine (``"coarse"``): a
    masked bed cannot be coarsened across its mask edges.
    """
    grid = field.grid
    coarse = [every_other_edge(e) if e.size - 1 >= 2 * MIN_COARSE_CELLS else e for e in (grid.x_edges, grid.z_edges)]
    if grid.mask.all() and any(c.size < e.size for c, e in zip(coarse, (grid.x_edges, grid.z_edges), strict=True)):
        return reconstructed_field(field, *coarse), "fine"
    nx, nz = field.shape
    x = subdivide_edges(grid.x_edges, np.full(nx, 2))[0]
    z = subdivide_edges(grid.z_edges, np.full(nz, 2))[0]
    return reconstructed_field(field, x, z), "coarse"


def mixture_error_estimates(
    state: MixtureComposition, solve: Callable[[KinematicField], MixtureComposition], order: float
) -> list[ErrorEstimate]:
    """Richardson estimate of every class map's error from ``solve`` on a second resolution (:func:`second_field`).

    Parameters
    ----------
    state : MixtureComposition
        The solution whose error is estimated.
    solve : callable
        Solves the same problem (classes, bed fractions, model, scheme) on another field.
    order : float
        Convergence order of the scheme (2 for the corrected scheme, 1 for exponential fitting).
    """
    other_field, which = second_field(state.field)
    other = solve(other_field)
    fine, coarse = (state, other) if which == "fine" else (other, state)
    return [
        richardson_estimate(fine.field.grid, class_density(fine, k), coarse.field.grid, class_density(coarse, k), order=order, of=which)
        for k in range(state.phi.shape[-1])
    ]
