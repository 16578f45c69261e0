"""Steady mixtures: intruder limit, exact 1D column states, direction, conservation and bounds."""

from __future__ import annotations

import numpy as np
import pytest
from analytic import check_column_estimates

from popbal import KinematicField, default_field, perpetual_avalanche, steady_intruder
from popbal.closures import HarmonicScaling, KineticStressSegregation, PowerLawScaling, SegregationModel
from popbal.mixture import size_classes, steady_mixture
from popbal.mixture.column import (
    closed_form_fractions,
    exact_column_fractions,
    exact_column_inventories,
    zero_flux_states,
)
from popbal.solvers.adaptive import solve_on_grid
from popbal.statistics import l1_distance
from popbal.verification import column_field, observed_order

C, TAU, DEPTH = 22.0, 0.02, 0.1  # τ as in the intruder column tests: a moderate segregation over the column


def falling_pressure(z: np.ndarray) -> np.ndarray:
    """Kinetic pressure that falls with height, m²/s²."""
    return 5e-3 * np.exp(-z / 0.04)


@pytest.fixture(scope="module")
def small_field() -> KinematicField:
    return perpetual_avalanche((62, 12))


@pytest.mark.parametrize("scheme", ["exponential_fitting", "corrected"])
@pytest.mark.parametrize("ratio", [0.5, 2.0, 3.4])
def test_a_class_of_tiny_inventory_is_the_intruder(small_field: KinematicField, ratio: float, scheme: str) -> None:
    """Both corrected Picard iterations are run to a distance of 1e-8 from their fixed points."""
    state = steady_mixture(
        small_field, [1.0, ratio], [1.0 - 1e-6, 1e-6], scheme=scheme, estimate_error=False, picard_tolerance=1e-8, resolution="field"
    )
    grid = small_field.grid
    density = state.select(1) / grid.integrate(state.select(1))
    if scheme == "corrected":
        solve = solve_on_grid(small_field, ratio, SegregationModel(), scheme, max_iterations=2000, picard_tolerance=1e-10)
        intruder = solve.density
    else:
        intruder = steady_intruder(small_field, ratio, resolution="field", scheme=scheme).density
    distance = l1_distance(grid, density, intruder)
    print(f"\nintruder limit, s/s̄ = {ratio}, {scheme}: relative L1 distance {distance:.2e}")
    assert distance < 1e-4  # the distance is O(inventory) = O(1e-6)


def column_errors(sizes: np.ndarray, reference: np.ndarray, diffusion: str, cells: np.ndarray, **closures) -> np.ndarray:
    """Mean |φ − φ_exact| over cells and classes of the discrete column state with the exact inventories."""
    errors = []
    for n in cells:
        field = column_field(falling_pressure, int(n), DEPTH)
        inventories = exact_column_inventories(
            field.grid.z_edges, falling_pressure, sizes, reference, DEPTH / 2, C, TAU, diffusion, **closures
        )
        state = steady_mixture(field, sizes, inventories / DEPTH, c=C, tau=TAU, diffusion=diffusion, resolution="field", **closures)
        exact = exact_column_fractions(field.z, falling_pressure, sizes, reference, DEPTH / 2, C, TAU, diffusion, **closures)
        errors.append(np.mean(np.abs(state.phi[0] - exact)))
        assert state.sum_error < 1e-12 and state.inventory_error.max() < 1e-12
    return np.array(errors)


BIDISPERSE = ([1.0, 2.0], [0.5, 0.5])
TRIDISPERSE = ([1.0, 1.5, 2.5], [0.3, 0.4, 0.3])
COLUMN_CASES = {
    # harmonic scaling and fick: closed forms
    "bidisperse-class-fick-lower": (BIDISPERSE, "class", "fick", HarmonicScaling(), "lower"),
    "bidisperse-common-fick-lower": (BIDISPERSE, "common", "fick", HarmonicScaling(), "lower"),
    "tridisperse-class-fick-higher": (TRIDISPERSE, "class", "fick", HarmonicScaling(), "higher"),
    "tridisperse-common-fick-higher": (TRIDISPERSE, "common", "fick", HarmonicScaling(), "higher"),
    # ito and power laws: the zero-flux ODE in ln p
    "bidisperse-class-ito-lower": (BIDISPERSE, "class", "ito", HarmonicScaling(), "lower"),
    "tridisperse-common-ito-higher": (TRIDISPERSE, "common", "ito", HarmonicScaling(), "higher"),
    "tridisperse-class-fick-power0.5-lower": (TRIDISPERSE, "class", "fick", PowerLawScaling(0.5), "lower"),
    "bidisperse-common-fick-power1.5-higher": (BIDISPERSE, "common", "fick", PowerLawScaling(1.5), "higher"),
    "tridisperse-class-ito-power1.5-higher": (TRIDISPERSE, "class", "ito", PowerLawScaling(1.5), "higher"),
}


@pytest.mark.parametrize("case", COLUMN_CASES)
def test_column_converges_to_the_exact_zero_flux_state(case: str) -> None:
    (sizes, reference), diffusion, closure, scaling, towards = COLUMN_CASES[case]
    cells = np.array([10, 20, 40, 80, 160])
    closures = {"closure": closure, "scaling": scaling, "segregation": KineticStressSegregation(towards)}
    errors = column_errors(np.array(sizes), np.array(reference), diffusion, cells, **closures)
    order = observed_order(1.0 / cells, errors)
    print(f"\ncolumn {case}: errors {errors}, observed order {order:.3f}")
    assert order > 1.9  # exponential fitting with face-centred coefficients: second order
    assert errors[-1] < 1e-5


@pytest.mark.parametrize("towards", ["lower", "higher"])
@pytest.mark.parametrize("diffusion", ["class", "common"])
def test_zero_flux_ode_reproduces_the_closed_forms(diffusion: str, towards: str) -> None:
    z = np.linspace(0.0, DEPTH, 41)
    sizes, reference = np.array(TRIDISPERSE[0]), np.array(TRIDISPERSE[1])
    segregation = KineticStressSegregation(towards)
    closed = closed_form_fractions(z, falling_pressure, sizes, reference, DEPTH / 3, C, TAU, diffusion, segregation)
    log_p = np.log(falling_pressure(z))
    beta = segregation.coefficient(C)
    ode = zero_flux_states(
        log_p, sizes, reference, float(np.log(falling_pressure(DEPTH / 3))), beta, TAU, diffusion, "fick",
        HarmonicScaling(),
    )  # fmt: skip
    assert np.abs(closed - reference).max() > 0.1  # a strongly segregated column
    np.testing.assert_allclose(ode, closed, rtol=0, atol=1e-10)  # ODE tolerance 1e-12 over ~40 e-foldings of φ_k


@pytest.mark.parametrize(("towards", "rising"), [("lower", True), ("higher", False)])
@pytest.mark.parametrize("diffusion", ["class", "common"])
def test_mean_size_follows_the_direction_where_kinetic_pressure_falls(diffusion: str, towards: str, rising: bool) -> None:
    field = column_field(falling_pressure, 40, DEPTH)
    state = steady_mixture(
        field,
        size_classes(lognormal=(1.0, 0.3), n=5),
        c=C,
        tau=TAU,
        diffusion=diffusion,
        segregation=KineticStressSegregation(towards),
        resolution="field",
    )
    sign = 1.0 if rising else -1.0
    assert np.all(sign * np.diff(state.mean_size[0]) > 0)
    assert np.all(sign * np.diff(state.harmonic_mean_size[0]) > 0)
    assert np.all(sign * np.diff(state.select(4)[0]) > 0) and np.all(sign * np.diff(state.select(0)[0]) < 0)


def test_bad_segregation_and_closure_arguments_are_refused(small_field: KinematicField) -> None:
    with pytest.raises(TypeError, match="segregation must be a segregation closure"):
        steady_mixture(small_field, [1.0, 2.0], [0.5, 0.5], segregation="higher", resolution="field")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="unknown closure"):
        steady_mixture(small_field, [1.0, 2.0], [0.5, 0.5], closure="stratonovich", resolution="field")  # type: ignore[arg-type]


def test_conservation_and_bounds_on_a_masked_stretched_grid() -> None:
    """A projected field on a non-uniform grid with a hole: Σφ = 1 to the field's own divergence (~1e-13)."""
    x_edges = np.concatenate([np.linspace(0, 0.2, 16), np.linspace(0.2, 0.496, 26)[1:]])
    z_edges = DEPTH * np.linspace(0, 1, 11) ** 1.3
    x = 0.5 * (x_edges[1:] + x_edges[:-1])
    z = 0.5 * (z_edges[1:] + z_edges[:-1])
    X, Z = np.meshgrid(x, z, indexing="ij")
    p = falling_pressure(Z)
    field = KinematicField.from_arrays(
        x_edges,
        z_edges,
        -0.1 * np.sin(np.pi * X / 0.496) * np.cos(np.pi * Z / DEPTH),
        0.05 * np.cos(np.pi * X / 0.496) * np.sin(np.pi * Z / DEPTH),
        p,
        0 * p,
        p,
        mask=~((X > 0.2) & (X < 0.3) & (Z > 0.06)),
    )
    state = steady_mixture(field, [1.0, 2.0, 4.0], [0.3, 0.3, 0.4], resolution="field")
    assert state.inventory_error.max() < 1e-12
    assert state.sum_error < 1e-12
    assert state.min_fraction > 0
    assert np.all(state.phi[~field.mask] == 0) and np.all(np.isnan(state.mean_size[~field.mask]))


def test_bidisperse_state_on_the_paper_cell(small_field: KinematicField) -> None:
    state = steady_mixture(small_field, [1.0, 2.0], [0.5, 0.5], resolution="field")
    print(f"\nbidisperse 62 × 12: {state.iterations} Newton steps, residual {state.residual:.1e}, {state.diagnostics()}")
    assert state.residual < 1e-13
    assert state.inventory_error.max() < 1e-12 and state.sum_error < 1e-12 and state.min_fraction > 0
    np.testing.assert_allclose(state.inventories, 0.5 * small_field.grid.cell_area.sum(), rtol=1e-12)
    # large grains collect in a band at mid-depth, around the zero-velocity line of the recirculation;
    # small grains at the agitated belt and at the free surface
    profile = state.mean_size.mean(axis=0)
    assert 0.03 < small_field.z[np.argmax(profile)] < 0.07
    assert profile.max() > 1.5 > max(profile[0], profile[-1])


def test_one_class_stays_uniform(small_field: KinematicField) -> None:
    state = steady_mixture(small_field, [1.0], [1.0], resolution="field")
    np.testing.assert_allclose(state.phi[small_field.mask], 1.0, rtol=0, atol=1e-14)


@pytest.mark.slow
@pytest.mark.parametrize("classes", [size_classes([1.0, 2.0], [0.5, 0.5]), size_classes(lognormal=(1.0, 0.3), n=8)])
def test_steady_mixtures_on_the_default_field(classes) -> None:
    """The validation cases of ``validation/mixture_maps.py`` (about 10 s together)."""
    state = steady_mixture(default_field(), classes, resolution="field")
    assert state.residual < 1e-13
    assert state.inventory_error.max() < 1e-12 and state.sum_error < 1e-12 and state.min_fraction > 0


@pytest.mark.parametrize("scheme", ["corrected", "exponential_fitting"])
def test_error_estimate_bounds_the_column_error_within_a_factor_of_three(scheme: str) -> None:
    """The per-class L1 estimate (second solve on the column twice as coarse) against the exact zero-flux state."""
    sizes, reference = np.array(TRIDISPERSE[0]), np.array(TRIDISPERSE[1])
    closures = {"segregation": KineticStressSegregation("higher")}
    field = column_field(falling_pressure, 20, DEPTH)
    z = field.grid.z_edges
    exact_model = (falling_pressure, sizes, reference, DEPTH / 2, C, TAU, "class")
    inventories = exact_column_inventories(z, *exact_model, **closures)
    state = steady_mixture(field, sizes, inventories / DEPTH, c=C, tau=TAU, scheme=scheme, resolution="field", **closures)
    cells = np.array([exact_column_inventories(z[j : j + 2], *exact_model, **closures) for j in range(field.shape[1])])
    check_column_estimates(state.phi[0], cells / np.diff(z)[:, None], z, state.error_estimate, scheme)
