"""Exact steady intruder densities where the flow runs along the level sets of the kinetic pressure.

With ``K = p I``, kinetic-stress segregation ``û = β (1 − f) ∇p`` (β = ∓1/c,
:class:`~popbal.closures.KineticStressSegregation`) and the kinetic-stress diffusivity
``D = f^a τ p`` (:class:`~popbal.closures.KineticStressDiffusivity`), the zero-flux state is a
power of p:

- fick, ``P û = D ∇P``: ``∇ ln P = û / D``, so ``P ∝ p^n`` with ``n = β (1 − f) / (f^a τ)``;
- ito, ``P û = ∇(D P)``: ``D P ∝ p^n``, so ``P ∝ p^(n − 1)``.

A bulk flow along the level sets of p (a column at rest, the rotating cell of
:mod:`popbal.verification.fields`) leaves it the steady state of the whole equation.
"""

from __future__ import annotations

import numpy as np

from popbal.closures import KineticStressDiffusivity, KineticStressSegregation, SegregationModel
from popbal.errors import InputTypeError
from popbal.fields.grid import RectilinearGrid
from popbal.fields.kinematic import KinematicField


def power_law_exponent(size_ratio: float, model: SegregationModel) -> float:
    """The exponent n of the exact steady state ``P ∝ p^n`` of an intruder of size ``size_ratio · s̄``.

    Parameters
    ----------
    size_ratio : float
        Intruder size s/s̄ (> 0); ``f = model.intruder_fraction(size_ratio)``.
    model : SegregationModel
        Its segregation must be a :class:`~popbal.closures.KineticStressSegregation` and its
        diffusivity a :class:`~popbal.closures.KineticStressDiffusivity`; c (1/s), τ (s), the
        closure and the stress scaling are used.

    Returns
    -------
    float
        n (dimensionless): ``β (1 − f) / (f^a τ)``, less 1 for ``closure="ito"``.

    Raises
    ------
    InputTypeError
        For another segregation law or diffusivity, whose steady states are no power of p.

    Examples
    --------
    Large grains (s/s̄ = 2, f = 1/2) towards lower kinetic stress, c = 22 1/s, τ = 0.02 s:

    >>> from popbal.closures import KineticStressSegregation, SegregationModel
    >>> model = SegregationModel(c=22.0, tau=0.02, segregation=KineticStressSegregation("lower"))
    >>> round(power_law_exponent(2.0, model), 6)
    -2.272727
    >>> round(power_law_exponent(2.0, SegregationModel(c=22.0, tau=0.02, closure="ito", segregation=model.segregation)), 6)
    -3.272727
    """
    if not isinstance(model.segregation, KineticStressSegregation) or not isinstance(model.diffusivity, KineticStressDiffusivity):
        raise InputTypeError(
            "exact power-law states need KineticStressSegregation and KineticStressDiffusivity, got "
            f"{model.segregation!r} and {model.diffusivity!r}"
        )
    f = model.intruder_fraction(size_ratio)
    segregation = model.segregation.coefficient(model.c) * float(model.segregation.size_factor(f))
    exponent = segregation / (float(model.diffusivity.size_factor(f)) * model.tau)
    return exponent - (1.0 if model.closure == "ito" else 0.0)


def power_law_density(grid: RectilinearGrid, pressure: np.ndarray, exponent: float) -> np.ndarray:
    """``p^n`` at the cell centres, normalised to ``∫ P dA = 1`` over the active cells, 1/m².

    Parameters
    ----------
    grid : RectilinearGrid
    pressure : ndarray, shape (nx, nz)
        Kinetic pressure at the cell centres, m²/s² (> 0 in the active cells).
    exponent : float
        n (dimensionless).

    Returns
    -------
    ndarray, shape (nx, nz)
        Zero in inactive cells.

    Examples
    --------
    >>> grid = RectilinearGrid.uniform((4, 2), 0.2, 0.1)
    >>> density = power_law_density(grid, np.full((4, 2), 2e-3), -3.0)
    >>> round(float(grid.integrate(density)), 12), round(float(density[0, 0]), 9)
    (1.0, 50.0)
    """
    density = np.where(grid.mask, np.power(np.where(grid.mask, pressure, 1.0), exponent), 0.0)
    return density / grid.integrate(density)


def exact_intruder_density(field: KinematicField, size_ratio: float, model: SegregationModel) -> np.ndarray:
    """The exact steady density of an intruder on a field whose flow runs along the level sets of p, 1/m².

    ``P ∝ p^n`` (:func:`power_law_exponent`) at the cell centres of the field's grid,
    normalised on it (:func:`power_law_density`); exact for the fields of
    :mod:`popbal.verification.fields`.

    Parameters
    ----------
    field : KinematicField
        A field with ``K = p I`` and its flow along the level sets of p.
    size_ratio : float
        Intruder size s/s̄.
    model : SegregationModel
        As for :func:`power_law_exponent`.

    Returns
    -------
    ndarray, shape (nx, nz)

    Examples
    --------
    >>> from popbal.closures import KineticStressSegregation, SegregationModel
    >>> from popbal.verification import column_field
    >>> field = column_field(lambda z: 5e-3 * np.exp(-z / 0.04), 40)
    >>> model = SegregationModel(c=22.0, tau=0.02, segregation=KineticStressSegregation("lower"))
    >>> density = exact_intruder_density(field, 2.0, model)
    >>> round(float(field.grid.integrate(density)), 12), bool(density[0, -1] > density[0, 0])
    (1.0, True)
    """
    return power_law_density(field.grid, field.kinetic_pressure, power_law_exponent(size_ratio, model))
