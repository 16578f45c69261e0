"""Segregation closures as objects: exact column states, drivers, solid fraction, names."""

from __future__ import annotations

import numpy as np
import pytest

import popbal
from popbal.closures import (
    DEFAULT_SEGREGATION,
    SEGREGATION_CLOSURES,
    DensityWeightedSegregation,
    KineticStressSegregation,
    PressureGravitySegregation,
    SegregationModel,
    ShearGravitySegregation,
    segregation_closure,
)
from popbal.fields import KinematicField, RectilinearGrid
from popbal.fields.gravity import STANDARD_GRAVITY, gravity_direction, lithostatic_pressure
from popbal.fields.reconstruction import reconstructed_field, subdivide_edges
from popbal.verification import column_field

C, TAU, RATIO = 22.0, 0.02, 3.0


def column_with_solid_fraction(pressure, solid, n: int = 400, depth: float = 0.1) -> KinematicField:
    base = column_field(pressure, n, depth)
    return KinematicField(base.grid, base.ux_face, base.uz_face, base.Kxx, base.Kxz, base.Kzz, solid_fraction=solid(base.z)[None, :])


def column_density(field: KinematicField, closure) -> np.ndarray:
    result = steady_column(field, closure)
    return result / np.sum(result * field.grid.dz)


def steady_column(field, closure) -> np.ndarray:
    density = popbal.steady_intruder(
        field, RATIO, c=C, tau=TAU, segregation=closure, resolution="field", scheme="exponential_fitting", estimate_error=False
    ).density[0, :]
    return density


def exact_column(field: KinematicField, weight: np.ndarray, sign: float) -> np.ndarray:
    """Zero flux ``P û = D P'`` with ``û = ±(1 − f)(w p)'/(w c)``, ``D = f τ p``: ``P ∝ (w p)^(±(1 − f)/(c f τ))``."""
    f = 1.0 / RATIO
    exponent = sign * (1.0 - f) / (C * f * TAU)
    p = field.kinetic_pressure[0]
    exact = (weight * p) ** exponent
    return exact / np.sum(exact * field.grid.dz)


@pytest.mark.parametrize("towards, sign", [("higher", 1.0), ("lower", -1.0)])
def test_density_weighted_column_matches_its_exact_state(towards: str, sign: float) -> None:
    field = column_with_solid_fraction(lambda z: 2e-3 + 4e-2 * z, lambda z: 0.85 - 3.0 * z)
    numeric = column_density(field, DensityWeightedSegregation(towards))
    exact = exact_column(field, field.solid_fraction[0], sign)
    l1 = np.sum(np.abs(numeric - exact) * field.grid.dz)
    assert l1 < 5e-3
    # and φ matters: the kinetic-stress form's state is (p)^exponent, far from it
    plain = exact_column(field, np.ones(field.shape[1]), sign)
    assert np.sum(np.abs(plain - exact) * field.grid.dz) > 20 * l1


def test_uniform_solid_fraction_gives_the_kinetic_stress_driver() -> None:
    field = popbal.perpetual_avalanche((31, 10))
    uniform = KinematicField(
        field.grid, field.ux_face, field.uz_face, field.Kxx, field.Kxz, field.Kzz, solid_fraction=np.full(field.shape, 0.8)
    )
    for a, b in zip(DensityWeightedSegregation().driver(uniform), KineticStressSegregation().driver(uniform)):
        assert np.allclose(a, b, rtol=1e-12, atol=1e-15)
    assert np.allclose(DensityWeightedSegregation().cell_driver(uniform), KineticStressSegregation().cell_driver(uniform))


def test_density_weighted_needs_a_solid_fraction() -> None:
    with pytest.raises(ValueError, match="needs the field's solid_fraction"):
        popbal.steady_intruder(popbal.perpetual_avalanche((8, 4)), 2.0, segregation=DensityWeightedSegregation())
    with pytest.raises(ValueError, match="packing_fraction= to the closure"):
        PressureGravitySegregation().driver(popbal.perpetual_avalanche((8, 4)))


@pytest.mark.parametrize("bad, message", [(1.2, "in \\(0, 1\\]"), (0.0, "in \\(0, 1\\]"), (np.nan, "NaN")])
def test_bad_solid_fraction_is_named(bad: float, message: str) -> None:
    field = popbal.perpetual_avalanche((8, 4))
    solid = np.full(field.shape, 0.8)
    solid[3, 2] = bad
    with pytest.raises(ValueError, match=message):
        KinematicField(field.grid, field.ux_face, field.uz_face, field.Kxx, field.Kxz, field.Kzz, solid_fraction=solid)
    with pytest.raises(ValueError, match="solid_fraction must have shape"):
        KinematicField(field.grid, field.ux_face, field.uz_face, field.Kxx, field.Kxz, field.Kzz, solid_fraction=np.ones((3, 3)))


def test_solid_fraction_survives_files_and_reconstruction(tmp_path) -> None:
    field = popbal.perpetual_avalanche((16, 8))
    solid = 0.6 + 0.2 * np.outer(np.ones(16), np.linspace(0, 1, 8))
    field = KinematicField(field.grid, field.ux_face, field.uz_face, field.Kxx, field.Kxz, field.Kzz, solid_fraction=solid)
    popbal.save_field(field, tmp_path / "f.vtu")
    loaded = popbal.load_field(tmp_path / "f.vtu")
    assert np.allclose(loaded.solid_fraction, solid, rtol=0, atol=1e-12)
    x, _ = subdivide_edges(field.grid.x_edges, np.full(16, 2))
    z, _ = subdivide_edges(field.grid.z_edges, np.full(8, 3))
    fine = reconstructed_field(field, x, z)
    assert fine.solid_fraction.shape == (32, 24)
    assert 0.6 - 1e-12 <= fine.solid_fraction.min() and fine.solid_fraction.max() <= 0.8 + 1e-12
    assert popbal.load_field(tmp_path / "f.vtu").solid_fraction is not None
    assert popbal.perpetual_avalanche((8, 4)).solid_fraction is None


def test_shear_rate_of_the_analytic_field() -> None:
    """|γ̇| = √((2ψ_xz)² + (ψ_zz − ψ_xx)²) for u = (ψ_z, −ψ_x), away from the walls."""
    from popbal.fields.perpetual_avalanche import PerpetualAvalancheParameters, stream_function

    field = popbal.perpetual_avalanche((248, 100))
    params = PerpetualAvalancheParameters()
    h = 1e-5
    i, j = 124, 50
    x, z = field.x[i], field.z[j]

    def psi(dx: float, dz: float) -> float:
        return float(stream_function(np.array([x + dx]), np.array([z + dz]), params)[0, 0])

    psi_xx = (psi(h, 0) - 2 * psi(0, 0) + psi(-h, 0)) / h**2
    psi_zz = (psi(0, h) - 2 * psi(0, 0) + psi(0, -h)) / h**2
    psi_xz = (psi(h, h) - psi(h, -h) - psi(-h, h) + psi(-h, -h)) / (4 * h**2)
    exact = np.hypot(2 * psi_xz, psi_zz - psi_xx)
    assert field.shear_rate[i, j] == pytest.approx(exact, rel=2e-3)


def test_gravity_drivers_point_against_gravity() -> None:
    field = popbal.perpetual_avalanche((31, 10))
    up = -np.asarray(gravity_direction(29.8))
    shear = ShearGravitySegregation().cell_driver(field)
    assert np.allclose(shear[0] * up[1], shear[1] * up[0])  # parallel to −ĝ
    assert np.allclose(np.hypot(*shear), field.shear_rate * 6.6e-3)
    pressure = PressureGravitySegregation(packing_fraction=1.0).cell_driver(field)
    assert np.all(np.hypot(*pressure) <= np.hypot(*shear) / 0.2 * 1.0000001)  # p ≥ 0: at most g γ̇ s̄ / C
    assert ShearGravitySegregation().size_factor(1.0 / np.e) == pytest.approx(1.0)


def test_lithostatic_pressure_of_a_uniform_column() -> None:
    grid = RectilinearGrid(np.array([0.0, 0.01]), np.linspace(0.0, 0.1, 11))
    pressure = lithostatic_pressure(grid, np.full((1, 10), 0.8), STANDARD_GRAVITY)
    assert np.allclose(pressure[0], STANDARD_GRAVITY * 0.8 * (0.1 - grid.z))


@pytest.mark.parametrize("closure", [ShearGravitySegregation(B=0.2), PressureGravitySegregation(packing_fraction=0.8)])
def test_gravity_closures_keep_a_bulk_tracer_well_mixed(closure) -> None:
    """g(f = 1) = ln 1 = 0: a grain of the bulk's size stays uniform; a large one does not."""
    field = popbal.perpetual_avalanche((62, 20))
    uniform = 1.0 / field.grid.integrate(np.ones(field.shape))
    tracer = popbal.steady_intruder(field, 1.0, tau=0.05, segregation=closure, resolution="field", estimate_error=False)
    assert np.abs(tracer.density / uniform - 1).max() < 1e-9
    large = popbal.steady_intruder(field, 3.0, tau=0.05, segregation=closure, resolution="field", estimate_error=False)
    assert np.abs(large.density / uniform - 1).max() > 0.5


def test_closures_by_name_and_their_size_factor_slopes() -> None:
    f = np.array([0.2, 0.7, 0.99, 1.01, 1.3, 4.0])
    h = 1e-6
    for name, closure in SEGREGATION_CLOSURES.items():
        assert segregation_closure(name) == closure and closure.name == name
        assert SegregationModel(segregation=closure).segregation is closure
        assert closure.size_factor(1.0) == 0.0  # a grain of the harmonic-mean size does not segregate
        # central differences away from f = 1, where TAG's F changes its second derivative
        numerical = (closure.size_factor(f + h) - closure.size_factor(f - h)) / (2 * h)
        np.testing.assert_allclose(closure.size_factor_slope(f), numerical, rtol=1e-6, atol=1e-8)
    assert DEFAULT_SEGREGATION == KineticStressSegregation("higher")
    with pytest.raises(ValueError, match="unknown segregation closure 'levitation'"):
        segregation_closure("levitation")
    with pytest.raises(ValueError, match="B must be"):
        ShearGravitySegregation(B=-1.0)
    with pytest.raises(ValueError, match="tilt must be"):
        ShearGravitySegregation(tilt=95.0)
