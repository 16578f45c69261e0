"""2D steady states: well-mixed condition, an exact solution, the default-field attractor, masks."""

from __future__ import annotations

import numpy as np
import pytest
from analytic import LOWER

from popbal import KinematicField, RectilinearGrid, default_field, perpetual_avalanche, steady_intruder
from popbal.closures import SegregationModel
from popbal.fields.perpetual_avalanche import SPECIFICATION_PRESSURE
from popbal.statistics import l1_distance, peak_location
from popbal.verification import exact_intruder_density, observed_order, rotating_cell_field

C, TAU, RATIO = 22.0, 0.02, 2.0


def test_well_mixed_intruder_stays_uniform_on_default_field() -> None:
    field = default_field()
    density = steady_intruder(field, 1.0).density
    uniform = 1.0 / field.grid.integrate(np.ones(field.shape))
    assert np.max(np.abs(density / uniform - 1.0)) < 1e-12


def test_density_is_normalised_non_negative_and_size_resolved() -> None:
    field = perpetual_avalanche((62, 12))
    result = steady_intruder(field, [4.9, 1.2])
    assert result.density.shape == (62, 12, 2)
    np.testing.assert_allclose(result.total_probability(), 1.0, rtol=0, atol=1e-13)
    assert result.density.min() >= 0.0
    assert result.x.shape == (62,) and result.z.shape == (12,)
    for k, grid in enumerate(result.grids):
        native = result.native_densities[k]
        assert native.min() >= 0.0 and grid.integrate(native) == pytest.approx(1.0, abs=1e-13)
        assert grid.shape[0] * grid.shape[1] > field.grid.mask.size  # solved on its own, finer grid
        # the field-grid density is the conservative remap of the native one
        remapped = result.on_grid(field.grid.x_edges, field.grid.z_edges)[..., k]
        np.testing.assert_allclose(remapped, result.density[..., k], rtol=1e-12, atol=1e-9)
    assert all(e.relative_width <= 0.02 for e in result.error_estimate)


def exact_rotating_density(field: KinematicField, closure: str) -> np.ndarray:
    """``P ∝ p^n`` with ``n = −(1 − f)/(c f τ)``, less 1 for ito (f = 1/2)."""
    return exact_intruder_density(field, RATIO, SegregationModel(c=C, tau=TAU, closure=closure, segregation=LOWER))


@pytest.mark.parametrize("closure", ["fick", "ito"])
def test_exact_2d_steady_state_converges(closure: str) -> None:
    """Drift û = D∇Φ plus a divergence-free rotation along the level sets of Φ: P ∝ e^Φ."""
    sizes = np.array([16, 32, 64, 128])
    errors = []
    for n in sizes:
        field = rotating_cell_field((2 * int(n), int(n)))
        density = steady_intruder(field, RATIO, c=C, tau=TAU, closure=closure, segregation=LOWER).density
        errors.append(l1_distance(field.grid, density, exact_rotating_density(field, closure)))
    order = observed_order(1.0 / sizes, np.array(errors))
    finest = observed_order(1.0 / sizes[-2:], np.array(errors[-2:]))
    print(f"\n2D rotating cell, {closure}: L1 errors {np.array(errors)}, observed order {order:.3f} (finest pair {finest:.3f})")
    assert errors[-1] < 2e-3
    assert finest > 1.9


def test_large_intruders_collect_at_the_attracting_point() -> None:
    """MODEL.md §7: s/s̄ ≳ 3 collects near x ≈ 0.38 m, z ≈ 0.043 m on the default field."""
    field = default_field()
    x, z = peak_location(field.grid, steady_intruder(field, 4.9, resolution="field", scheme="exponential_fitting").density)
    assert x == pytest.approx(0.38, abs=0.01) and z == pytest.approx(0.043, abs=0.005)


def test_masked_bed_keeps_probability_inside() -> None:
    full = perpetual_avalanche((40, 10))
    mask = np.ones(full.shape, dtype=bool)
    mask[30:, 7:] = False  # a notch in the top right corner
    field = KinematicField.from_arrays(full.grid.x_edges, full.grid.z_edges, *full.cell_velocity, full.Kxx, full.Kxz, full.Kzz, mask=mask)
    result = steady_intruder(field, [3.4, 1.0])
    assert np.all(result.density[~mask] == 0.0)
    np.testing.assert_allclose(result.total_probability(), 1.0, atol=1e-13)
    uniform = result.select(1)[mask]
    assert np.max(np.abs(uniform / uniform.mean() - 1.0)) < 1e-12


def test_disconnected_mask_is_rejected() -> None:
    mask = np.ones((20, 6), dtype=bool)
    mask[10, :] = False
    grid = RectilinearGrid.uniform((20, 6), 0.2, 0.06, mask)
    p = np.full(grid.shape, 1e-3)
    field = KinematicField.from_stream_function(grid, np.zeros((21, 7)), p, 0 * p, p)
    with pytest.raises(ValueError, match="2 disconnected pieces.*not unique"):
        steady_intruder(field, 2.0)


@pytest.mark.parametrize("c, ratio", [(10.0, 4.9), (2.4, 3.4)])
def test_strongly_localised_densities_have_no_round_off_negatives(c: float, ratio: float) -> None:
    """Pinning a cell of tiny probability leaves −1e-16-level negatives; the solver re-pins at the peak."""
    density = steady_intruder(default_field(), ratio, c=c, resolution="field", scheme="exponential_fitting").density
    assert density.min() >= 0.0


@pytest.mark.parametrize(
    "pressure, segregation, too_wide",
    [({}, None, 1.4), (SPECIFICATION_PRESSURE, LOWER, 2.5)],
    ids=["default", "MODEL.md-section-7-towards-lower"],
)
def test_default_density_is_converged_at_the_papers_parameters(pressure, segregation, too_wide) -> None:
    """c = 22 1/s, τ = 1 ms: the default call gives the same widths (within 3 %) and centroid
    (within 1 mm) from 124 × 25 and 248 × 50 data, and its error estimate says ≤ 2 %; the old
    uniform-grid answer is far too wide (1.6× on the default field, 3.6× on MODEL.md §7's with
    the sign of before issue 12, where issue 11's checks are kept)."""
    moments = []
    for shape in [(124, 25), (248, 50)]:
        result = steady_intruder(perpetual_avalanche(shape, **pressure), 4.9, segregation=segregation)
        assert result.error_estimate.relative_width <= 0.02
        moments.append(result.moments().as_array())
    coarse, fine = moments
    assert np.all(np.abs(coarse[:2] - fine[:2]) < 1e-3)
    assert np.all(np.abs(coarse[2:] / fine[2:] - 1.0) < 0.03)
    old = steady_intruder(
        perpetual_avalanche((248, 50), **pressure),
        4.9,
        resolution="field",
        scheme="exponential_fitting",
        estimate_error=False,
        segregation=segregation,
    )
    assert old.moments().std_x > too_wide * fine[2]
