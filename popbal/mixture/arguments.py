"""Validation of the arguments shared by the mixture solvers."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from popbal.checks import require_choice, require_finite, require_positive, require_shape
from popbal.fields.kinematic import KinematicField
from popbal.mixture.exchange import DIFFUSION_OPTIONS, MixtureExchange
from popbal.mixture.geometry import MixtureGeometry
from popbal.mixture.newton import MixtureNewton
from popbal.mixture.results import MixtureParameters
from popbal.mixture.size_classes import SizeClasses, size_classes

#: Largest |Σ_k φ_k − 1| accepted in a cell of an initial composition.
INITIAL_SUM_TOLERANCE = 1e-12


def mixture_parameters(c: float, tau: float, diffusion: str) -> MixtureParameters:
    """Validated c > 0 (1/s), τ > 0 (s) and diffusion option."""
    require_choice("diffusion", diffusion, DIFFUSION_OPTIONS)
    return MixtureParameters(
        require_positive("c (drag rate)", c), require_positive("tau (correlation time)", tau), diffusion
    )


def mixture_classes(
    sizes: SizeClasses | Sequence[float] | np.ndarray, fractions: Sequence[float] | np.ndarray | None
) -> SizeClasses:
    """Size classes from a :class:`SizeClasses` or from explicit sizes and bed fractions."""
    if isinstance(sizes, SizeClasses):
        if fractions is not None:
            raise ValueError("give fractions only with explicit sizes, not with SizeClasses")
        return sizes
    if fractions is None:
        raise ValueError("explicit sizes need their volume fractions")
    return size_classes(sizes, fractions)


def initial_composition(
    geometry: MixtureGeometry,
    sizes: SizeClasses | Sequence[float] | np.ndarray,
    fractions: Sequence[float] | np.ndarray | None,
) -> tuple[SizeClasses, np.ndarray]:
    """Size classes and the initial fractions (N, n_cells) of the active cells.

    ``fractions`` of shape (N,) (or a :class:`SizeClasses` as ``sizes``) gives a
    well-mixed bed; an array of shape (nx, nz, N) is an initial state φ, which
    must be non-negative with ``Σ_k φ_k = 1`` (to 1e-12) in every active cell.
    """
    if fractions is not None and np.ndim(fractions) == 3:
        array = np.asarray(fractions, dtype=float)
        n = np.size(sizes.sizes if isinstance(sizes, SizeClasses) else sizes)
        require_shape("initial fractions", array, geometry.field.shape + (n,))
        phi = geometry.from_grid(array)
        require_finite("initial fractions (in active cells)", phi)
        if np.any(phi < 0):
            raise ValueError("initial fractions must be non-negative")
        excess = float(np.max(np.abs(phi.sum(axis=0) - 1.0)))
        if excess > INITIAL_SUM_TOLERANCE:
            raise ValueError(f"initial fractions must sum to 1 in every active cell (worst |Σφ − 1| = {excess:.1e})")
        bed = phi @ geometry.volume / geometry.volume.sum()
        classes = mixture_classes(sizes.sizes if isinstance(sizes, SizeClasses) else sizes, bed)
        return classes, phi
    classes = mixture_classes(sizes, fractions)
    return classes, np.repeat(classes.fractions[:, None], geometry.n_cells, axis=1)


def mixture_problem(
    field: KinematicField,
    sizes: SizeClasses | Sequence[float] | np.ndarray,
    fractions: Sequence[float] | np.ndarray | None,
    c: float,
    tau: float,
    diffusion: str,
) -> tuple[MixtureParameters, MixtureGeometry, SizeClasses, np.ndarray, MixtureNewton]:
    """Validated parameters, geometry, classes, initial φ (N, n_active) and the Newton system.

    The class inventories are fixed by the initial composition.
    """
    params = mixture_parameters(c, tau, diffusion)
    geometry = MixtureGeometry.from_field(field)
    classes, phi = initial_composition(geometry, sizes, fractions)
    exchange = MixtureExchange(geometry, classes.sizes, params.c, params.tau, params.diffusion)  # type: ignore[arg-type]
    return params, geometry, classes, phi, MixtureNewton(exchange, phi @ geometry.volume)

