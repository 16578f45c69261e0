"""The kinematic (shear-rate-gradient) term of Jing et al. 2021: drivers, exact column states, mixtures.

On a column at rest with a measured shear rate γ̇(z), uniform kinetic pressure p and ``D = τ p``,
the intruder's zero-flux state under ``û = B s̄² ln R γ̇'(z)`` is ``P ∝ exp(κ γ̇(z))`` with
``κ = B s̄² ln R / D``, and a bidisperse mixture's large-grain share is logistic in γ̇:
``logit φ_l = κ γ̇(z) + const``.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq

import popbal
from popbal import InputError, KinematicField, SegregationModel, ShearRateGradientSegregation, steady_intruder, steady_mixture
from popbal.closures import KineticStressDiffusivity, KineticStressSegregation, SegregationSum, segregation_closure
from popbal.fields.grid import RectilinearGrid
from popbal.statistics import l1_distance
from popbal.verification import observed_order

DEPTH, WIDTH, PRESSURE, TAU = 0.1, 0.01, 1e-3, 0.01  # m, m, m²/s², s: D = τ p = 1e-5 m²/s
GRAIN, B = 2e-3, 1.0  # m; dimensionless
DIFFUSIVITY = TAU * PRESSURE


def shear_rate(z: np.ndarray) -> np.ndarray:
    """A smooth γ̇(z), 1/s, highest at mid-depth (20 1/s at the walls, 30 in the middle)."""
    return 20.0 + 10.0 * np.sin(np.pi * z / DEPTH)


def column(n: int, rate=shear_rate) -> KinematicField:
    """A column at rest, ``K = p I`` uniform, with the measured shear rate ``rate(z)`` (None: none)."""
    grid = RectilinearGrid(np.array([0.0, WIDTH]), np.linspace(0.0, DEPTH, n + 1))
    p = np.full(grid.shape, PRESSURE)
    zero = np.zeros(grid.shape)
    measured = None if rate is None else rate(grid.z)[None, :]
    return KinematicField.from_arrays(grid.x_edges, grid.z_edges, zero, zero, p, zero, p, measured_shear_rate=measured)


def model(law) -> SegregationModel:
    return SegregationModel(tau=TAU, segregation=law, diffusivity=KineticStressDiffusivity(size_exponent=0.0))


LAW = ShearRateGradientSegregation(B=B, grain_size=GRAIN)
FIELD_GRID = {"resolution": "field", "estimate_error": False}


def exact_cell_masses(edges: np.ndarray, kappa: float) -> np.ndarray:
    """Cell masses of ``P ∝ exp(κ γ̇(z))`` by 6-point Gauss–Legendre per cell, normalised to 1."""
    nodes, weights = np.polynomial.legendre.leggauss(6)
    half = 0.5 * np.diff(edges)
    points = 0.5 * (edges[1:] + edges[:-1])[:, None] + half[:, None] * nodes[None]
    masses = (np.exp(kappa * shear_rate(points)) * weights).sum(axis=1) * half
    return masses / masses.sum()


def test_the_driver_is_grain_area_times_the_shear_rate_gradient() -> None:
    field = column(50, rate=lambda z: 10.0 + 200.0 * z)  # linear: every difference is exact
    x_faces, z_faces = LAW.driver(field)
    assert np.all(x_faces == 0.0)  # the column's side walls are closed faces
    assert np.all(z_faces[:, [0, -1]] == 0.0)  # and so are its base and top
    # 200 1/(m s) × s̄² = 8e-4 m/s on every open face and cell, to round-off of one difference
    np.testing.assert_allclose(z_faces[:, 1:-1], 200.0 * GRAIN**2, rtol=1e-10)
    cell = LAW.cell_driver(field)
    assert cell.shape == (2, 1, 50) and np.all(cell[0] == 0.0)
    np.testing.assert_allclose(cell[1], 200.0 * GRAIN**2, rtol=1e-10)


def test_the_law_is_registered_and_its_size_factor_vanishes_at_the_mean_size() -> None:
    law = segregation_closure("shear_rate_gradient")
    assert law == ShearRateGradientSegregation() and law.name == "shear_rate_gradient"
    assert "shear_rate_gradient" in popbal.closures.SEGREGATION_CLOSURES
    assert float(law.size_factor(1.0)) == 0.0
    assert float(law.size_factor(0.5)) > 0 > float(law.size_factor(2.0))  # large grains up ∇γ̇, small ones down
    assert law.coefficient(5.0) == law.coefficient(50.0) == 0.2  # the drag rate c does not enter
    with pytest.raises(InputError, match="B"):
        ShearRateGradientSegregation(B=0.0)
    with pytest.raises(InputError, match="grain_size"):
        ShearRateGradientSegregation(grain_size=-1.0)


def test_a_field_without_a_shear_rate_is_refused_and_named() -> None:
    with pytest.raises(InputError, match="measured_shear_rate"):
        LAW.driver(column(20, rate=None))
    with pytest.raises(InputError, match="measured_shear_rate"):
        steady_intruder(column(20, rate=None), 2.0, model=model(LAW), **FIELD_GRID)


@pytest.mark.parametrize("ratio", [2.0, 0.5])
def test_an_intruder_column_reaches_its_exact_state(ratio: float) -> None:
    """``P ∝ exp(κ γ̇)``: a large intruder gathers where the shear is fastest, a small one leaves it."""
    kappa = B * GRAIN**2 * np.log(ratio) / DIFFUSIVITY  # s: ±0.277, a contrast e^{±2.77} = 16 between middle and walls
    cells = np.array([25, 50, 100, 200])
    errors = {}
    for scheme in ("exponential_fitting", "corrected"):
        errors[scheme] = []
        for n in cells:
            field = column(int(n))
            density = steady_intruder(field, ratio, model=model(LAW), scheme=scheme, **FIELD_GRID).density[0]
            masses = density * np.diff(field.grid.z_edges) * WIDTH
            errors[scheme].append(np.abs(masses - exact_cell_masses(field.grid.z_edges, kappa)).sum())
            if scheme == "exponential_fitting":
                # the scheme's own discrete state is exact: P_{i+1}/P_i = exp(κ (γ̇_{i+1} − γ̇_i)) face by face,
                # so the cell values are exp(κ γ̇_i) to the round-off of the linear solve
                discrete = np.exp(kappa * field.shear_rate[0])
                np.testing.assert_allclose(density / density.sum(), discrete / discrete.sum(), rtol=1e-9)
        middle = density[len(density) // 2] / density[0]
        assert (middle > 10.0) if ratio > 1 else (middle < 0.1)
    orders = {scheme: observed_order(DEPTH / cells, np.array(e)) for scheme, e in errors.items()}
    print(f"\nintruder column, R = {ratio}: L1 errors {errors}, observed orders {orders}")
    for scheme, e in errors.items():
        assert e[-1] < 1e-3 and orders[scheme] > 1.8, (scheme, e, orders[scheme])


def logistic_share(z: np.ndarray, kappa: float, inventory: float) -> np.ndarray:
    """Exact large-grain share ``1/(1 + exp(−(κ γ̇(z) − a)))`` with the mean ``inventory`` over the depth."""
    nodes, weights = np.polynomial.legendre.leggauss(64)
    zq = 0.5 * DEPTH * (nodes + 1.0)

    def excess(a: float) -> float:
        return 0.5 * np.sum(weights / (1.0 + np.exp(-(kappa * shear_rate(zq) - a)))) - inventory

    a = brentq(excess, -50.0, 50.0, xtol=1e-14)
    return 1.0 / (1.0 + np.exp(-(kappa * shear_rate(z) - a)))


def test_a_bidisperse_column_converges_to_its_logistic_state() -> None:
    """With ``g = ln(s/s̄_H)`` the classes' velocities differ by ``B s̄² ln R γ̇'`` at any composition."""
    ratio = 2.0
    kappa = B * GRAIN**2 * np.log(ratio) / DIFFUSIVITY
    cells = np.array([25, 50, 100, 200])
    errors = []
    nodes, weights = np.polynomial.legendre.leggauss(4)
    for n in cells:
        field = column(int(n))
        state = steady_mixture(
            field, [1.0, ratio], [0.7, 0.3], model=model(LAW), scheme="exponential_fitting", estimate_error=False, resolution="field"
        )
        assert state.sum_error < 1e-12 and state.inventory_error.max() < 1e-12 and state.phi.min() >= 0
        edges = field.grid.z_edges
        half = 0.5 * np.diff(edges)
        points = 0.5 * (edges[1:] + edges[:-1])[:, None] + half[:, None] * nodes[None]
        exact = (logistic_share(points, kappa, 0.3) * weights).sum(axis=1) / 2.0
        errors.append(np.mean(np.abs(state.phi[0, :, 1] - exact)))
    order = observed_order(DEPTH / cells, np.array(errors))
    print(f"\nbidisperse column: mean errors {errors}, observed order {order}")
    assert errors[-1] < 1e-4 and order > 1.8


@pytest.fixture(scope="module")
def small_field() -> KinematicField:
    return popbal.perpetual_avalanche((62, 12))


MIXTURE_LAWS = {
    "shear_rate_gradient": ShearRateGradientSegregation(),
    "kinetic_stress+shear_rate_gradient": SegregationSum((KineticStressSegregation(), ShearRateGradientSegregation())),
}


@pytest.mark.parametrize("name", MIXTURE_LAWS)
def test_a_mixture_conserves_volume_under_the_kinematic_term(small_field, name: str) -> None:
    state = steady_mixture(
        small_field, [1.0, 1.5, 2.5], [0.5, 0.3, 0.2], segregation=MIXTURE_LAWS[name], tau=0.01, estimate_error=False, resolution="field"
    )
    # Σφ = 1 and the inventories to round-off: the mean-subtracted size factor, face by face
    assert state.sum_error < 1e-12 and state.inventory_error.max() < 1e-12 and state.phi.min() >= 0
    large = state.select(2)[small_field.mask]
    assert large.max() - large.min() > 0.02  # and it segregates


def test_a_mixture_evolves_with_its_volume_conserved(small_field) -> None:
    law = MIXTURE_LAWS["shear_rate_gradient"]
    run = popbal.evolve_mixture(
        small_field, [1.0, 2.0], [0.6, 0.4], t_end=60.0, dt=5.0, n_snapshots=3, segregation=law, tau=0.01, resolution="field"
    )
    worst = run.worst_over_time()
    assert worst["max_inventory_error"] < 1e-12 and worst["sum_error"] < 1e-12 and worst["min_fraction"] >= 0.0
    assert np.abs(run.snapshots[-1] - run.snapshots[0]).max() > 1e-3  # it moved


@pytest.mark.parametrize("name", MIXTURE_LAWS)
def test_a_class_of_tiny_inventory_is_the_intruder_under_the_same_law(small_field, name: str) -> None:
    law, ratio = MIXTURE_LAWS[name], 2.5
    state = steady_mixture(
        small_field,
        [1.0, ratio],
        [1.0 - 1e-6, 1e-6],
        segregation=law,
        tau=0.01,
        scheme="exponential_fitting",
        estimate_error=False,
        resolution="field",
    )
    density = state.select(1) / small_field.grid.integrate(state.select(1))
    intruder = steady_intruder(small_field, ratio, segregation=law, tau=0.01, scheme="exponential_fitting", **FIELD_GRID).density
    # the distance is O(inventory) = O(1e-6): the bulk's harmonic mean moves by that much
    assert l1_distance(small_field.grid, density, intruder) < 1e-4
