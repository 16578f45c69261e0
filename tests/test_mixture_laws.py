"""Every segregation law in a mixture: volume conserved, the intruder limit, sums of terms, and the
Gray–Thornton bidisperse profile as an exact state."""

from __future__ import annotations

from dataclasses import dataclass
from dataclasses import replace as dataclasses_replace

import numpy as np
import pytest
from scipy.optimize import brentq

import popbal
from popbal import (
    KineticStressDiffusivity,
    KineticStressSegregation,
    PressureGravitySegregation,
    SegregationModel,
    ShearGravitySegregation,
    steady_intruder,
    steady_mixture,
)
from popbal.closures import SegregationSum
from popbal.statistics import l1_distance
from popbal.verification import column_field, observed_order

FIELD_GRID = {"resolution": "field", "scheme": "exponential_fitting", "estimate_error": False}
LAWS = {
    "shear_gravity": ShearGravitySegregation(B=0.2),
    "pressure_gravity": PressureGravitySegregation(B=0.5, packing_fraction=0.6),
    "kinetic_stress+shear_gravity": SegregationSum((KineticStressSegregation(), ShearGravitySegregation(B=0.2))),
}


@pytest.fixture(scope="module")
def small_field() -> popbal.KinematicField:
    return popbal.perpetual_avalanche((62, 12))


@pytest.mark.parametrize("name", LAWS)
def test_every_law_drives_a_mixture_and_conserves_volume(small_field, name: str) -> None:
    state = steady_mixture(
        small_field, [1.0, 1.5, 2.5], [0.5, 0.3, 0.2], segregation=LAWS[name], tau=0.01, estimate_error=False, resolution="field"
    )
    assert state.sum_error < 1e-12 and state.inventory_error.max() < 1e-12 and state.phi.min() >= 0
    # it segregates: the largest class's share spans a range, not the bed fraction everywhere
    large = state.select(2)[small_field.mask]
    assert large.max() - large.min() > 0.05


@pytest.mark.parametrize("name", ["shear_gravity", "kinetic_stress+shear_gravity"])
def test_a_class_of_tiny_inventory_is_the_intruder_under_the_same_law(small_field, name: str) -> None:
    law, ratio = LAWS[name], 2.5
    options = {"scheme": "exponential_fitting", "estimate_error": False, "resolution": "field"}
    state = steady_mixture(small_field, [1.0, ratio], [1.0 - 1e-6, 1e-6], segregation=law, tau=0.01, **options)
    density = state.select(1) / small_field.grid.integrate(state.select(1))
    intruder = steady_intruder(small_field, ratio, segregation=law, tau=0.01, **FIELD_GRID).density
    # the distance is O(inventory) = O(1e-6): the bulk's harmonic mean moves by that much
    assert l1_distance(small_field.grid, density, intruder) < 1e-4


def test_opposite_terms_cancel_for_intruders_and_mixtures(small_field) -> None:
    """``higher + lower`` kinetic stress is no segregation: a uniform intruder density (fick) and a uniform mixture."""
    law = SegregationSum((KineticStressSegregation("higher"), KineticStressSegregation("lower")))
    density = steady_intruder(small_field, 4.9, segregation=law, **FIELD_GRID).density
    uniform = 1.0 / small_field.grid.integrate(np.ones(small_field.shape))
    np.testing.assert_allclose(density[small_field.mask], uniform, rtol=1e-9)
    state = steady_mixture(
        small_field, [1.0, 2.0], [0.6, 0.4], segregation=law, scheme="exponential_fitting", estimate_error=False, resolution="field"
    )
    np.testing.assert_allclose(state.select(1)[small_field.mask], 0.4, rtol=0, atol=1e-9)
    single = steady_intruder(small_field, 4.9, segregation=SegregationSum((KineticStressSegregation(),)), **FIELD_GRID)
    # a sum of one term is that term, to the arithmetic of one addition of zero
    np.testing.assert_allclose(single.density, steady_intruder(small_field, 4.9, **FIELD_GRID).density, rtol=1e-13, atol=0)


@dataclass(frozen=True)
class UniformShearGravity(ShearGravitySegregation):
    """The shear–gravity law with a uniform magnitude ``rate`` (m/s) in place of ``γ̇ s̄``: a column test closure."""

    rate: float = 1e-3

    def _magnitude(self, field: popbal.KinematicField) -> np.ndarray:
        return np.full(field.shape, self.rate)


DEPTH, PRESSURE, TAU = 0.1, 1e-3, 0.01  # m, m²/s², s: D = τ p = 1e-5 m²/s for every class
RATIO = 2.0


def gray_thornton(z: np.ndarray, rate: float, large_fraction: float) -> np.ndarray:
    """Exact large-grain fraction: ``φ' = q φ (1 − φ)``, ``q = B G ln R / D``, with the given inventory.

    With the size factor ``ln(s/s̄_H)`` the two classes' velocities differ by ``B G ln R`` whatever
    the composition, so the zero-flux balance ``φ_l φ_s (û_l − û_s) = D φ_l'`` is Gray and Thornton's logistic.
    """
    q = rate * np.log(RATIO) / (TAU * PRESSURE)

    def inventory(z0: float) -> float:
        return (np.logaddexp(0.0, q * (DEPTH - z0)) - np.logaddexp(0.0, -q * z0)) / q - large_fraction * DEPTH

    z0 = brentq(inventory, -DEPTH, 2 * DEPTH, xtol=1e-15)
    return 1.0 / (1.0 + np.exp(-q * (z - z0)))


def test_bidisperse_column_converges_to_the_gray_thornton_profile() -> None:
    law = UniformShearGravity(B=1.0, tilt=0.0, rate=2e-3)  # G along +z; q = 139 1/m, a 14 mm wide front
    model = SegregationModel(tau=TAU, segregation=law, diffusivity=KineticStressDiffusivity(size_exponent=0.0))
    cells = np.array([20, 40, 80, 160])
    errors = {}
    for scheme in ("exponential_fitting", "corrected"):
        errors[scheme] = []
        for n in cells:
            column = column_field(lambda z: np.full_like(z, PRESSURE), int(n), DEPTH)
            state = steady_mixture(column, [1.0, RATIO], [0.7, 0.3], model=model, scheme=scheme, estimate_error=False, resolution="field")
            assert state.sum_error < 1e-12 and state.inventory_error.max() < 1e-12
            # cell means of the exact profile by 4-point Gauss–Legendre, against the cell values
            nodes, weights = np.polynomial.legendre.leggauss(4)
            edges = column.grid.z_edges
            half = 0.5 * np.diff(edges)
            points = (0.5 * (edges[1:] + edges[:-1]))[:, None] + half[:, None] * nodes[None]
            exact = (gray_thornton(points, law.rate, 0.3) * weights).sum(axis=1) / 2.0
            errors[scheme].append(np.mean(np.abs(state.phi[0, :, 1] - exact)))
    orders = {scheme: observed_order(DEPTH / cells, np.array(e)) for scheme, e in errors.items()}
    print(f"\nGray–Thornton column: errors {errors}, observed orders {orders}")
    # measured: both second order (2.00); on this 1D column with uniform D exponential fitting is
    # itself second order and 3.4× more accurate than the corrected scheme (1.1e-5 against 3.7e-5 at 160 cells)
    for scheme in errors:
        assert errors[scheme][-1] < 1e-4 and orders[scheme] > 1.8, (scheme, errors[scheme], orders[scheme])


@pytest.mark.parametrize("rate", [2e-2, 1e-1])
def test_a_nearly_segregated_column_converges_steady_and_in_time(rate: float) -> None:
    """A Péclet number at which the tails of the exact profile fall below round-off.

    q·depth = 1390 and 6900 (the exact φ_l falls to e^-690 and e^-3470 below the front), on 27 cells of
    3.7 mm against a front 0.7 and 0.14 mm wide: Newton's updates there are of round-off size against
    fractions of 1e-21, and before the negligible-fraction rule they cut the pseudo-time step to zero
    (or the implicit step to 2e-5 s). The answer is the exact profile's cell means to the one cell that holds the front.
    """
    law = UniformShearGravity(B=1.0, tilt=0.0, rate=rate)
    model = SegregationModel(tau=TAU, segregation=law, diffusivity=KineticStressDiffusivity(size_exponent=0.0))
    column = column_field(lambda z: np.full_like(z, PRESSURE), 27, DEPTH)
    state = steady_mixture(column, [1.0, RATIO], [0.5, 0.5], model=model, resolution="field")
    assert state.sum_error < 1e-12 and state.inventory_error.max() < 1e-12 and state.min_fraction >= 0
    nodes, weights = np.polynomial.legendre.leggauss(64)
    edges = column.grid.z_edges
    points = (0.5 * (edges[1:] + edges[:-1]))[:, None] + 0.5 * np.diff(edges)[:, None] * nodes[None]
    exact = (gray_thornton(points, rate, 0.5) * weights).sum(axis=1) / 2.0
    large = state.phi[0, :, 1]
    # the front's cell and two cells either side carry the discretisation error (the discrete tails fall
    # 160-fold a cell at q·depth = 1390); every other cell is 0 or 1 to 1e-6
    front = int(np.argmin(np.abs(exact - 0.5)))
    away = np.abs(np.arange(27) - front) > 2
    assert np.abs(large - exact)[away].max() < 1e-6, np.round(large, 4)
    assert np.mean(np.abs(large - exact)) < 0.5 / 27, (np.round(large, 3), np.round(exact, 3))
    run = popbal.evolve_mixture(
        column, [1.0, RATIO], [0.5, 0.5], 40.0, dt=0.5, model=model, n_snapshots=2, estimate_error=False, resolution="field"
    )
    final = run.snapshots[-1, 0, :, 1]
    assert final.min() >= 0 and abs(float(np.sum(final)) - 13.5) < 1e-10
    assert np.mean(np.abs(final - large)) < 1e-3, (np.round(final, 3), np.round(large, 3))


@dataclass(frozen=True)
class UniformShearRateDiffusivity(popbal.closures.ShearRateDiffusivity):
    """``D = A γ̇ s̄²`` at a uniform shear rate ``rate`` (1/s): a column test law."""

    rate: float = 1.0

    def driver(self, field: popbal.KinematicField) -> np.ndarray:
        return np.full(field.shape, self.rate)


def test_a_shear_rate_diffusivity_equal_to_the_kinetic_one_gives_the_same_states() -> None:
    """``A s̄² γ̇ = τ p`` everywhere: the mixture column and the intruder density do not depend on which law gave D."""
    shear = UniformShearRateDiffusivity(A=0.05, grain_size=0.01, rate=TAU * PRESSURE / (0.05 * 0.01**2))
    law = UniformShearGravity(B=1.0, tilt=0.0, rate=2e-3)
    column = column_field(lambda z: np.full_like(z, PRESSURE), 80, DEPTH)
    states = [
        steady_mixture(
            column,
            [1.0, RATIO],
            [0.7, 0.3],
            model=SegregationModel(tau=TAU, segregation=law, diffusivity=d),
            scheme="exponential_fitting",
            estimate_error=False,
            resolution="field",
        )  # fmt: skip
        for d in (KineticStressDiffusivity(size_exponent=0.0), shear)
    ]
    # the same D to round-off (A s̄² γ̇ and τ p are products in another order): Newton-converged to 1e-13
    np.testing.assert_allclose(states[0].phi, states[1].phi, rtol=0, atol=1e-10)
    densities = [
        steady_intruder(column, 2.0, model=SegregationModel(tau=TAU, segregation=law, diffusivity=d), **FIELD_GRID).density
        for d in (KineticStressDiffusivity(size_exponent=0.0), shear)
    ]
    np.testing.assert_allclose(densities[0], densities[1], rtol=1e-9)
    # and it is a diffusivity: D = A s̄² γ̇ reaches the operator (doubling it halves the Gray–Thornton rate q)
    wider = dataclasses_replace(shear, rate=2 * shear.rate)
    state = steady_mixture(
        column, [1.0, RATIO], [0.7, 0.3], model=SegregationModel(tau=TAU, segregation=law, diffusivity=wider),
        scheme="exponential_fitting", estimate_error=False,
        resolution="field",
    )  # fmt: skip
    exact = gray_thornton(column.z, law.rate / 2, 0.3)  # q ∝ G/D: the profile of half the drift at the old D
    assert np.mean(np.abs(state.phi[0, :, 1] - exact)) < 1e-3
