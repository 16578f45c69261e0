"""popbal.verification: the exact power-law states and which models have them."""

from __future__ import annotations

import numpy as np
import pytest

from popbal import InputTypeError, PowerLawScaling, SegregationModel, ShearGravitySegregation
from popbal.closures import KineticStressDiffusivity, KineticStressSegregation
from popbal.fields.grid import RectilinearGrid
from popbal.verification import exact_intruder_density, power_law_density, power_law_exponent, rotating_cell_field


def test_the_exponent_follows_the_direction_closure_scaling_and_diffusivity() -> None:
    lower = SegregationModel(c=22.0, tau=0.02, segregation=KineticStressSegregation("lower"))
    higher = SegregationModel(c=22.0, tau=0.02, segregation=KineticStressSegregation("higher"))
    assert power_law_exponent(2.0, lower) == pytest.approx(-0.5 / (22.0 * 0.5 * 0.02), rel=1e-14)
    assert power_law_exponent(2.0, higher) == pytest.approx(-power_law_exponent(2.0, lower), rel=1e-14)
    ito = SegregationModel(c=22.0, tau=0.02, closure="ito", segregation=KineticStressSegregation("lower"))
    assert power_law_exponent(2.0, ito) == pytest.approx(power_law_exponent(2.0, lower) - 1.0, rel=1e-14)
    assert power_law_exponent(1.0, lower) == 0.0 and power_law_exponent(1.0, ito) == -1.0  # f = 1: no segregation
    # f = (1/s)^2 and D = f^0 τ p: n = −(1 − f)/(c τ)
    other = SegregationModel(
        c=22.0, tau=0.02, scaling=PowerLawScaling(2.0), diffusivity=KineticStressDiffusivity(0.0), segregation=lower.segregation
    )
    assert power_law_exponent(2.0, other) == pytest.approx(-0.75 / (22.0 * 0.02), rel=1e-14)


def test_models_without_a_power_law_state_are_refused() -> None:
    with pytest.raises(InputTypeError, match="KineticStressSegregation"):
        power_law_exponent(2.0, SegregationModel(segregation=ShearGravitySegregation(0.3)))


def test_the_exact_density_is_normalised_and_zero_outside_the_bed() -> None:
    grid = RectilinearGrid.uniform((4, 3), 0.2, 0.1)
    grid = RectilinearGrid(grid.x_edges, grid.z_edges, mask=np.arange(12).reshape(4, 3) % 5 != 0)
    pressure = np.linspace(1e-3, 2e-3, 12).reshape(4, 3)
    density = power_law_density(grid, pressure, -2.0)
    assert grid.integrate(density) == pytest.approx(1.0, rel=1e-14) and np.all(density[~grid.mask] == 0.0)
    ratio = density[grid.mask] / pressure[grid.mask] ** -2.0
    np.testing.assert_allclose(ratio, ratio[0], rtol=1e-13)


def test_the_rotating_cell_density_peaks_where_the_exponent_sends_it() -> None:
    field = rotating_cell_field((20, 10))
    model = SegregationModel(c=22.0, tau=0.02, segregation=KineticStressSegregation("lower"))
    large, small = exact_intruder_density(field, 2.0, model), exact_intruder_density(field, 0.5, model)
    centre = np.unravel_index(np.argmax(field.kinetic_pressure), field.shape)
    assert small[centre] == small.max() and large[centre] == large.min()  # small grains to higher p here
